#!/usr/bin/env bash
# Sets everything up on Debian 12 and runs the main job on the built-in default input: a
# rendered synthetic image sequence (a camera exploring a textured room with boxes, 300
# frames, exact ground truth) reconstructed by rba_reconstruct, which writes the trajectory,
# keyframes, map and report, and measures the trajectory error against the ground truth.
# Outputs go to out/ (or $RBA_OUT). Extra arguments are passed to rba_reconstruct.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
out="${RBA_OUT:-$root/out}"
bash "$root/scripts/setup_debian.sh"
bash "$root/scripts/build.sh" > "$root/build.log" || { cat "$root/build.log"; exit 1; }
mkdir -p "$out"
sequence="$out/rendered_explore"
if [ ! -f "$sequence/rgb.txt" ]; then
  "$root/build/tools/rba_render" --scenario=explore --frames=300 --noise=1 --out="$sequence"
fi
"$root/build/tools/rba_reconstruct" --dataset=tum --path="$sequence" \
  --out="$out/reconstruction" "$@"
echo "open $out/reconstruction/report.html in a browser to see the run (fields: REPORT.md)"
