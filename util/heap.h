// The heap settings of every fotune process that runs many simulations (the CLI, the benchmarks).
#pragma once

#include <malloc.h>

namespace fotune::util {

// A simulation allocates tens of MB of history buffers and series; glibc would hand such blocks
// back to the kernel on free and fault them in again for the next run. This keeps them in the
// heap instead (mmap threshold 32 MB, trim threshold 1 GB; measured on robustness_mc:
// docs/performance.md). Call once, first thing in main.
inline void KeepLargeFreedBlocksInHeap() {
  mallopt(M_MMAP_THRESHOLD, 32 << 20);
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
}

}  // namespace fotune::util
