#!/usr/bin/env bash
# Sets up, builds and runs the main job on the built-in synthetic actor.
# Usage: scripts/demo.sh [sinew demo options], e.g. --out demo_out --scale small
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
./build/sinew demo "$@"
