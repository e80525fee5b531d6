# The `fotune` command line: a thin layer over the libraries.
add_executable(fotune
  check_command.cc
  html_page.cc
  main.cc
  merge_command.cc
  mpi_job.cc
  output.cc
  plots.cc
  report_command.cc
  report_sections.cc
  simulate_command.cc
  study_command.cc
  tune_command.cc
  verify_command.cc
)
target_link_libraries(fotune PRIVATE fotune_util fotune_sim fotune_tuning fotune_studies fotune_study_kinds CLI11::CLI11 fmt::fmt
                                     nlohmann_json::nlohmann_json)

# MPI (Open MPI from Debian, optional): `mpirun -np K fotune study ...` shares a study's trials over
# K ranks (cli/mpi_job.h, docs/scaling.md). Without it the build works and `fotune study` refuses
# to run as one of several ranks.
if(FOTUNE_WITH_MPI)
  set(MPI_CXX_SKIP_MPICXX ON)  # the C API from C++; not the deprecated C++ bindings
  find_package(MPI COMPONENTS CXX)
endif()
if(MPI_CXX_FOUND)
  message(STATUS "MPI: found (MPI ${MPI_CXX_VERSION}, ${MPIEXEC_EXECUTABLE}): fotune study runs under mpirun/srun")
  target_link_libraries(fotune PRIVATE MPI::MPI_CXX)
  target_compile_definitions(fotune PRIVATE FOTUNE_HAVE_MPI=1)
  set(FOTUNE_HAVE_MPI ON PARENT_SCOPE)
  set(FOTUNE_MPIEXEC "${MPIEXEC_EXECUTABLE}" PARENT_SCOPE)
else()
  message(STATUS "MPI: not found or FOTUNE_WITH_MPI=OFF: fotune study runs in one process only")
  target_compile_definitions(fotune PRIVATE FOTUNE_HAVE_MPI=0)
  set(FOTUNE_HAVE_MPI OFF PARENT_SCOPE)
endif()
