#!/usr/bin/env bash
# Side by side on one BAL problem, in one run: Ceres' bundle_adjuster example (built outside
# this repository from Debian's ceres-solver-doc) and rba_solve in the global and the relative
# frame, with the same linear solver (SPARSE_SCHUR), threads, loss and 50 iterations, and the
# tolerances the example hard-codes (function and gradient 1e-16). Prints a markdown table
# with medians over the repetitions.
#
#   benchmarks/ladybug_vs_ceres.sh /path/to/bundle_adjuster [repetitions] [bal file]
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
example="${1:?usage: ladybug_vs_ceres.sh BUNDLE_ADJUSTER [REPS] [BAL_FILE]}"
reps="${2:-5}"
data="${RBA_DATA_DIR:-$root/../shared/data}"
bal="${3:-$data/bal/ladybug/problem-49-7776-pre.txt}"
solve="$root/build/tools/rba_solve"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT

median() { sort -g | awk '{a[NR]=$1} END {print (NR%2 ? a[(NR+1)/2] : (a[NR/2]+a[NR/2+1])/2)}'; }

echo "| solver | loss | threads | final cost | iterations | total s (median of $reps) | s per iteration | linear solver s | jacobian eval s |"
echo "|---|---|---|---|---|---|---|---|---|"
for loss in none huber; do
  for threads in 1 2; do
    : > "$work/ex" ; : > "$work/global" ; : > "$work/relative"
    for r in $(seq "$reps"); do
      robust=false; [ "$loss" = huber ] && robust=true
      "$example" --input="$bal" --num_iterations=50 --linear_solver=sparse_schur \
        --num_threads="$threads" --robustify="$robust" > "$work/ex.out" 2>&1
      awk '/^Final/ {f=$2} /^Total/ {t=$2} /^Minimizer  / {m=$2} /Linear solver  / && NF==4 {l=$3}
           /Jacobian & residual evaluation/ {j=$5} /^Iterations/ || /Successful steps/ {}
           END {print f, t, l, j}' "$work/ex.out" >> "$work/ex"
      for frame in global relative; do
        "$solve" --bal="$bal" --frame=$frame --num_threads="$threads" --loss=$loss \
          --max_iterations=50 --function_tolerance=1e-16 --gradient_tolerance=1e-16 \
          --reject_behind_camera=false --full_report > "$work/$frame.out" 2>&1
        awk '/^Final/ {f=$2} /^Total/ {t=$2} /Linear solver  / && NF==4 {l=$3}
             /Jacobian & residual evaluation/ {j=$5} END {print f, t, l, j}' \
          "$work/$frame.out" >> "$work/$frame"
      done
    done
    for who in ex global relative; do
      name=$who; [ $who = ex ] && name="Ceres bundle_adjuster"; [ $who = global ] && name="rba global"
      [ $who = relative ] && name="rba relative"
      its=50
      final=$(awk '{print $1}' "$work/$who" | median)
      total=$(awk '{print $2}' "$work/$who" | median)
      lin=$(awk '{print $3}' "$work/$who" | median)
      jac=$(awk '{print $4}' "$work/$who" | median)
      per=$(awk -v t="$total" -v n="$its" 'BEGIN {printf "%.4f", t / n}')
      echo "| $name | $loss | $threads | $final | $its | $total | $per | $lin | $jac |"
    done
  done
done
