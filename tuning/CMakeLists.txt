# fotune_tuning: stability conditions, parameter spaces, objectives and optimiser backends.
# Debian ships two NLopt configs (nlopt, nlopt_cxx); ask for the C++ one, NLopt::nlopt_cxx.
find_package(NLopt REQUIRED CONFIG NAMES nlopt_cxx CONFIGS NLoptConfig.cmake)
find_package(Ceres REQUIRED)
find_package(TBB REQUIRED)
# pagmo2 (libpagmo-dev): NSGA-II, the hypervolume of Pareto fronts and the pagmo: optimizers; config pagmo-config.cmake,
# target Pagmo::pagmo. Linked only into the module libfotune_pagmo.so, which fotune_tuning loads
# with dlopen on first use (tuning/internal/pagmo_module.h: libpagmo's static initialisers cost
# about 50 ms at every process start).
find_package(Pagmo REQUIRED CONFIG)
add_library(fotune_pagmo MODULE pagmo/pagmo_module.cc pagmo/pagmo_single.cc)
target_include_directories(fotune_pagmo PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(fotune_pagmo PRIVATE Pagmo::pagmo)
# pagmo's algorithms hold Eigen vectors that libpagmo (built without sanitizers) frees with plain
# free(). Eigen assumes glibc's malloc aligned except under AddressSanitizer, where it would
# allocate them with its own offset scheme in this module: keep the library's assumption here
# (already Eigen's choice in every other build).
target_compile_definitions(fotune_pagmo PRIVATE EIGEN_MALLOC_ALREADY_ALIGNED=1)
add_library(fotune_tuning
  conditions.cc
  feasibility.cc
  nlopt_guard.cc
  space.cc
  space_reader.cc
  plant_draws.cc
  uncertainty.cc
  robust.cc
  scenario_bound.cc
  robust_problem.cc
  objective.cc
  problem.cc
  nlopt_algorithms.cc
  nlopt_backend.cc
  export.cc
  step_check.cc
  tuning_run.cc
  ceres_backend.cc
  optimizer.cc
  pareto.cc
  nsga2.cc
  pagmo_algorithms.cc
  pagmo_backend.cc
  pagmo_loader.cc
)
target_link_libraries(fotune_tuning
  PUBLIC fotune_sim Eigen3::Eigen fmt::fmt nlohmann_json::nlohmann_json NLopt::nlopt_cxx
         Ceres::ceres TBB::tbb ${CMAKE_DL_LIBS})
add_dependencies(fotune_tuning fotune_pagmo)
set_source_files_properties(pagmo_loader.cc PROPERTIES COMPILE_DEFINITIONS
  "FOTUNE_PAGMO_MODULE_BUILD_PATH=\"$<TARGET_FILE:fotune_pagmo>\"")

# Version, and the commit the binaries were built from (stamped at every build, not at configure
# time), for the provenance of tuned gain files.
set(FOTUNE_GIT_COMMIT_SOURCE ${CMAKE_CURRENT_BINARY_DIR}/git_commit.cc)
add_custom_target(fotune_git_commit
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DOUTPUT=${FOTUNE_GIT_COMMIT_SOURCE}
          -P ${PROJECT_SOURCE_DIR}/cmake/WriteGitCommit.cmake
  BYPRODUCTS ${FOTUNE_GIT_COMMIT_SOURCE}
  COMMENT "Stamping the git commit"
  VERBATIM)
target_sources(fotune_tuning PRIVATE ${FOTUNE_GIT_COMMIT_SOURCE})
add_dependencies(fotune_tuning fotune_git_commit)
set_source_files_properties(export.cc PROPERTIES COMPILE_DEFINITIONS
  "FOTUNE_VERSION=\"${PROJECT_VERSION}\"")
