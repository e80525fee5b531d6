cmake_minimum_required(VERSION 3.25)
project(fotune VERSION 0.1.0 LANGUAGES CXX)

# fotune: tuning the gains of fractional-order adaptive controllers.
# One library per folder (util, sim, tuning, studies) and one CLI, `fotune`.

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(FOTUNE_BUILD_TESTS "Build the GoogleTest suite" ON)
option(FOTUNE_BUILD_BENCH "Build the Google Benchmark binaries" ON)
option(FOTUNE_WITH_MPI "Run studies over MPI ranks when CMake finds MPI (docs/scaling.md)" ON)
option(FOTUNE_BUILD_PYTHON "Build the Python module (pybind11) into build/python" ON)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(fmt REQUIRED)
find_package(nlohmann_json 3.11 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(muparser REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(FFTW3 REQUIRED IMPORTED_TARGET fftw3)

add_compile_options(-Wall -Wextra -Wpedantic)

# Headers are included from the project root: #include "sim/fde/solver.h".
include_directories(${PROJECT_SOURCE_DIR})

# The Python module links the static libraries into a shared object: they need -fPIC then.
if(FOTUNE_BUILD_PYTHON)
  set(CMAKE_POSITION_INDEPENDENT_CODE ON)
endif()

add_subdirectory(util)
add_subdirectory(sim)
add_subdirectory(tuning)
add_subdirectory(studies)
add_subdirectory(cli)
if(FOTUNE_BUILD_PYTHON)
  add_subdirectory(python)
endif()
include(cmake/FotuneInstall.cmake)

if(FOTUNE_BUILD_TESTS)
  find_package(GTest REQUIRED)
  enable_testing()
  add_subdirectory(tests)
endif()
if(FOTUNE_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()
