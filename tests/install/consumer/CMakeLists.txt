# A project outside fotune's tree that uses an installed fotune through find_package: the
# install test (install_test.cmake) configures, builds and runs it against a fresh prefix.
cmake_minimum_required(VERSION 3.25)
project(fotune_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
find_package(fotune 0.1 REQUIRED)
add_executable(consumer main.cc)
target_link_libraries(consumer PRIVATE fotune::sim fotune::tuning fotune::study_kinds)
