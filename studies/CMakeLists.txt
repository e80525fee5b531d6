# fotune_studies: the study engine (parallel trials, journal, resume, shards and merge, tables)
# and the remote-worker protocol over a message transport (remote/: MPI ranks, cli/mpi_job.h).
# Study kinds built on the tuning library plug into it later.
find_package(TBB REQUIRED)
find_package(Threads REQUIRED)
add_library(fotune_studies
  engine/engine.cc
  engine/journal.cc
  engine/progress.cc
  engine/remote_run.cc
  engine/tables.cc
  remote/protocol.cc
  remote/serve.cc
  remote/worker.cc
)
target_link_libraries(fotune_studies
  PUBLIC fotune_util nlohmann_json::nlohmann_json fmt::fmt TBB::tbb Threads::Threads)

# The study kinds on top of the engine and tuning: the loader, the registry, one file per kind
# (kinds/kind.h says how to add one) and what they share.
add_library(fotune_study_kinds
  kinds/study_file.cc
  kinds/registry.cc
  kinds/multistart.cc
  kinds/optimizer_settings.cc
  kinds/multistart_report.cc
  kinds/sweep.cc
  kinds/montecarlo.cc
  kinds/compare.cc
  kinds/pareto.cc
  kinds/pareto_front.cc
  kinds/sampling.cc
  kinds/stats.cc
  kinds/report_util.cc
  kinds/gnuplot_script.cc
)
target_link_libraries(fotune_study_kinds PUBLIC fotune_studies fotune_tuning)
