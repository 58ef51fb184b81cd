#!/usr/bin/env bash
# Joining segments (frontend/segmented_slam.h, frontend/map_join.h), the figures of BENCHMARKS.md:
#  - "split": the rendered exploration (640 x 480) played out of order, its second half (frames
#    150-299), 45 black frames, then all of it from the start, with and without joins, and the
#    exploration played straight for reference;
#  - the rendered kidnap with default flags, and its frames 120-479 alone ("kidnap_straight":
#    the same places without the jump, for the issue's "within 2 times" of the joined ATE);
#  - "loaded": the exploration's second half mapped and saved ("half"), then the whole
#    exploration run against it (--load_map), its first frames in a segment of their own.
# Usage: bash benchmarks/joins.sh [OUT_DIR]   (default /tmp/joins; the build in build/)
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
out="${1:-/tmp/joins}"
bin="$root/build/tools"
mkdir -p "$out/split"
"$bin/rba_render" --scenario=explore --out="$out/explore" > /dev/null
"$bin/rba_render" --scenario=kidnap --out="$out/kidnap" > /dev/null
cp "$out/explore/calibration.yaml" "$out/split/"
printf 'P5\n640 480\n255\n' > "$out/split/blank.pgm"
head -c $((640 * 480)) /dev/zero >> "$out/split/blank.pgm"
# The frames' order, then their timestamps at 30 Hz, images and ground truth.
{ seq 150 299; for _ in $(seq 45); do echo -1; done; seq 0 299; } |
  awk -v gt="$out/explore/groundtruth.txt" -v dir="$out/split" '
    BEGIN {
      while ((getline line < gt) > 0) {
        if (line ~ /^#/) continue
        split(line, f, " "); pose[n++] = substr(line, length(f[1]) + 2)
      }
      print "# timestamp filename" > (dir "/rgb.txt")
      print "# timestamp tx ty tz qx qy qz qw" > (dir "/groundtruth.txt")
    }
    {
      t = sprintf("%.6f", k / 30.0)
      k++
      if ($1 < 0) { print t " blank.pgm" > (dir "/rgb.txt"); next }
      printf "%s ../explore/rgb/%06d.png\n", t, $1 > (dir "/rgb.txt")
      print t " " pose[$1] > (dir "/groundtruth.txt")
    }'
mkdir -p "$out/half"
ln -sfn "$out/explore/rgb" "$out/half/rgb"
cp "$out/explore/calibration.yaml" "$out/half/"
for list in rgb.txt groundtruth.txt; do awk 'NR == 1 || NR >= 152' "$out/explore/$list" > "$out/half/$list"; done
mkdir -p "$out/kidnap_straight"
ln -sfn "$out/kidnap/rgb" "$out/kidnap_straight/rgb"
cp "$out/kidnap/calibration.yaml" "$out/kidnap_straight/"
for list in rgb.txt groundtruth.txt; do
  awk 'NR == 1 || NR >= 122' "$out/kidnap/$list" > "$out/kidnap_straight/$list"
done
report() {  # name, report.json
  python3 - "$1" "$2" << 'EOF'
import json, sys
r = json.load(open(sys.argv[2]))
segments = ", ".join(
    "%d-%d (%d frames, joined to %s at %s, %.2f cm)" % (
        s["first_frame"], s["last_frame"], s["frames"], s["joined_to"], s["joined_at_frame"],
        100 * (s["ate_rmse_m"] or 0)) for s in r.get("segments", []))
print("%-14s placed %d, largest map %d, ATE %.2f cm, %.1f s; segments: %s" % (
    sys.argv[1], r["frames_tracked"], r["largest_map_frames"], 100 * r["ate_rmse_m"],
    r["wall_seconds"], segments))
EOF
}
for run in "explore $out/explore" "split $out/split" "split_nojoin $out/split --join_segments=false" \
           "kidnap $out/kidnap" "kidnap_straight $out/kidnap_straight" "half $out/half" "loaded $out/explore --load_map=$out/half/map.rbamap"; do
  set -- $run
  name=$1 path=$2
  shift 2
  "$bin/rba_reconstruct" --dataset=tum --path="$path" --out="$out/$name" --progress=false \
    --logtostderr=1 "$@" > "$out/$name.log" 2>&1   # the log says why segments were joined or not
  report "$name" "$out/$name/report.json"
done
