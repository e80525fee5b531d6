include(GoogleTest)

# fotune_add_test(NAME SOURCES... LIBS ...): one GoogleTest binary, its tests registered with ctest.
function(fotune_add_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gtest_main)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60
                       PROPERTIES ENVIRONMENT "FOTUNE_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
endfunction()

fotune_add_test(mittag_leffler_test SOURCES sim/mittag_leffler_test.cc LIBS fotune_sim)
fotune_add_test(fde_solver_test SOURCES sim/weights_test.cc sim/fde_solver_test.cc LIBS fotune_sim quadmath)
fotune_add_test(conditions_test SOURCES tuning/conditions_test.cc LIBS fotune_tuning)
fotune_add_test(closed_loop_test SOURCES sim/closed_loop_test.cc LIBS fotune_sim)
fotune_add_test(case_files_test SOURCES sim/case_files_test.cc LIBS fotune_sim)
