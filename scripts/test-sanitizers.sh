#!/usr/bin/env bash
# The suite under AddressSanitizer and UndefinedBehaviorSanitizer: builds fotune in ./build-asan
# (RelWithDebInfo at -O1 with line tables, -g1; -fsanitize=address,undefined; no benchmarks, no
# Python module: python3 cannot load a sanitized extension without preloading the runtime; the
# library paths it calls, cancellation included, have C++ tests that run here) and
# runs every test there (ctest). Any sanitizer report fails: UBSan halts on its first report, ASan (with leak detection) exits
# non-zero, and ctest then fails. Called by .ci/run after scripts/test.sh; the Debian packages are
# those of scripts/install-deps.sh. Extra arguments go to ctest (e.g. -R engine).
set -euo pipefail
cd "$(dirname "$0")/.."
jobs="${FOTUNE_JOBS:-$(nproc)}"
flags="-O1 -g1 -fno-omit-frame-pointer -fsanitize=address,undefined -fno-sanitize-recover=undefined"
# Without MPI: Open MPI leaks at MPI_Finalize (LeakSanitizer reports some 120 kB in its own and
# in unloaded component libraries, not suppressible by name), so an MPI run always "fails" here.
# The engine's remote-worker path is covered in-process (EngineTest.RemoteWorkers*), and this
# build tests the refusal of a build without MPI; the release suite runs the mpirun tests.
cmake -S . -B build-asan -DCMAKE_BUILD_TYPE=RelWithDebInfo -DFOTUNE_BUILD_BENCH=OFF \
  -DFOTUNE_WITH_MPI=OFF \
  -DFOTUNE_BUILD_PYTHON=OFF \
  -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="$flags" \
  -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=address,undefined" >/dev/null
cmake --build build-asan -j "$jobs"
# The fuzz tests' first 300 seeded inputs here (the release suite runs 1000 input files and 2000
# result-file mutants): under ASan each input costs about 0.4 s, and 1000 of them took 410 s of
# a 28-minute sanitizer suite.
export FOTUNE_FUZZ_RUNS="${FOTUNE_FUZZ_RUNS:-300}"
export UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1"
export ASAN_OPTIONS="detect_leaks=1:abort_on_error=0:strict_string_checks=1:detect_stack_use_after_return=0"
cd build-asan
# The install test is left out: its outside project links the installed (sanitized) libraries
# without the sanitizer runtime; the release suite runs it.
ctest --output-on-failure -j "$jobs" --timeout 1800 -E '^Install\.' "$@"
