#!/usr/bin/env bash
# The whole test suite on a loaded machine: N CPU-bound burner processes beside it, K runs in a row.
#
#   bench/stress_suite.sh [-n BURNERS] [-k RUNS] [-o DIR] [-- PYTEST ARGS]
#
# BURNERS defaults to the number of cores (so the suite gets about half the machine), RUNS to 3.
# Each run is scripts/test exactly as CI calls it, with its output kept in DIR/run_<k>.log
# (default runs/stress_suite/). Prints one line per run (exit status, wall time, pytest's closing
# lines) and a verdict; exits non-zero if any run was red. The burners are this script's own
# children, ended by PID however the script ends.
set -uo pipefail
REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
burners="$(nproc)"
runs=3
out="$REPO/runs/stress_suite"
while [ $# -gt 0 ]; do
  case "$1" in
    -n) burners="$2"; shift 2 ;;
    -k) runs="$2"; shift 2 ;;
    -o) out="$2"; shift 2 ;;
    --) shift; break ;;
    -h|--help) sed -n '2,10p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "stress_suite: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
case "$burners$runs" in *[!0-9]*) echo "stress_suite: -n and -k take whole numbers, got -n '$burners' -k '$runs'" >&2; exit 2 ;; esac
mkdir -p "$out"

pids=()
stop_burners() {
  for pid in "${pids[@]}"; do kill "$pid" 2>/dev/null; done
  for pid in "${pids[@]}"; do wait "$pid" 2>/dev/null; done
  pids=()
}
trap 'stop_burners' EXIT
trap 'stop_burners; exit 130' INT TERM

echo "stress_suite: $runs run(s) of scripts/test beside $burners burner(s) on $(nproc) core(s); logs in $out"
green=0
for k in $(seq 1 "$runs"); do
  for _ in $(seq 1 "$burners"); do
    ( exec python3 -c 'while True: pass' ) &
    pids+=("$!")
  done
  log="$out/run_$k.log"
  t0=$(date +%s)
  "$REPO/scripts/test" "$@" > "$log" 2>&1
  rc=$?
  t1=$(date +%s)
  load="$(cut -d' ' -f1 /proc/loadavg)"
  stop_burners
  # pytest's closing lines: '== N passed, M failed in S s ==' of each pass, and any FAILED test
  summary="$(grep -E '^(=+ )?[0-9]+ (passed|failed|error)|^FAILED|^ERROR' "$log" | sed 's/=//g; s/^ *//' | paste -sd ';' -)"
  verdict=red; [ "$rc" -eq 0 ] && { verdict=green; green=$((green + 1)); }
  echo "stress_suite: run $k: $verdict (exit $rc) in $((t1 - t0)) s, load $load at the end: $summary"
done
echo "stress_suite: $green of $runs green with $burners burner(s)"
[ "$green" -eq "$runs" ]
