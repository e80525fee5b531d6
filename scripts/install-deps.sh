#!/usr/bin/env bash
# Installs every Debian package that building, testing and running fotune need.
# Idempotent: packages already present are left alone. Needs root (or sudo).
# --main-job: leaves out the packages only the tests use (Chromium for the report's browser test,
# pytest for the Python module's suite), the largest download (scripts/main-job.sh).
set -euo pipefail

packages=(
  build-essential cmake pkg-config git
  libeigen3-dev libnlopt-cxx-dev libceres-dev libtbb-dev nlohmann-json3-dev
  libgtest-dev libgmock-dev libbenchmark-dev libcli11-dev libfmt-dev
  libfftw3-dev libmuparser-dev gnuplot-nox libpagmo-dev
  libopenmpi-dev openmpi-bin
  pybind11-dev python3-dev python3-numpy
)
test_only_packages=(
  chromium  # headless, for the report's browser test (tests/cli/report_command_test.cc)
  python3-pytest
)
if [ "${1:-}" != "--main-job" ]; then packages+=("${test_only_packages[@]}"); fi

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#packages[@]} packages present"
  exit 0
fi

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
echo "install-deps: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
