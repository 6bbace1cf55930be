#!/usr/bin/env bash
# Runs every fuzz target of a POSESERVO_FUZZ build (cmake --preset fuzz) for a bounded time, from
# its seed corpus, and fails on the first finding. Usage: tests/fuzz/run.sh [build dir] [seconds]
# Prints one line per target: executions, coverage (edges) and corpus size, for docs/RELIABILITY.md.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
build="${1:-build/fuzz}"
seconds="${2:-20}"
work="$build/fuzz_runs"
targets=(bop_json results_csv ply urdf yaml_config depth_png socket_answer)
export LSAN_OPTIONS="suppressions=$here/lsan.supp:print_suppressions=0"
export UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1"
mkdir -p "$work"
status=0
for t in "${targets[@]}"; do
  exe="$build/tests/fuzz/fuzz_$t"
  [ -x "$exe" ] || { echo "missing $exe (build the fuzz preset first)"; exit 2; }
  corpus="$work/corpus_$t"
  rm -rf "$corpus" && mkdir -p "$corpus" "$work/artifacts_$t"
  cp "$here/corpus/$t"/* "$corpus"/
  log="$work/$t.log"
  if TMPDIR="$work" "$exe" "$corpus" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 \
       -max_len=65536 -print_final_stats=1 -artifact_prefix="$work/artifacts_$t/" >"$log" 2>&1; then
    execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
    cov=$(grep -o 'cov: [0-9]*' "$log" | tail -1 | cut -d' ' -f2)
    printf '%-14s %10s execs  cov %6s  corpus %5s files  (%ss)\n' "$t" "$execs" "$cov" \
      "$(ls "$corpus" | wc -l)" "$seconds"
  else
    echo "FINDING in $t (log $log, input in $work/artifacts_$t/):"
    grep -m 20 -E 'ERROR|fuzz finding|runtime error|SUMMARY' "$log" || tail -30 "$log"
    status=1
  fi
done
exit $status
