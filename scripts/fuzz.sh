#!/usr/bin/env bash
# Builds the libFuzzer targets with clang++ -fsanitize=fuzzer,address,undefined and runs each for a
# bounded time: c3d, trc, npy and obj readers; shot.json, calibration.json (the cameras),
# puppet.json and jaw_keys.json. No CMake involved: the needed .cc files are compiled directly.
#
#   scripts/fuzz.sh [SECONDS_PER_TARGET]     (default 60; 0 builds and seeds only)
#
# Environment: SINEW_FUZZ_UBSAN=0 leaves out -fsanitize=undefined; SINEW_FUZZ_BUILD=0 runs the
# targets already built (otherwise each is rebuilt when a source or header is newer); SINEW_FUZZ_TARGETS="c3d npy"
# picks targets (default: all). Work goes to build-fuzz/ (corpora persist there between runs;
# crash inputs are written there as <target>-crash-*). Seeds are written by the script (c3d, npy,
# puppet) or copied from the tests' own files (tests/fuzz/seeds/<target>/); the shared sample
# files (../shared/data/c3d) are used read-only as extra seeds where present.
# Each run's figures (executions, corpus size, coverage) are appended to build-fuzz/summary.txt.
# Exit status: 0 when no target crashed, 1 otherwise.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-60}"
targets="${SINEW_FUZZ_TARGETS:-c3d trc npy obj shot calibration puppet jaw_keys}"
out="build-fuzz"
mkdir -p "$out"

if ! command -v clang++ >/dev/null 2>&1; then
  echo "fuzz.sh: clang++ not found; installing clang and libclang-rt-14-dev" >&2
  apt-get install -y clang libclang-rt-14-dev >&2
fi

sanitizers="fuzzer,address"
if [ "${SINEW_FUZZ_UBSAN:-1}" = "1" ]; then sanitizers="$sanitizers,undefined"; fi
# -march as the CMake build (Eigen's ABI); undefined behaviour stops the run like a crash.
cxx=(clang++ -std=c++17 -O1 -g -fno-omit-frame-pointer -march=x86-64-v2 -I. -I/usr/include/eigen3
     -I/usr/include/opencv4
     -DSINEW_DATA_DIR="\"$PWD/data\"" -DSINEW_VERSION="\"fuzz\"")

# Per target: ${t}_srcs (compiled with the target) and ${t}_libs (linked).
for t in c3d trc npy obj shot calibration puppet jaw_keys; do declare -a "${t}_libs=()"; done
core_srcs=(core/error.cc core/file.cc core/logging.cc)
c3d_srcs=(capture/c3d.cc capture/tracks.cc core/json.cc "${core_srcs[@]}")
npy_srcs=(core/npy.cc "${core_srcs[@]}")
trc_srcs=(capture/tracks.cc capture/c3d.cc core/json.cc "${core_srcs[@]}")
obj_srcs=(model/head_delivery.cc core/mesh.cc core/json.cc core/rigid.cc "${core_srcs[@]}")
# head_delivery.cc's other functions need more of model/ and capture/; ReadObjFile needs none of
# it: obj_fuzz.cc stands in for those functions with traps.
obj_libs=(-lOpenMeshCore)
calibration_libs=(-lopencv_core)
shot_srcs=(capture/shot.cc core/json.cc "${core_srcs[@]}")
calibration_srcs=(calibration/camera.cc core/json.cc core/rigid.cc "${core_srcs[@]}")
puppet_srcs=(model/puppet.cc model/autoencoder.cc model/jaw_rbf.cc model/lbs.cc model/muscles.cc
             model/actor.cc core/npy.cc core/json.cc core/mesh.cc core/rigid.cc core/random.cc
             core/parallel.cc capture/marker_layout.cc "${core_srcs[@]}")
puppet_libs=(-lOpenMeshCore -lceres -lglog)
jaw_keys_srcs=(solver/jaw_keys.cc core/json.cc "${core_srcs[@]}")

newer_than() {  # file, sources...: true when a source or any header sinew has is newer than file
  local file="$1"; shift
  [ ! -e "$file" ] || [ -n "$(find "$@" core calibration capture model solver tests/fuzz \
      tests/testing -name '*.h' -newer "$file" 2>/dev/null | head -1)" ] ||
      [ -n "$(find "$@" -newer "$file" 2>/dev/null | head -1)" ]
}

build() {  # name: compiles tests/fuzz/<name>_fuzz.cc and ${name}_srcs, links with ${name}_libs
  local name="$1"
  local srcs="${name}_srcs[@]" libs="${name}_libs[@]"
  # Objects are kept in $out/o/<name>/ and rebuilt when their source or a header is newer.
  # SINEW_FUZZ_BUILD=0 runs what is there.
  if [ -x "$out/${name}_fuzz" ] && [ "${SINEW_FUZZ_BUILD:-1}" = 0 ]; then return 0; fi
  local objs=() src obj
  mkdir -p "$out/o/$name"
  for src in tests/fuzz/${name}_fuzz.cc "${!srcs}"; do
    obj="$out/o/$name/$(echo "$src" | tr / _).o"
    if newer_than "$obj" "$src"; then
      echo "fuzz.sh: compiling $src for ${name}_fuzz" >&2
      "${cxx[@]}" -fsanitize="$sanitizers" -fno-sanitize-recover=undefined -c "$src" -o "$obj" ||
          return 1
    fi
    objs+=("$obj")
  done
  if [ -x "$out/${name}_fuzz" ] && [ -z "$(find "${objs[@]}" -newer "$out/${name}_fuzz")" ]; then
    return 0
  fi
  echo "fuzz.sh: linking $out/${name}_fuzz" >&2
  "${cxx[@]}" -fsanitize="$sanitizers" "${objs[@]}" "${!libs}" -o "$out/${name}_fuzz"
}

