#!/usr/bin/env bash
# Installs the Debian packages sinew needs. Idempotent: does nothing when all are present.
set -euo pipefail
packages=(
  build-essential cmake ninja-build pkg-config
  libeigen3-dev libceres-dev libopencv-dev libopenmesh-dev libopenexr-dev
  nlohmann-json3-dev libgtest-dev libgmock-dev libcli11-dev libtinygltf-dev libstb-dev
  # Used by the calibration tests: COLMAP (sinew calibrate colmap) and OpenCV's sample photos.
  colmap opencv-doc
  # The glTF round-trip test (tests/e2e/blender_test.cc): Blender and the numpy its glTF add-on needs.
  blender python3-numpy
  # sinew farm and its tests (tests/farm/): Slurm and its authentication, for scripts/slurm-local.sh.
  slurm-wlm munge
  # The Python module (python/) and its tests; the review page's browser tests (tests/browser/).
  pybind11-dev python3-dev python3-pytest chromium chromium-driver
)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ "${#missing[@]}" -eq 0 ]; then
  echo "setup: all ${#packages[@]} packages present"
  exit 0
fi
echo "setup: installing ${missing[*]}"
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
