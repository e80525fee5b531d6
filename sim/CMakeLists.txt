# fotune_sim: Caputo FDE solvers (fde/) and the closed-loop model (model/).
add_library(fotune_sim
  fde/weights.cc
  fde/lagged_convolution.cc
  fde/solver.cc
  fde/mittag_leffler.cc
  fde/test_problems.cc
  model/gains.cc
)
target_link_libraries(fotune_sim PUBLIC Eigen3::Eigen fmt::fmt PRIVATE PkgConfig::FFTW3)
