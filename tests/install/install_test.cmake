# ctest -R Install: installs the build tree into a fresh prefix, then configures, builds and runs
# an outside project (consumer/) against it with find_package(fotune), and runs the installed
# `fotune --help`. Arguments: -DBUILD_DIR= -DSOURCE_DIR= -DWORK_DIR=.
foreach(var BUILD_DIR SOURCE_DIR WORK_DIR)
  if(NOT DEFINED ${var})
    message(FATAL_ERROR "install_test.cmake: -D${var}= is required")
  endif()
endforeach()
file(REMOVE_RECURSE ${WORK_DIR})
set(prefix ${WORK_DIR}/prefix)

function(run step)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "${step} failed (${rc}):\n${out}\n${err}")
  endif()
  set(last_output "${out}" PARENT_SCOPE)
endfunction()

run("install" ${CMAKE_COMMAND} --install ${BUILD_DIR} --prefix ${prefix})
foreach(file bin/fotune include/fotune/sim/fde/solver.h lib/cmake/fotune/fotuneConfig.cmake
             share/fotune/studies/robustness_mc.json share/fotune/studies/cases/paper_chua.json)
  if(NOT EXISTS ${prefix}/${file})
    message(FATAL_ERROR "the install has no ${file}")
  endif()
endforeach()
if(EXISTS ${prefix}/include/fotune/tuning/internal)
  message(FATAL_ERROR "internal headers were installed")
endif()
run("fotune --help" ${prefix}/bin/fotune --help)
# The installed binary runs an installed example (its relative paths resolve from the file).
run("fotune simulate" ${prefix}/bin/fotune simulate --case
    ${prefix}/share/fotune/studies/cases/paper_chua.json --gains
    ${prefix}/share/fotune/studies/gains/paper.json --T 1 --out ${WORK_DIR}/simulate)
if(NOT EXISTS ${WORK_DIR}/simulate/metrics.json)
  message(FATAL_ERROR "the installed fotune simulate wrote no metrics.json")
endif()
# The Python module (when built): installed under the prefix, importable from there, and it runs.
if(DEFINED PYTHON_EXECUTABLE AND DEFINED PYTHON_MODULE_DIR)
  file(GLOB module ${prefix}/${PYTHON_MODULE_DIR}/fotune*.so)
  if(NOT module)
    message(FATAL_ERROR "the install has no Python module in ${PYTHON_MODULE_DIR}")
  endif()
  file(WRITE ${WORK_DIR}/installed_module.py
       "import fotune\n"
       "d = '${prefix}/share/fotune/studies/'\n"
       "run = fotune.simulate(fotune.load_case(d + 'cases/paper_chua.json'),\n"
       "                      fotune.load_gains(d + 'gains/paper.json'), T=0.5)\n"
       "print(fotune.__file__, run['metrics']['status'])\n")
  run("import fotune" ${CMAKE_COMMAND} -E env PYTHONPATH=${prefix}/${PYTHON_MODULE_DIR}
      ${PYTHON_EXECUTABLE} ${WORK_DIR}/installed_module.py)
  if(NOT last_output MATCHES "${prefix}/${PYTHON_MODULE_DIR}/fotune.* ok")
    message(FATAL_ERROR "unexpected output of the installed Python module: ${last_output}")
  endif()
endif()
run("configure the consumer" ${CMAKE_COMMAND} -S ${SOURCE_DIR}/tests/install/consumer
    -B ${WORK_DIR}/build -DCMAKE_BUILD_TYPE=Release -DCMAKE_PREFIX_PATH=${prefix})
run("build the consumer" ${CMAKE_COMMAND} --build ${WORK_DIR}/build)
run("run the consumer" ${WORK_DIR}/build/consumer)
if(NOT last_output MATCHES "r Hurwitz 1")
  message(FATAL_ERROR "unexpected consumer output: ${last_output}")
endif()
