# fotune_sim: Caputo FDE solvers (fde/) and the closed-loop model (model/).
add_library(fotune_sim
  fde/weights.cc
  fde/exponential_sum.cc
  fde/history.cc
  fde/direct_history.cc
  fde/fast_history.cc
  fde/soe_history.cc
  fde/lane_pece.cc
  fde/steppers.cc
  fde/multi_order.cc
  fde/solver.cc
  fde/step_loop.cc
  fde/mittag_leffler.cc
  fde/caputo_quadrature.cc
  fde/test_problems.cc
  model/gains.cc
  model/reference.cc
  model/expression_reference.cc
  model/expression_names.cc
  model/actuator.cc
  model/plant.cc
  model/closed_loop.cc
  model/metrics.cc
  model/simulation.cc
  model/batch_packs.cc
  model/batch_simulation.cc
  model/batch_plan.cc
  io/case_file.cc
  io/json_reader.cc
  io/gain_file.cc
  io/trace_file.cc
)
target_link_libraries(fotune_sim PUBLIC fotune_util Eigen3::Eigen fmt::fmt nlohmann_json::nlohmann_json muparser::muparser
                           PRIVATE PkgConfig::FFTW3)
# No FMA contraction anywhere in the simulation: the AVX-512 builds of the history's loops
# (sim/fde/soe_history.cc) must give the bits of the baseline ISA, which has no FMA.
target_compile_options(fotune_sim PRIVATE -ffp-contract=off)
# The 8-lane vectors of the batched right-hand side (model/loop_kernel.h) pass through inline
# functions; GCC warns that their ABI would differ between ISAs, which no exported symbol uses.
target_compile_options(fotune_sim PRIVATE -Wno-psabi)
