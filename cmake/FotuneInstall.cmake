# `cmake --install BUILD --prefix P` installs:
#   P/bin/fotune                         the command line
#   P/lib/libfotune_*.a                  the libraries (util, sim, tuning, studies, study_kinds)
#   P/include/fotune/{util,sim,tuning,studies}/...   their public headers (not */internal/*, not
#                                        studies/kinds/kind.h, which is internal to the kinds)
#   P/lib/fotune/libfotune_pagmo.so     pagmo2's NSGA-II and hypervolume, loaded on first use
#   P/share/fotune/studies/             the shipped studies, cases, gains, spaces, objectives
#   P/lib/cmake/fotune/                  the package: find_package(fotune) gives the targets
#                                        fotune::util, fotune::sim, fotune::tuning,
#                                        fotune::studies (the engine), fotune::study_kinds
#   P/lib/python3.X/dist-packages/       the Python module fotune.cpython-3X-*.so (with
#                                        FOTUNE_BUILD_PYTHON; the directory is
#                                        FOTUNE_INSTALL_PYTHONDIR, relative to P: Debian's
#                                        python3 searches it for P = /usr/local, the default;
#                                        elsewhere put it on PYTHONPATH)
# Headers are included as in the tree: #include "sim/fde/solver.h".
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

set(FOTUNE_INSTALL_CMAKEDIR ${CMAKE_INSTALL_LIBDIR}/cmake/fotune)
set(FOTUNE_INSTALL_INCLUDEDIR ${CMAKE_INSTALL_INCLUDEDIR}/fotune)

set(fotune_libraries fotune_util fotune_sim fotune_tuning fotune_studies fotune_study_kinds)
foreach(lib IN LISTS fotune_libraries)
  string(REPLACE "fotune_" "" export_name ${lib})
  set_target_properties(${lib} PROPERTIES EXPORT_NAME ${export_name})
  target_include_directories(${lib} PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
                                           $<INSTALL_INTERFACE:${FOTUNE_INSTALL_INCLUDEDIR}>)
endforeach()

install(TARGETS ${fotune_libraries} EXPORT fotuneTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(TARGETS fotune RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
# The pagmo2 module, loaded on first use from ../lib/fotune of bin/fotune and ../../fotune of the
# Python module (tuning/internal/pagmo_module.h): a literal lib/, as those paths expect.
install(TARGETS fotune_pagmo LIBRARY DESTINATION lib/fotune)
if(TARGET fotune_python)
  set(FOTUNE_INSTALL_PYTHONDIR
      lib/python${FOTUNE_PYTHON_VERSION_MAJOR}.${FOTUNE_PYTHON_VERSION_MINOR}/dist-packages
      CACHE STRING "Where `cmake --install` puts the Python module, relative to the prefix")
  install(TARGETS fotune_python LIBRARY DESTINATION ${FOTUNE_INSTALL_PYTHONDIR})
endif()
foreach(dir util sim tuning studies)
  install(DIRECTORY ${PROJECT_SOURCE_DIR}/${dir}/ DESTINATION ${FOTUNE_INSTALL_INCLUDEDIR}/${dir}
          FILES_MATCHING PATTERN "*.h"
          PATTERN "internal" EXCLUDE
          PATTERN "kind.h" EXCLUDE
          PATTERN "cases" EXCLUDE PATTERN "gains" EXCLUDE PATTERN "objectives" EXCLUDE
          PATTERN "spaces" EXCLUDE)
endforeach()
# The shipped studies and their inputs, as examples: P/share/fotune/studies.
install(DIRECTORY ${PROJECT_SOURCE_DIR}/studies/ DESTINATION ${CMAKE_INSTALL_DATADIR}/fotune/studies
        FILES_MATCHING PATTERN "*.json"
        PATTERN "engine" EXCLUDE PATTERN "kinds" EXCLUDE)

install(EXPORT fotuneTargets NAMESPACE fotune:: DESTINATION ${FOTUNE_INSTALL_CMAKEDIR})
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/fotuneConfig.cmake.in
                              ${PROJECT_BINARY_DIR}/fotuneConfig.cmake
                              INSTALL_DESTINATION ${FOTUNE_INSTALL_CMAKEDIR})
write_basic_package_version_file(${PROJECT_BINARY_DIR}/fotuneConfigVersion.cmake
                                 COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/fotuneConfig.cmake
              ${PROJECT_BINARY_DIR}/fotuneConfigVersion.cmake
        DESTINATION ${FOTUNE_INSTALL_CMAKEDIR})
