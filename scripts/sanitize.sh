#!/usr/bin/env bash
# Builds sinew and its whole test suite with AddressSanitizer + UndefinedBehaviorSanitizer into
# build-asan/ and runs ctest there. Not part of scripts/test.sh: it takes several times as long.
#
#   scripts/sanitize.sh [ctest args...]      e.g. scripts/sanitize.sh -R Npy
#
# Without the Python module: it would load into an uninstrumented interpreter, where ASan's
# runtime cannot come first (its pytest tests run in the ordinary suite).
# -O2 -g without NDEBUG, so assert() and Eigen's index checks are on as well. Not -O1: Eigen's
# templates need -O2's inlining, and at -O1 the suite ran about 25 times slower than a Release
# build (the character and end-to-end tests alone for hours); -O2 keeps ASan's reports exact
# enough (a frame may be inlined into its caller). Any sanitizer report
# ends the process with a non-zero status (halt_on_error, -fno-sanitize-recover=undefined), so the
# test that met it fails; LeakSanitizer reports fail the test the same way. Suppressions for
# third-party code, each with its reason, are in scripts/sanitize.supp (none are needed at present).
# Environment: SINEW_JOBS (build and test parallelism, default nproc), SINEW_SANITIZE_EXCLUDE
# (a ctest -E regex; by default the tests listed below, each with the reason).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
jobs="${SINEW_JOBS:-$(nproc)}"
out="build-asan"
generator=()
if command -v ninja >/dev/null 2>&1; then generator=(-G Ninja); fi
if [ ! -f "$out/CMakeCache.txt" ]; then
  cmake -S . -B "$out" "${generator[@]}" -DCMAKE_BUILD_TYPE=RelWithDebInfo \
      -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O2 -g" -DSINEW_SANITIZE=address,undefined \
      -DSINEW_BUILD_BENCH=OFF -DSINEW_PYTHON=OFF
fi
cmake --build "$out" --parallel "$jobs"

# Tests left out of the sanitizer run, with the reason (ctest -E regex).
exclude="${SINEW_SANITIZE_EXCLUDE-}"

export ASAN_OPTIONS="halt_on_error=1:abort_on_error=0:detect_leaks=1:detect_stack_use_after_return=1:strict_string_checks=1:check_initialization_order=1:detect_odr_violation=1"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
export LSAN_OPTIONS="suppressions=$PWD/scripts/sanitize.supp"
cd "$out"
args=(--output-on-failure --parallel "$jobs" --timeout 3600)
if [ -n "$exclude" ]; then args+=(-E "$exclude"); fi
ctest "${args[@]}" "$@"
