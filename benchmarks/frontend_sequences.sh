#!/usr/bin/env bash
# The frontend on every shared real sequence and the rendered drive, with default flags (issue
# 10): frames tracked after initialisation, the initialisation frame, ATE after a Sim(3)
# alignment (and as a share of the path length), tracking time and keyframes, one Markdown row
# per sequence. KITTI 07 also runs as a plain folder of images, which the folder reader stamps at
# 30 Hz (a dashcam folder), to show that the measured motion, not the dataset type or its
# clock, sets the tracker.
#
#   benchmarks/frontend_sequences.sh [scratch dir, default /tmp/rba_frontend] [-- extra flags]
#
# Extra flags go to every rba_reconstruct run (e.g. -- --descriptors=off). Build first
# (scripts/build.sh). About 3 minutes on 2 cores (the drive is rendered once, into the scratch
# directory).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
work="${1:-/tmp/rba_frontend}"
shift || true
[ "${1:-}" = "--" ] && shift
extra=("$@")
bin="$root/build/tools"
data="${RBA_DATA_DIR:-$root/../shared/data}"
mkdir -p "$work"

field() { sed -n "s/^  \"$2\": \(.*\),\{0,1\}$/\1/p" "$1" | tr -d ',"'; }

run() {  # name dataset path [args...]
  local name="$1" type="$2" path="$3"
  shift 3
  local out="$work/$name"
  "$bin/rba_reconstruct" --dataset="$type" --path="$path" --out="$out" --progress=false \
    "$@" ${extra[@]+"${extra[@]}"} > "$work/$name.log" 2>&1 ||
    { cat "$work/$name.log"; exit 1; }
}

row() {  # name [ATE json] [run with the path length]: a Markdown row from the report
  local report="$work/$1/report.json" ate_json="${2:-$work/$1/report.json}"
  local path_report="$work/${3:-$1}/report.json"
  local init after tracked ate path
  init="$(field "$report" init_frame)"
  after="$(field "$report" frames_after_init)"
  tracked="$(field "$report" tracked_after_init)"
  ate="$(field "$ate_json" ate_rmse_m)"
  path="$(field "$path_report" groundtruth_path_m)"
  if [ "$(field "$report" initialised)" != "true" ]; then
    printf "| %s | not initialised | - | - | - | - | - |\n" "$1"
    return
  fi
  awk -v n="$1" -v i="$init" -v a="$after" -v t="$tracked" -v e="$ate" -v p="$path" \
    -v m="$(field "$report" tracking_ms_median)" -v q="$(field "$report" tracking_ms_p95)" \
    -v k="$(field "$report" keyframes)" 'BEGIN {
      share = a > 0 ? 100 * t / a : 0
      ate = e == "" ? "-" : sprintf("%.2f cm", 100 * e)
      rel = (e == "" || p == "" || p == 0) ? "-" : sprintf("%.2f %%", 100 * e / p)
      printf "| %s | %d | %d/%d (%.1f %%) | %s | %s | %.1f / %.1f | %d |\n", n, i, t, a, share,
             ate, rel, m, q, k }'
}

run euroc_still euroc "$data/euroc/V1_01_easy_95f"
run desk tum "$data/vamr/desk_checkerboard_736"
run kitti06 kitti "$data/kitti/odometry_06_first51/sequences/06"
run kitti07 kitti "$data/kitti/odometry_07_first160/sequences/07"

# KITTI 07 as a folder of images at the folder reader's 30 Hz, with its ground truth restamped
# at k / 30 s for the evaluation.
folder_cal="$work/kitti07_folder_calibration.yaml"
printf "width: 1226\nheight: 370\nfx: 707.0912\nfy: 707.0912\ncx: 601.8873\ncy: 183.1104\n" \
  > "$folder_cal"
run kitti07_folder folder "$data/kitti/odometry_07_first160/sequences/07/image_0" \
  --calibration="$folder_cal"
awk 'NR <= 160 { printf "%.6f\n", (NR - 1) / 30.0 }' \
  "$data/kitti/odometry_07_first160/poses/07.txt" > "$work/kitti07_times_30hz.txt"
"$bin/rba_eval" --estimate="$work/kitti07_folder/trajectory.txt" \
  --groundtruth="$data/kitti/odometry_07_first160/poses/07.txt" --groundtruth_format=kitti \
  --kitti_times="$work/kitti07_times_30hz.txt" --json="$work/kitti07_folder_ate.json" \
  > "$work/kitti07_folder_eval.log" 2>&1 || true

# The rendered drive (rba_render --scenario=drive: 300 frames at 10 Hz, 1 m per frame, two
# 90-degree turns).
[ -f "$work/render_drive/groundtruth.txt" ] ||
  "$bin/rba_render" --scenario=drive --out="$work/render_drive" > /dev/null
run drive tum "$work/render_drive"

echo "| sequence | init frame | tracked after init | ATE (Sim(3)) | ATE / path | tracking ms median / p95 | keyframes |"
echo "|---|---|---|---|---|---|---|"
row euroc_still
row desk
row kitti06
row kitti07
row kitti07_folder "$work/kitti07_folder_ate.json" kitti07
row drive
