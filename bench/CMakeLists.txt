# Google Benchmark binaries. Run from the build tree, e.g. ./build/bench/fde_bench
add_executable(fde_bench fde_bench.cc)
target_link_libraries(fde_bench PRIVATE fotune_sim benchmark::benchmark)
add_executable(closed_loop_bench closed_loop_bench.cc)
target_link_libraries(closed_loop_bench PRIVATE fotune_sim benchmark::benchmark)
add_executable(tuning_bench tuning_bench.cc)
target_link_libraries(tuning_bench PRIVATE fotune_tuning benchmark::benchmark)
add_executable(robust_bench robust_bench.cc)
target_link_libraries(robust_bench PRIVATE fotune_tuning benchmark::benchmark)
