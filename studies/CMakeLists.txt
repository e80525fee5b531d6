# fotune_studies: the study engine (parallel trials, journal, resume, shards and merge, tables).
# Study kinds built on the tuning library plug into it later.
find_package(TBB REQUIRED)
find_package(Threads REQUIRED)
add_library(fotune_studies
  engine/engine.cc
  engine/journal.cc
  engine/progress.cc
  engine/tables.cc
)
target_link_libraries(fotune_studies
  PUBLIC fotune_util nlohmann_json::nlohmann_json fmt::fmt TBB::tbb Threads::Threads)

# The study kinds (multistart, sweep, montecarlo, compare) on top of the engine and tuning.
add_library(fotune_study_kinds kinds/study_file.cc)
target_link_libraries(fotune_study_kinds PUBLIC fotune_studies fotune_tuning)
