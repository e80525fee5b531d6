# fotune_sim: Caputo FDE solvers (fde/) and the closed-loop model (model/).
add_library(fotune_sim
  fde/weights.cc
  fde/exponential_sum.cc
  fde/lagged_convolution.cc
  fde/solver.cc
  fde/mittag_leffler.cc
  fde/test_problems.cc
  model/gains.cc
  model/reference.cc
  model/plant.cc
  model/closed_loop.cc
  model/metrics.cc
  model/simulation.cc
  io/case_file.cc
  io/json_reader.cc
  io/gain_file.cc
)
target_link_libraries(fotune_sim PUBLIC Eigen3::Eigen fmt::fmt nlohmann_json::nlohmann_json muparser::muparser
                           PRIVATE PkgConfig::FFTW3)
