#!/usr/bin/env bash
# Side by side on one BAL problem, in one run: Ceres' bundle_adjuster example (built outside
# this repository from Debian's ceres-solver-doc, always SPARSE_SCHUR) and rba_solve in the
# global and the relative frame, with the same threads, loss and 50 iterations, and the
# tolerances the example hard-codes (function and gradient 1e-16). rba_solve's linear solver is
# LINEAR_SOLVER (default sparse_schur, like for like; auto for rba's own choice), its minimiser
# MINIMIZER (default ceres; schur for rba's, rba/schur_minimizer.h, where the linear solver is
# dense_schur). Runs are interleaved. Prints a markdown table with medians over the
# repetitions: time per iteration is each run's total over its own iterations (successful and
# unsuccessful steps: a run may converge before 50), and the time to reach the example's final
# cost + 0.1 % (Ceres' cumulative time, preprocessing included: the example's per-iteration
# log, rba_solve's --iterations_csv).
#
#   benchmarks/ladybug_vs_ceres.sh /path/to/bundle_adjuster [repetitions] [bal file]
#   LOSSES="none" THREADS="1" LINEAR_SOLVER=auto MINIMIZER=schur benchmarks/ladybug_vs_ceres.sh ...
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
example="${1:?usage: ladybug_vs_ceres.sh BUNDLE_ADJUSTER [REPS] [BAL_FILE]}"
reps="${2:-5}"
data="${RBA_DATA_DIR:-$root/../shared/data}"
bal="${3:-$data/bal/ladybug/problem-49-7776-pre.txt}"
losses="${LOSSES:-none huber}"
thread_counts="${THREADS:-1 2}"
linear_solver="${LINEAR_SOLVER:-sparse_schur}"
minimizer="${MINIMIZER:-ceres}"
solve="${RBA_SOLVE:-$root/build/tools/rba_solve}"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT

median() { sort -g | awk '{a[NR]=$1} END {print (NR%2 ? a[(NR+1)/2] : (a[NR/2]+a[NR/2+1])/2)}'; }
# Seconds at the first iteration whose cost is at most $2, from lines "iteration cost seconds".
reach() { awk -v target="$1" '$2 <= target {print $3; found=1; exit} END {if (!found) print "inf"}'; }

summarise() {  # the solver's full report on stdin; prints final total linear jacobian hit per-iteration
  awk -v hit="$1" '/^Final/ {f=$2} /^Total/ {t=$2} /Linear solver  / && NF==4 {l=$3}
       /Jacobian & residual evaluation/ {j=$5} /^Successful steps/ {n+=$3}
       /^Unsuccessful steps/ {n+=$3} END {printf "%s %s %s %s %s %.5f\n", f, t, l, j, hit, t / n}'
}
echo "| solver | linear solver | loss | threads | final cost | total s (median of $reps) | s per iteration | linear solver s | jacobian eval s | s to example's cost + 0.1 % |"
echo "|---|---|---|---|---|---|---|---|---|---|"
for loss in $losses; do
  for threads in $thread_counts; do
    : > "$work/ex" ; : > "$work/global" ; : > "$work/relative"
    for r in $(seq "$reps"); do
      robust=false; [ "$loss" = huber ] && robust=true
      "$example" --input="$bal" --num_iterations=50 --linear_solver=sparse_schur \
        --num_threads="$threads" --robustify="$robust" > "$work/ex.out" 2>&1
      final=$(awk '/^Final/ {print $2}' "$work/ex.out")
      target=$(awk -v f="$final" 'BEGIN {printf "%.17g", f * 1.001}')
      hit=$(awk '$1 ~ /^[0-9]+$/ && NF >= 10 {print $1, $2, $NF}' "$work/ex.out" | reach "$target")
      summarise "$hit" < "$work/ex.out" >> "$work/ex"
      for frame in global relative; do
        "$solve" --bal="$bal" --frame=$frame --num_threads="$threads" --loss=$loss \
          --max_iterations=50 --function_tolerance=1e-16 --gradient_tolerance=1e-16 \
          --reject_behind_camera=false --linear_solver="$linear_solver" --minimizer="$minimizer" \
          --full_report \
          --iterations_csv="$work/$frame.csv" > "$work/$frame.out" 2>&1
        hit=$(awk -F, 'NR > 1 {print $1, $2, $3}' "$work/$frame.csv" | reach "$target")
        used=$(awk '/^Linear solver  / && NF == 4 {print $4}' "$work/$frame.out")
        summarise "$hit" < "$work/$frame.out" >> "$work/$frame"
        echo "$used" > "$work/$frame.used"
      done
    done
    for who in ex global relative; do
      name=$who; [ $who = ex ] && name="Ceres bundle_adjuster"; [ $who = global ] && name="rba global"
      [ $who = relative ] && name="rba relative"
      [ $who != ex ] && [ "$minimizer" != ceres ] && name="$name, $minimizer minimiser"
      used=SPARSE_SCHUR; [ $who != ex ] && used="$(cat "$work/$who.used")"
      final=$(awk '{print $1}' "$work/$who" | median)
      total=$(awk '{print $2}' "$work/$who" | median)
      lin=$(awk '{print $3}' "$work/$who" | median)
      jac=$(awk '{print $4}' "$work/$who" | median)
      hit=$(awk '{print $5}' "$work/$who" | median)
      per=$(awk '{print $6}' "$work/$who" | median)
      echo "| $name | $used | $loss | $threads | $final | $total | $per | $lin | $jac | $hit |"
    done
  done
done
