#!/usr/bin/env bash
# Offline throughput (issue 15): the wall time of a run with the mapping threaded against the
# time its frames' decoding and tracking alone take (the report's decode_and_tracking_seconds),
# on the desk, KITTI 06 and 07 and the long rendered path (SCISM with both retentions, as in
# Fig. 12a's runs), with the sequential run's wall time beside it. One Markdown row per run.
#
#   benchmarks/offline_throughput.sh [scratch dir, default /tmp/rba_throughput] [long path frames, 5000]
#
# Build first (scripts/build.sh). Run it on a quiet machine: the figures are wall times. About
# 25 minutes on 2 cores with the 5000-frame path (most of it the long path's two runs).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
work="${1:-/tmp/rba_throughput}"
frames="${2:-5000}"
bin="$root/build/tools"
data="${RBA_DATA_DIR:-$root/../shared/data}"
mkdir -p "$work"

field() { sed -n "s/^  \"$2\": \(.*\),\{0,1\}$/\1/p" "$1" | tr -d ',"'; }

run() {  # name dataset path [args...]
  local name="$1" type="$2" path="$3"
  shift 3
  "$bin/rba_reconstruct" --dataset="$type" --path="$path" --out="$work/$name" --progress=false \
    "$@" > "$work/$name.log" 2>&1 || { cat "$work/$name.log"; exit 1; }
}

row() {  # label name-of-threaded-run name-of-sequential-run
  local threaded="$work/$2/report.json" sequential="$work/$3/report.json"
  awk -v n="$1" -v w="$(field "$threaded" wall_seconds)" \
    -v f="$(field "$threaded" decode_and_tracking_seconds)" \
    -v s="$(field "$sequential" wall_seconds)" -v k="$(field "$threaded" keyframes)" \
    -v t="$(field "$threaded" frames_tracked)" -v e="$(field "$threaded" ate_rmse_m)" \
    -v es="$(field "$sequential" ate_rmse_m)" 'BEGIN {
      printf "| %s | %.1f | %.1f | %.2f | %.1f | %d | %d | %.2f / %.2f cm |\n", n, f, w, w / f, s, t,
             k, 100 * e, 100 * es }'
}

desk="$data/vamr/desk_checkerboard_736"
kitti06="$data/kitti/odometry_06_first51/sequences/06"
kitti07="$data/kitti/odometry_07_first160/sequences/07"
for threaded in true false; do
  run "desk_$threaded" tum "$desk" --threaded_mapping="$threaded"
  run "kitti06_$threaded" kitti "$kitti06" --threaded_mapping="$threaded"
  run "kitti07_$threaded" kitti "$kitti07" --threaded_mapping="$threaded"
done
[ -f "$work/long/groundtruth.txt" ] ||
  "$bin/rba_render" --scenario=long --frames="$frames" --out="$work/long" > /dev/null
for threaded in true false; do
  run "long_$threaded" tum "$work/long" --threaded_mapping="$threaded" --mapping=scism \
    --retain_bulk_measurements --retain_local_measurements --keyframe_translation=0.035 \
    --max_children=8
done

echo "| sequence | decoding + tracking s | wall s, threaded | ratio | wall s, sequential | frames tracked | keyframes | ATE threaded / sequential |"
echo "|---|---|---|---|---|---|---|---|"
row "VAMR desk, 736" desk_true desk_false
row "KITTI 06, 51" kitti06_true kitti06_false
row "KITTI 07, 160" kitti07_true kitti07_false
row "long path, $frames (SCISM, both retentions)" long_true long_false
