# fotune_tuning: stability conditions, parameter spaces, objectives and optimiser backends.
# Debian ships two NLopt configs (nlopt, nlopt_cxx); ask for the C++ one, NLopt::nlopt_cxx.
find_package(NLopt REQUIRED CONFIG NAMES nlopt_cxx CONFIGS NLoptConfig.cmake)
find_package(Ceres REQUIRED)
find_package(TBB REQUIRED)
add_library(fotune_tuning
  conditions.cc
  feasibility.cc
  space.cc
  objective.cc
  problem.cc
  nlopt_backend.cc
  export.cc
  ceres_backend.cc
)
target_link_libraries(fotune_tuning
  PUBLIC fotune_sim Eigen3::Eigen fmt::fmt nlohmann_json::nlohmann_json NLopt::nlopt_cxx
         Ceres::ceres TBB::tbb)

# Version and the commit the build was configured from, for the provenance of tuned gain files.
execute_process(COMMAND git rev-parse --short=12 HEAD WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
                OUTPUT_VARIABLE FOTUNE_GIT_COMMIT OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
if(NOT FOTUNE_GIT_COMMIT)
  set(FOTUNE_GIT_COMMIT "unknown")
endif()
set_source_files_properties(export.cc PROPERTIES COMPILE_DEFINITIONS
  "FOTUNE_VERSION=\"${PROJECT_VERSION}\";FOTUNE_GIT_COMMIT=\"${FOTUNE_GIT_COMMIT}\"")
