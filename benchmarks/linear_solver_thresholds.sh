#!/usr/bin/env bash
# The measurements behind the automatic linear solver's thresholds (rba/linear_solver_choice.h):
# rba_solve on a synthetic scene (SCENE: explore, the default, loop or turn90) at several keyframe counts, with dense, sparse and
# iterative (SCHUR_JACOBI) Schur, interleaved, 1 thread, and the time each takes to reach the
# best final cost of that size + 0.1 % (Ceres' cumulative time, preprocessing included).
# Dense Schur is run only up to DENSE_MAX keyframes (its factorisation grows as the cube).
# Prints a markdown table of medians over the repetitions.
#
#   benchmarks/linear_solver_thresholds.sh [repetitions] [keyframe counts...]
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
reps="${1:-3}"
shift || true
sizes=("$@")
[ ${#sizes[@]} -eq 0 ] && sizes=(50 100 200 400 800 1600)
iterations="${ITERATIONS:-20}"
dense_max="${DENSE_MAX:-400}"
frame="${FRAME:-relative}"
scene="${SCENE:-explore}"
solve="${RBA_SOLVE:-$root/build/tools/rba_solve}"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT

median() { sort -g | awk '{a[NR]=$1} END {print (NR%2 ? a[(NR+1)/2] : (a[NR/2]+a[NR/2+1])/2)}'; }

echo "| keyframes | S dimension | S fill | auto picks | solver | final cost | s per iteration | s to best cost + 0.1 % |"
echo "|---|---|---|---|---|---|---|---|"
for n in "${sizes[@]}"; do
  solvers="sparse_schur iterative_schur"
  [ "$n" -le "$dense_max" ] && solvers="dense_schur $solvers"
  shape=$("$solve" --synthetic="$scene" --keyframes="$n" --frame="$frame" --max_iterations=0 \
    --v=1 --logtostderr 2>&1 | sed -n 's/.*reduced camera system: [0-9]* cameras, dimension \([0-9]*\), fill \([^:]*\): \(.*\)/\1|\2|\3/p')
  # The fill reads "not needed" up to kDenseMaxDimension (dense whatever it is).
  IFS='|' read -r dim fill picks <<< "$shape"
  [[ "$fill" =~ ^[0-9.e-]+$ ]] && fill=$(printf '%.3f' "$fill")
  for r in $(seq "$reps"); do
    for ls in $solvers; do
      "$solve" --synthetic="$scene" --keyframes="$n" --frame="$frame" --linear_solver="$ls" \
        --num_threads=1 --max_iterations="$iterations" --function_tolerance=1e-16 \
        --gradient_tolerance=1e-16 --parameter_tolerance=1e-16 \
        --iterations_csv="$work/$ls.$r.csv" > /dev/null
    done
  done
  best=$(cat "$work"/*.csv | awk -F, 'NR > 1 && $1 != "iteration" {print $2}' | sort -g | head -1)
  for ls in $solvers; do
    for r in $(seq "$reps"); do
      # A step whose evaluation failed (a point moved behind its camera) is logged with the
      # largest double as its cost: the final cost is the least one logged.
      awk -F, -v best="$best" 'NR > 1 {if (NR == 2 || $2 < low) low=$2; its=$1; t=$3
        if (!hit && $2 <= best * 1.001) {hit=$3}}
        END {print low, t / its, (hit == "" ? "inf" : hit)}' "$work/$ls.$r.csv"
    done > "$work/$ls.summary"
    cost=$(awk '{print $1}' "$work/$ls.summary" | median)
    per=$(awk '{print $2}' "$work/$ls.summary" | median)
    hit=$(awk '{print $3}' "$work/$ls.summary" | median)
    printf "| %s | %s | %s | %s | %s | %.6g | %.4f | %s |\n" "$n" "$dim" "$fill" "$picks" "$ls" \
      "$cost" "$per" "$hit"
  done
  rm -f "$work"/*.csv
done
