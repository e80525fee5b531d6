include(GoogleTest)

# fotune_add_test(NAME SOURCES... LIBS ...): one GoogleTest binary, its tests registered with ctest.
function(fotune_add_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gtest_main)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 NO_PRETTY_VALUES
                       PROPERTIES ENVIRONMENT "FOTUNE_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
endfunction()

fotune_add_test(mittag_leffler_test SOURCES sim/mittag_leffler_test.cc LIBS fotune_sim)
fotune_add_test(fde_solver_test SOURCES sim/weights_test.cc sim/fde_solver_test.cc LIBS fotune_sim quadmath)
fotune_add_test(multi_order_test SOURCES sim/multi_order_test.cc sim/multi_order_case_test.cc
                LIBS fotune_sim)
fotune_add_test(exponential_sum_test SOURCES sim/exponential_sum_test.cc LIBS fotune_sim)
fotune_add_test(conditions_test SOURCES tuning/conditions_test.cc LIBS fotune_tuning)
fotune_add_test(closed_loop_test SOURCES sim/closed_loop_test.cc sim/batch_plan_test.cc
                LIBS fotune_sim)
fotune_add_test(reference_metrics_test SOURCES sim/reference_test.cc sim/metrics_test.cc
                sim/caputo_quadrature_test.cc
                LIBS fotune_sim)
fotune_add_test(case_files_test SOURCES sim/case_files_test.cc sim/actuator_test.cc LIBS fotune_sim)
fotune_add_test(trace_file_test SOURCES sim/trace_file_test.cc LIBS fotune_sim)
fotune_add_test(space_test SOURCES tuning/space_test.cc LIBS fotune_tuning)
fotune_add_test(feasibility_test SOURCES tuning/feasibility_test.cc LIBS fotune_tuning)
fotune_add_test(check_command_test SOURCES cli/check_command_test.cc LIBS fotune_tuning)
target_compile_definitions(check_command_test PRIVATE FOTUNE_BINARY="$<TARGET_FILE:fotune>")
add_dependencies(check_command_test fotune)
fotune_add_test(ceres_backend_test SOURCES tuning/ceres_backend_test.cc LIBS fotune_tuning)
fotune_add_test(studies_engine_test SOURCES studies/engine_test.cc studies/toy_study.cc
                LIBS fotune_studies)
add_executable(study_kill_helper studies/study_kill_helper.cc studies/toy_study.cc)
target_link_libraries(study_kill_helper PRIVATE fotune_studies)
target_compile_definitions(studies_engine_test
                           PRIVATE FOTUNE_STUDY_KILL_HELPER="$<TARGET_FILE:study_kill_helper>")
add_dependencies(studies_engine_test study_kill_helper)
# The remote-worker protocol in one process: rank 0's serving and the worker loop over an in-memory
# transport, one thread per rank (plain and sequential bytes, a cancelled start, a dying worker).
fotune_add_test(studies_remote_test SOURCES studies/remote_test.cc studies/toy_study.cc
                LIBS fotune_studies)
fotune_add_test(tuning_test SOURCES tuning/tuning_test.cc tuning/step_check_test.cc
  tuning/tolerance_test.cc
  tuning/robust_test.cc
  tuning/scenario_bound_test.cc
  LIBS fotune_tuning)
fotune_add_test(study_kinds_test SOURCES studies/study_kinds_test.cc studies/certificate_test.cc
                LIBS fotune_study_kinds)
fotune_add_test(simulate_tune_command_test SOURCES cli/simulate_tune_command_test.cc
                LIBS nlohmann_json::nlohmann_json)
target_compile_definitions(simulate_tune_command_test PRIVATE FOTUNE_BINARY="$<TARGET_FILE:fotune>")
add_dependencies(simulate_tune_command_test fotune)
fotune_add_test(actuator_command_test SOURCES cli/actuator_command_test.cc
                LIBS nlohmann_json::nlohmann_json)
target_compile_definitions(actuator_command_test PRIVATE FOTUNE_BINARY="$<TARGET_FILE:fotune>")
add_dependencies(actuator_command_test fotune)
fotune_add_test(optimizer_test SOURCES tuning/optimizer_test.cc LIBS fotune_tuning)
# Per-parameter plant uncertainty: pinned scalar draws, distribution bounds and spread, refusals.
fotune_add_test(uncertainty_test SOURCES tuning/uncertainty_test.cc LIBS fotune_tuning)
fotune_add_test(pagmo_optimizer_test SOURCES tuning/pagmo_optimizer_test.cc LIBS fotune_tuning)
fotune_add_test(batch_test SOURCES tuning/batch_test.cc LIBS fotune_tuning)
fotune_add_test(point_batch_test SOURCES tuning/point_batch_test.cc LIBS fotune_tuning)
# The include direction cli -> studies -> tuning -> sim -> util (nothing below includes above).
add_test(NAME Layers.IncludesPointDown
         COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/check-layers.sh ${PROJECT_SOURCE_DIR})
# No library file above 450 lines, no function above 100, beyond the recorded debt
# (scripts/size-debt.txt, which may only shrink).
add_test(NAME Sizes.NoFileOrFunctionAboveTheLimits
         COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/check-sizes.sh ${PROJECT_SOURCE_DIR})
# The docs name nothing outside the repository; docs/model.md's equation index matches the code.
add_test(NAME Docs.SelfContainedAndIndexMatchesCode
         COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/check-docs.sh ${PROJECT_SOURCE_DIR})
fotune_add_test(study_command_test SOURCES cli/study_command_test.cc
                LIBS nlohmann_json::nlohmann_json)
target_compile_definitions(study_command_test PRIVATE FOTUNE_BINARY="$<TARGET_FILE:fotune>"
                           FOTUNE_HAVE_MPI=$<BOOL:${FOTUNE_HAVE_MPI}>)
