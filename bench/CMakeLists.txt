# benchmarks: see bench/*.cc
