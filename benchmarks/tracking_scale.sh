#!/usr/bin/env bash
# Tracking cost against the map's size (issue 10): the long rendered path with keyframes twice
# as dense as the default (as Fig. 12a), mapped in sequence by PTAM's local adjustments only
# (--full_ba_interval=0, so that the run's mapping cost stays bounded; the mapping is not part
# of the tracking time), and the median tracking time of the frames tracked while the map holds
# 50-100, 200-300 and 400-500 keyframes (and 600-700, where the run gets there).
#
#   benchmarks/tracking_scale.sh [scratch dir, default /tmp/rba_tracking_scale] [frames, 5000]
#
# Build first (scripts/build.sh). About 10 minutes on 2 cores.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
work="${1:-/tmp/rba_tracking_scale}"
frames="${2:-5000}"
bin="$root/build/tools"
mkdir -p "$work"
[ -f "$work/long/groundtruth.txt" ] ||
  "$bin/rba_render" --scenario=long --frames="$frames" --out="$work/long" > /dev/null
"$bin/rba_reconstruct" --dataset=tum --path="$work/long" --out="$work/run" --full_ba_interval=0 \
  --keyframe_translation=0.035 --verbose > "$work/run.log" 2>&1 ||
  { tail "$work/run.log"; exit 1; }
# "frame i/n tracking: a/b found, radii r/s px, T ms track, M ms map, C ms cpu, K keyframes, ..."
awk '/ tracking: / {
       for (i = 1; i <= NF; ++i) {
         if ($i == "track,") t = $(i - 2)
         if ($i == "cpu,") c = $(i - 2)
         if ($i == "keyframes,") k = $(i - 1)
       }
       print k, t, c
     }' "$work/run.log" > "$work/tracking_by_keyframes.txt"
# Wall time (what the issue's target is about) and the tracking thread's CPU time: the bands are
# minutes apart in the run, and a busy machine slows one band more than another in wall time.
echo "| keyframes in the map | frames | tracking ms median / p95 | CPU ms median / p95 |"
echo "|---|---|---|---|"
for band in "50 100" "200 300" "400 500" "600 700"; do
  set -- $band
  awk -v lo="$1" -v hi="$2" '$1 >= lo && $1 <= hi { print $2, $3 }' \
    "$work/tracking_by_keyframes.txt" > "$work/band.txt"
  [ -s "$work/band.txt" ] || continue
  n=$(wc -l < "$work/band.txt")
  percentile() {  # column, fraction
    awk -v c="$1" '{ print $c }' "$work/band.txt" | sort -g |
      awk -v f="$2" '{ v[++n] = $1 } END { i = int(f * n + 0.5); if (i < 1) i = 1; print v[i] }'
  }
  printf "| %s-%s | %d | %.2f / %.2f | %.2f / %.2f |\n" "$1" "$2" "$n" "$(percentile 1 0.5)" \
    "$(percentile 1 0.95)" "$(percentile 2 0.5)" "$(percentile 2 0.95)"
done
