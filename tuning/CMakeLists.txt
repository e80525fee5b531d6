# fotune_tuning: stability conditions, parameter spaces, objectives and optimiser backends.
add_library(fotune_tuning
  conditions.cc
)
target_link_libraries(fotune_tuning
  PUBLIC fotune_sim Eigen3::Eigen fmt::fmt nlohmann_json::nlohmann_json)
