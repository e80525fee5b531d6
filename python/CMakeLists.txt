# The Python module `fotune` (pybind11): build/python/fotune.cpython-*.so, so that
# PYTHONPATH=build/python python3 -c "import fotune" works from the build tree. docs/python.md.
#
# Debian's python3-numpy and pybind11-dev belong to Debian's interpreter, /usr/bin/python3; a
# pyenv or venv python3 earlier on PATH lacks them. That interpreter is used unless
# -DPython3_EXECUTABLE=... says otherwise.
if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python3_EXECUTABLE /usr/bin/python3)
endif()
find_package(Python3 3.9 REQUIRED COMPONENTS Interpreter Development.Module NumPy)
find_package(pybind11 2.10 REQUIRED CONFIG)
find_package(TBB REQUIRED)

pybind11_add_module(fotune_python MODULE
  module.cc
  files.cc
  run.cc
  problem.cc
)
set_target_properties(fotune_python PROPERTIES
  OUTPUT_NAME fotune
  LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/python)
target_link_libraries(fotune_python PRIVATE fotune_util fotune_sim fotune_tuning fotune_studies
                                            fotune_study_kinds TBB::tbb fmt::fmt nlohmann_json::nlohmann_json)
# The interpreter the module was built for (the pytest suite and docs use it).
set(FOTUNE_PYTHON_EXECUTABLE ${Python3_EXECUTABLE} PARENT_SCOPE)
set(FOTUNE_PYTHON_VERSION_MAJOR ${Python3_VERSION_MAJOR} PARENT_SCOPE)
set(FOTUNE_PYTHON_VERSION_MINOR ${Python3_VERSION_MINOR} PARENT_SCOPE)