add_dependencies(study_command_test fotune)
# Per-parameter plant uncertainty through `fotune study`: draws in trials.csv, exit 2 on bad entries.
fotune_add_test(uncertainty_command_test SOURCES cli/uncertainty_command_test.cc
                LIBS nlohmann_json::nlohmann_json)
target_compile_definitions(uncertainty_command_test PRIVATE FOTUNE_BINARY="$<TARGET_FILE:fotune>")
add_dependencies(uncertainty_command_test fotune)
fotune_add_test(validation_test SOURCES util/validation_test.cc util/atomic_file_test.cc
                LIBS fotune_util)
fotune_add_test(files_doc_test SOURCES docs/files_doc_test.cc LIBS fotune_study_kinds)
# A bounded fuzz of every input file kind through the binary (about a minute).
fotune_add_test(fuzz_inputs_test SOURCES cli/fuzz_inputs_test.cc LIBS nlohmann_json::nlohmann_json)
target_compile_definitions(fuzz_inputs_test PRIVATE FOTUNE_BINARY="$<TARGET_FILE:fotune>")
add_dependencies(fuzz_inputs_test fotune)
# A bounded fuzz of the result files read back by report, merge and study --resume.
fotune_add_test(fuzz_results_test SOURCES cli/fuzz_results_test.cc LIBS nlohmann_json::nlohmann_json)
target_compile_definitions(fuzz_results_test PRIVATE FOTUNE_BINARY="$<TARGET_FILE:fotune>")
add_dependencies(fuzz_results_test fotune)

# The installed tree and its CMake package, used by a project outside the tree (and the installed
# Python module, when built).
set(install_test_python "")
if(FOTUNE_BUILD_PYTHON)
  set(install_test_python -DPYTHON_EXECUTABLE=${FOTUNE_PYTHON_EXECUTABLE}
                          -DPYTHON_MODULE_DIR=${FOTUNE_INSTALL_PYTHONDIR})
endif()
add_test(NAME Install.OutsideProjectBuildsAgainstTheInstalledPackage
         COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${PROJECT_BINARY_DIR} -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
                 -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/install_test ${install_test_python}
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/install/install_test.cmake)
set_tests_properties(Install.OutsideProjectBuildsAgainstTheInstalledPackage PROPERTIES TIMEOUT 600)

# The pareto study kind: front, hypervolume, refusals, NSGA-II at 1 and 2 threads, resume; and
# through the binary, bad input and re-simulating the exported points.
fotune_add_test(pareto_test SOURCES studies/pareto_test.cc LIBS fotune_study_kinds)
fotune_add_test(pareto_command_test SOURCES cli/pareto_command_test.cc
                LIBS nlohmann_json::nlohmann_json)
target_compile_definitions(pareto_command_test PRIVATE FOTUNE_BINARY="$<TARGET_FILE:fotune>")
add_dependencies(pareto_command_test fotune)

# fotune report: a small results tree reported, the page opened in headless Chromium (skipped
# when chromium is missing).
fotune_add_test(report_command_test SOURCES cli/report_command_test.cc
                LIBS nlohmann_json::nlohmann_json)
target_compile_definitions(report_command_test PRIVATE FOTUNE_BINARY="$<TARGET_FILE:fotune>")
add_dependencies(report_command_test fotune)
# `fotune study` under mpirun: the bytes of one process on 2 and 3 ranks, kill -9 of a worker rank
# then --resume on one rank, bad input (a few seconds each). Only when CMake found MPI.
if(FOTUNE_HAVE_MPI)
  fotune_add_test(mpi_study_test SOURCES cli/mpi_study_test.cc LIBS nlohmann_json::nlohmann_json)
  target_compile_definitions(mpi_study_test PRIVATE FOTUNE_BINARY="$<TARGET_FILE:fotune>"
                                                    FOTUNE_MPIEXEC="${FOTUNE_MPIEXEC}")
  add_dependencies(mpi_study_test fotune)
else()
  message(STATUS "MPI not found: mpi_study_test is not registered (the MPI tests are skipped)")
endif()

# The Python module (python/tests, pytest): against the CLI on the paper's case bit for bit, bad
# input, round trips, a short tuning, Ctrl-C. It runs the module from build/python and the binary.
if(FOTUNE_BUILD_PYTHON)
  add_test(NAME Python.Pytest
           COMMAND ${FOTUNE_PYTHON_EXECUTABLE} -m pytest -q -p no:cacheprovider
                   ${PROJECT_SOURCE_DIR}/python/tests)
  set_tests_properties(Python.Pytest PROPERTIES
    TIMEOUT 300
    ENVIRONMENT "PYTHONPATH=${PROJECT_BINARY_DIR}/python;FOTUNE_SOURCE_DIR=${PROJECT_SOURCE_DIR};FOTUNE_BINARY=$<TARGET_FILE:fotune>;PYTHONDONTWRITEBYTECODE=1")
endif()

# Links planted at every output, temporary, figure and log name, and at the journal: never
# written through (simulate, study, --resume, merge, report).
fotune_add_test(links_test SOURCES cli/links_test.cc LIBS nlohmann_json::nlohmann_json)
target_compile_definitions(links_test PRIVATE FOTUNE_BINARY="$<TARGET_FILE:fotune>")
add_dependencies(links_test fotune)
fotune_add_test(multi_order_command_test SOURCES cli/multi_order_command_test.cc
                LIBS nlohmann_json::nlohmann_json)
target_compile_definitions(multi_order_command_test PRIVATE FOTUNE_BINARY="$<TARGET_FILE:fotune>")
add_dependencies(multi_order_command_test fotune)
