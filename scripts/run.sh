#!/usr/bin/env bash
# Sets everything up on Debian 12 and runs the main job on the built-in default input: a
# generated synthetic scene (a camera looping over one area, 60 keyframes, noisy measurements
# with outliers) bundle adjusted in the global and in the relative frame, side by side.
# Outputs go to out/ (or $RBA_OUT).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
out="${RBA_OUT:-$root/out}"
bash "$root/scripts/setup_debian.sh"
bash "$root/scripts/build.sh" > "$root/build.log" || { cat "$root/build.log"; exit 1; }
mkdir -p "$out"
for frame in global relative; do
  echo "== $frame-frame bundle adjustment of synthetic:loop =="
  "$root/build/tools/rba_solve" --synthetic=loop --keyframes=60 --frame=$frame \
    --report="$out/solve_$frame.json" "$@"
  echo "report: $out/solve_$frame.json"
done
