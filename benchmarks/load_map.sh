#!/usr/bin/env bash
# Localisation against a saved map (issue 13, rba_reconstruct --load_map): a first run maps a
# sequence and saves map.rbamap; a second run of other frames of the same place starts from
# that file instead of initialising. One Markdown row per pair: what each run tracked, the
# second run's first placed frame and relocalisations, each run's own ATE (Sim(3)) and the ATE
# of both trajectories together under one Sim(3): when the second run is in the saved map's
# frame and scale, the joint ATE is that of the runs alone; a run in a frame of its own would
# give one of the order of the scene.
#
# Pairs: the desk's even frames, then its odd frames (all of it, and its first half); the
# desk's first half, then its second; KITTI 07's even frames, then its odd ones; the rendered
# room explored, then walked on the loops' ellipse (a path of its own).
#
#   benchmarks/load_map.sh [scratch dir, default /tmp/rba_load_map]
#
# Build first (scripts/build.sh). About 2 minutes on 2 cores.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
work="${1:-/tmp/rba_load_map}"
bin="$root/build/tools"
data="${RBA_DATA_DIR:-$root/../shared/data}"
mkdir -p "$work"

source "$root/benchmarks/reconstruct_runs.sh"

# The joint ATE of two runs' trajectories against one ground truth file.
joint_ate() {  # first second groundtruth [rba_eval args...]
  local first="$1" second="$2" truth="$3"
  shift 3
  { cat "$first/trajectory.txt"; grep -v '^#' "$second/trajectory.txt"; } > "$work/joint.txt"
  "$bin/rba_eval" --estimate="$work/joint.txt" --groundtruth="$truth" --json="$work/joint.json" \
    "$@" > /dev/null
  python3 -c 'import json,sys; print("%.2f" % (100 * json.load(open(sys.argv[1]))["ate_rmse_m"]))' \
    "$work/joint.json"
}

row() {  # label first second joint_ate_cm
  python3 - "$@" << 'PY'
import json, sys
label, first, second, joint = sys.argv[1:]
a = json.load(open(first + "/report.json"))
b = json.load(open(second + "/report.json"))
placed = [s["first_frame"] for s in b["segments"] if s["frames"] > 0]
print("| %s | %d of %d, %.2f cm | %d of %d | %s | %d | %d | %d | %.2f cm | %s cm |" % (
    label, a["frames_tracked"], a["frames"], 100 * a.get("ate_rmse_m", float("nan")),
    b["frames_tracked"], b["frames"], min(placed) if placed else "-", b["frames_relocalised"],
    b["loaded_keyframes"], b["keyframes"], 100 * b.get("ate_rmse_m", float("nan")), joint))
PY
}

echo "| pair | first run: tracked, ATE | second run: tracked | its first placed frame | relocalised | keyframes loaded | keyframes at the end | second run's own ATE | joint ATE |"
echo "|---|---|---|---|---|---|---|---|---|"

desk="$data/vamr/desk_checkerboard_736"
run desk_even tum "$desk" --step=2
run desk_odd tum "$desk" --first_frame=1 --step=2 --load_map="$work/desk_even/map.rbamap"
row "desk, even then odd frames" "$work/desk_even" "$work/desk_odd" \
  "$(joint_ate "$work/desk_even" "$work/desk_odd" "$desk/groundtruth.txt")"

run desk_half_even tum "$desk" --last_frame=367 --step=2
run desk_half_odd tum "$desk" --first_frame=1 --last_frame=367 --step=2 \
  --load_map="$work/desk_half_even/map.rbamap"
row "desk 0-367, even then odd frames" "$work/desk_half_even" "$work/desk_half_odd" \
  "$(joint_ate "$work/desk_half_even" "$work/desk_half_odd" "$desk/groundtruth.txt")"
run desk_first_half tum "$desk" --last_frame=367
run desk_second_half tum "$desk" --first_frame=368 --load_map="$work/desk_first_half/map.rbamap"
row "desk 0-367, then 368-735" "$work/desk_first_half" "$work/desk_second_half" \
  "$(joint_ate "$work/desk_first_half" "$work/desk_second_half" "$desk/groundtruth.txt")"

kitti="$data/kitti/odometry_07_first160/sequences/07"
kitti_truth="$data/kitti/odometry_07_first160/poses/07.txt"
run kitti07_even kitti "$kitti" --step=2
run kitti07_odd kitti "$kitti" --first_frame=1 --step=2 \
  --load_map="$work/kitti07_even/map.rbamap"
row "KITTI 07 (160 frames), even then odd" "$work/kitti07_even" "$work/kitti07_odd" \
  "$(joint_ate "$work/kitti07_even" "$work/kitti07_odd" "$kitti_truth" --groundtruth_format=kitti \
     --kitti_times="$kitti/times.txt")"

[ -d "$work/room_explore" ] || "$bin/rba_render" --scenario=explore --out="$work/room_explore" > /dev/null
[ -d "$work/room_loops" ] || "$bin/rba_render" --scenario=loops --frames=300 --out="$work/room_loops" > /dev/null
run explore tum "$work/room_explore"
run loops tum "$work/room_loops" --load_map="$work/explore/map.rbamap"
# The two renders share the room's world frame but not their clocks: the second's times move on.
awk '!/^#/ { $1 += 1000 } { print }' "$work/room_loops/groundtruth.txt" > "$work/loops_truth.txt"
awk '!/^#/ { $1 += 1000 } { print }' "$work/loops/trajectory.txt" > "$work/loops/shifted.txt"
cat "$work/room_explore/groundtruth.txt" "$work/loops_truth.txt" > "$work/room_truth.txt"
mkdir -p "$work/loops_shifted" && cp "$work/loops/shifted.txt" "$work/loops_shifted/trajectory.txt"
row "rendered room, explored then the loops' path" "$work/explore" "$work/loops" \
  "$(joint_ate "$work/explore" "$work/loops_shifted" "$work/room_truth.txt")"
