# The `fotune` command line: a thin layer over the libraries.
add_executable(fotune
  main.cc
  output.cc
  plots.cc
  simulate_command.cc
  verify_command.cc
)
target_link_libraries(fotune PRIVATE fotune_sim fotune_tuning CLI11::CLI11 fmt::fmt
                                     nlohmann_json::nlohmann_json)
