# The `fotune` command line: a thin layer over the libraries.
add_executable(fotune
  check_command.cc
  main.cc
  merge_command.cc
  output.cc
  plots.cc
  report_command.cc
  simulate_command.cc
  study_command.cc
  tune_command.cc
  verify_command.cc
)
target_link_libraries(fotune PRIVATE fotune_util fotune_sim fotune_tuning fotune_studies fotune_study_kinds CLI11::CLI11 fmt::fmt
                                     nlohmann_json::nlohmann_json)