seed_copy() {  # name: the tests' own files in tests/fuzz/seeds/<name>/
  mkdir -p "$out/seeds/$1"
  if [ -d "tests/fuzz/seeds/$1" ]; then cp tests/fuzz/seeds/$1/* "$out/seeds/$1/"; fi
}

seed_puppet() {  # the manifest of the test puppet the target writes for itself
  mkdir -p "$out/seeds/puppet"
  SINEW_FUZZ_SEED_DIR="$out/seeds/puppet" "$out/puppet_fuzz" -runs=0 >/dev/null 2>&1 || true
  seed_copy puppet
}

seed_c3d() {
  local dir="$out/seeds/c3d"
  mkdir -p "$dir"
  "${cxx[@]}" -O0 tests/fuzz/c3d_seeds.cc "${c3d_srcs[@]}" -o "$out/c3d_seeds"
  "$out/c3d_seeds" "$dir"
}

seed_npy() {
  local dir="$out/seeds/npy"
  mkdir -p "$dir"
  python3 - "$dir" <<'EOF'
import struct, sys
def npy(descr, shape, data, major=1):
    header = "{'descr': '%s', 'fortran_order': False, 'shape': %s, }" % (descr, shape)
    pre = 10 if major == 1 else 12
    header += " " * ((64 - (pre + len(header) + 1) % 64) % 64) + "\n"
    size = struct.pack("<H", len(header)) if major == 1 else struct.pack("<I", len(header))
    return b"\x93NUMPY" + bytes([major, 0]) + size + header.encode() + data
d = sys.argv[1]
seeds = {
    "f4": npy("<f4", "(2, 3)", struct.pack("<6f", *range(6))),
    "f8": npy("<f8", "(3,)", struct.pack("<3d", 1.5, -2, 1e300)),
    "i4": npy("<i4", "(2, 2, 1)", struct.pack("<4i", 1, -2, 3, 2**31 - 1)),
    "u1": npy("|u1", "()", b"\x07"),
    "v2": npy("<f4", "(0, 4)", b"", major=2),
}
for k, v in seeds.items():
    open("%s/%s.npy" % (d, k), "wb").write(v)
EOF
}

status=0
for t in $targets; do
  case "$t" in
    c3d|trc|npy|obj|shot|calibration|puppet|jaw_keys) ;;
    *) echo "fuzz.sh: unknown target '$t' (expected c3d trc npy obj shot calibration puppet" \
            "jaw_keys)" >&2; exit 2 ;;
  esac
  if ! build "$t"; then
    echo "fuzz.sh: building ${t}_fuzz FAILED" >&2
    status=1
    continue
  fi
  case "$t" in
    c3d) seed_c3d ;;
    npy) seed_npy ;;
    puppet) seed_puppet ;;
    *) seed_copy "$t" ;;
  esac
  corpus="$out/corpus/$t"
  mkdir -p "$corpus"
  if [ "$seconds" = 0 ]; then continue; fi
  extra=()
  if [ "$t" = c3d ] && [ -d ../shared/data/c3d/sample01 ]; then extra=(../shared/data/c3d/sample01); fi
  case "$t" in shot|calibration|puppet|jaw_keys) extra+=(-dict=tests/fuzz/json.dict) ;; esac
  log="$out/${t}_fuzz.log"
  echo "fuzz.sh: running ${t}_fuzz for ${seconds}s (log: $log)" >&2
  set +e
  "$out/${t}_fuzz" "$corpus" "$out/seeds/$t" "${extra[@]}" -max_total_time="$seconds" \
      -max_len=65536 -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 \
      -artifact_prefix="$out/${t}-" >"$log" 2>&1
  rc=$?
  set -e
  runs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' || true)
  cov=$(grep -oE 'cov: [0-9]+' "$log" | tail -1 || true)
  echo "$(date -u +%FT%TZ) $t seconds=$seconds rc=$rc runs=${runs:-?} ${cov:-cov ?}" \
       "corpus=$(ls "$corpus" | wc -l)" >>"$out/summary.txt"
  if [ "$rc" -ne 0 ]; then
    echo "fuzz.sh: ${t}_fuzz FAILED (exit $rc, ${runs:-?} runs); see $log and $out/${t}-crash-*" >&2
    tail -40 "$log" >&2
    status=1
  else
    echo "fuzz.sh: ${t}_fuzz ok: ${runs:-?} runs in ${seconds}s, ${cov:-cov ?}, corpus $(ls "$corpus" | wc -l) files"
  fi
done
exit $status
