#!/usr/bin/env bash
# The test command: installs the Debian packages, builds everything and runs every test (ctest).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
bash scripts/build.sh
cd build
ctest --output-on-failure -j "${FOTUNE_JOBS:-$(nproc)}" --timeout 900
