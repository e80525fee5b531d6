# fotune_util: small helpers below every library (sim, tuning, studies, cli): atomic file output
# and validation messages.
add_library(fotune_util atomic_file.cc validation.cc)
target_link_libraries(fotune_util PUBLIC fmt::fmt)
