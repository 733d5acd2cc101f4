#!/usr/bin/env bash
# The farm path against a local solve on the same machine (docs/benchmarks.md, "Farm solve
# overhead"): a 1,000-frame demo-scale shot solved by `sinew solve --threads N` and by
# `sinew farm solve` on the running Slurm cluster (scripts/slurm-local.sh start), alternately,
# each timed from the command's start until its curves are written (the farm: until the blend's
# exit file is, the one task's when it blends itself); the farm's curves are checked
# byte for byte against the local ones. The local solve runs in a session of its own (setsid), as
# Slurm runs each job: with Linux's autogroup scheduling a session is one group in the CPU's fair
# share, so under other load both paths get the same share.
#
#   bash bench/farm_overhead.sh WORK [RUNS] [FARM ARGS...]   (RUNS: pairs of runs, default 3)
#
# FARM ARGS go to `sinew farm solve`, e.g. --windows-per-task 5 --cpus-per-task 2 (every window
# in one task on both CPUs, the layout for a cluster of one 2-CPU node).
#
# WORK keeps the actor, puppet and shot between calls (made on the first: about 5 minutes).
set -euo pipefail
cd "$(dirname "$0")/.."
work=${1:?usage: bench/farm_overhead.sh WORK [RUNS]}
runs=${2:-3}
shift $(( $# < 2 ? $# : 2 ))
farm_args=("$@")
bin=${SINEW_BIN:-$(pwd)/build/sinew}
cpus=$(nproc)
mkdir -p "$work"
work=$(cd "$work" && pwd)
if [ ! -f "$work/shot/markers_head.c3d" ] || [ ! -f "$work/puppet/puppet.json" ]; then
  "$bin" -q synth actor --vertices 12000 --frames 2400 --out "$work/data"
  "$bin" -q synth shot --actor "$work/data" --out "$work/shot" --frames 1000 --seed 404
  "$bin" -q train --actor "$work/data/actor" --dataset "$work/data/dataset" --out "$work/puppet"
  "$bin" -q triangulate --shot "$work/shot" --actor "$work/data/actor"
fi
now() { date +%s.%N; }
echo "run | local sinew solve (s) | farm: submit to curves (s) | overhead"
for i in $(seq 1 "$runs"); do
  rm -rf "$work/local" "$work/farm"
  t0=$(now)
  setsid -w "$bin" -q solve --puppet "$work/puppet" --shot "$work/shot" --out "$work/local" --threads "$cpus" > /dev/null
  t1=$(now)
  "$bin" -q farm solve --puppet "$work/puppet" --shot "$work/shot" --out "$work/farm" --mem 2G "${farm_args[@]}" > /dev/null
  # The farm's end is the time its blend's exit file was written (its mtime): the wait polls
  # only twice a second, since a poller that wakes often (a `sleep 0.02` loop forks 50 processes
  # a second) slows the solve beside it by a tenth on 2 CPUs. squeue every 2 s notices a failure.
  exit_file=$work/farm/farm/shot/exit/blend
  polls=0
  until [ -s "$exit_file" ]; do
    polls=$((polls + 1))
    if [ $((polls % 4)) -eq 0 ] &&
        ! squeue -h -n sinew-shot-windows,sinew-shot-blend 2> /dev/null | grep -q .; then
      sleep 0.5
      [ -s "$exit_file" ] && break
      echo "farm jobs ended without a blend:" >&2
      "$bin" farm status --out "$work/farm" >&2 || true
      exit 1
    fi
    sleep 0.5
  done
  t2=$(stat -c %.9Y "$exit_file")
  [ "$(cat "$exit_file")" = 0 ] || { "$bin" farm status --out "$work/farm" >&2; exit 1; }
  cmp -s "$work/local/curves.csv" "$work/farm/solve/shot/curves.csv" || { echo "curves differ" >&2; exit 1; }
  cmp -s "$work/local/curves.anim" "$work/farm/solve/shot/curves.anim" || { echo "curves differ" >&2; exit 1; }
  awk -v i="$i" -v a="$t0" -v b="$t1" -v c="$t2" \
    'BEGIN { l = b - a; f = c - b; printf "%d | %.1f | %.1f | %+.1f%%\n", i, l, f, 100 * (f - l) / l }'
done
echo "curves.csv and curves.anim identical in every run"
