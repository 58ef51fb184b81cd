#!/usr/bin/env bash
# How much one run says (issue 10): the desk, KITTI 06 and KITTI 07 reconstructed from four
# starts (--first_frame 0, 1, 2, 3; each run deterministic), so that a change is judged on the
# spread of its ATE, not on one run. The desk is scored on COLMAP's frames (1, 5, 9, ...), the
# KITTI sequences on every frame placed. One Markdown row per sequence: the four ATEs and
# their mean, in cm.
#
#   benchmarks/start_spread.sh [scratch dir, default /tmp/rba_start_spread] [-- extra flags]
#
# Extra flags go to every rba_reconstruct run (e.g. -- --outlier_sigma=0). Build first
# (scripts/build.sh). About 2 minutes on 2 cores (two runs at a time).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
work="${1:-/tmp/rba_start_spread}"
shift || true
[ "${1:-}" = "--" ] && shift
extra=("$@")
bin="$root/build/tools"
data="${RBA_DATA_DIR:-$root/../shared/data}"
mkdir -p "$work"

sequences=(
  "desk|tum|$data/vamr/desk_checkerboard_736"
  "kitti06|kitti|$data/kitti/odometry_06_first51/sequences/06"
  "kitti07|kitti|$data/kitti/odometry_07_first160/sequences/07"
)
jobs=()
for entry in "${sequences[@]}"; do
  for first in 0 1 2 3; do jobs+=("$entry|$first"); done
done
export bin work
run() {  # name|dataset|path|first_frame [extra flags...]
  IFS='|' read -r name type path first <<< "$1"
  shift
  "$bin/rba_reconstruct" --dataset="$type" --path="$path" --out="$work/${name}_$first" \
    --first_frame="$first" --progress=false "$@" > "$work/${name}_$first.log" 2>&1 ||
    { cat "$work/${name}_$first.log"; exit 1; }
}
export -f run
printf "%s\n" "${jobs[@]}" | xargs -P 2 -I{} bash -c 'run "$@"' _ {} ${extra[@]+"${extra[@]}"}

ate() { sed -n 's/^  "ate_rmse_m": \(.*\),$/\1/p' "$1"; }
echo "| sequence | ATE cm, first frame 0 / 1 / 2 / 3 | mean |"
echo "|---|---|---|"
for entry in "${sequences[@]}"; do
  IFS='|' read -r name type path <<< "$entry"
  values=()
  for first in 0 1 2 3; do
    out="$work/${name}_$first"
    if [ "$name" = desk ]; then
      # COLMAP's frames: the trajectory's rows whose frame number (the timestamp) is 1 mod 4.
      awk 'NR == 1 || ($1 % 4 == 1)' "$out/trajectory.txt" > "$out/trajectory_every4.txt"
      "$bin/rba_eval" --estimate="$out/trajectory_every4.txt" \
        --groundtruth="$path/groundtruth.txt" --json="$out/every4.json" > /dev/null 2>&1
      values+=("$(sed -n 's/.*"ate_rmse_m": \([0-9.e+-]*\).*/\1/p' "$out/every4.json" | head -1)")
    else
      values+=("$(ate "$out/report.json")")
    fi
  done
  awk -v n="$name" -v a="${values[0]}" -v b="${values[1]}" -v c="${values[2]}" -v d="${values[3]}" \
    'BEGIN { printf "| %s | %.2f / %.2f / %.2f / %.2f | %.2f |\n", n, 100 * a, 100 * b, 100 * c,
             100 * d, 25 * (a + b + c + d) }'
done
