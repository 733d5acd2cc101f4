#!/usr/bin/env bash
# Sets up, builds and runs the whole sinew test suite.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
cd build
ctest --output-on-failure --parallel "${SINEW_JOBS:-$(nproc)}" --timeout 900
