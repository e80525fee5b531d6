# fotune_util: small helpers below every library (sim, tuning, studies, cli): atomic file output.
add_library(fotune_util atomic_file.cc)
target_link_libraries(fotune_util PUBLIC fmt::fmt)
