#!/usr/bin/env bash
# Runs every fuzz target of a POSESERVO_FUZZ build (cmake --preset fuzz) from its seed corpus
# and fails on the first finding. Usage: tests/fuzz/run.sh [build dir] [seconds per target]
# By default a run is bounded: seed 1 and a fixed number of executions per target (about 15 s
# each on a 2-core machine), stopped earlier by the time limit on a slower one. Runs still differ
# (code changes alter the inputs tried), so CI can meet a new input. FUZZ_RUNS=0 lifts the bound and
# FUZZ_SEED=0 picks a random seed: a campaign, e.g. FUZZ_RUNS=0 FUZZ_SEED=0 run.sh build/fuzz 3600.
# Prints one line per target: executions, coverage (edges) and corpus size, for docs/RELIABILITY.md.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
build="${1:-build/fuzz}"
seconds="${2:-20}"
seed="${FUZZ_SEED:-1}"
work="$build/fuzz_runs"
targets=(bop_json results_csv ply urdf yaml_config depth_png socket_answer)
# Built only with Cyclone DDS (the ros2/ layer).
[ -x "$build/tests/fuzz/fuzz_ros2_image" ] && targets+=(ros2_image)
declare -A runs=([bop_json]=25000 [results_csv]=40000 [ply]=15000 [urdf]=200000 [yaml_config]=90000
                 [depth_png]=50000 [socket_answer]=250000 [ros2_image]=500000)
export LSAN_OPTIONS="suppressions=$here/../lsan.supp:print_suppressions=0"
export UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1"
mkdir -p "$work"
status=0
for t in "${targets[@]}"; do
  exe="$build/tests/fuzz/fuzz_$t"
  [ -x "$exe" ] || { echo "missing $exe (build the fuzz preset first)"; exit 2; }
  corpus="$work/corpus_$t"
  rm -rf "$corpus" "$work/artifacts_$t" && mkdir -p "$corpus" "$work/artifacts_$t"
  cp "$here/corpus/$t"/* "$corpus"/
  log="$work/$t.log"
  bound=()
  [ "${FUZZ_RUNS:-1}" != 0 ] && bound=(-runs="${runs[$t]}")
  started=$(date +%s%N)
  if TMPDIR="$work" "$exe" "$corpus" -seed="$seed" "${bound[@]}" -max_total_time="$seconds" -timeout=10 \
       -rss_limit_mb=2048 -max_len=65536 -print_final_stats=1 -artifact_prefix="$work/artifacts_$t/" \
       >"$log" 2>&1; then
    execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
    cov=$(grep -o 'cov: [0-9]*' "$log" | tail -1 | cut -d' ' -f2)
    tenths=$((($(date +%s%N) - started) / 100000000))
    printf '%-14s %10s execs  cov %6s  corpus %5s files  %d.%d s\n' "$t" "$execs" "$cov" \
      "$(ls "$corpus" | wc -l)" $((tenths / 10)) $((tenths % 10))
  else
    echo "FINDING in $t (log $log, input in $work/artifacts_$t/):"
    grep -m 20 -E 'ERROR|fuzz finding|runtime error|SUMMARY' "$log" || tail -30 "$log"
    status=1
  fi
done
exit $status
