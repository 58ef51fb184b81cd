#!/usr/bin/env bash
# Relocalisation measured (issue 11): on every shared moving sequence and the rendered drive,
# the tracker forgets its pose at 20 frames spread evenly over the sequence
# (rba_reconstruct --forget_pose_frames=20) and is relocalised; each such frame's pose is
# compared with the pose the same frame got in a run without forgetting, scaled to metres by
# that run's Sim(3) alignment to the ground truth. One Markdown row per sequence: placed at
# once, by which relocaliser, the pose difference (median and largest), the descriptor
# relocaliser's time per try, and the frames tracked in the end.
#
#   benchmarks/relocalisation.sh [scratch dir, default /tmp/rba_relocalisation]
#
# Build first (scripts/build.sh). About 5 minutes on 2 cores.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
work="${1:-/tmp/rba_relocalisation}"
bin="$root/build/tools"
data="${RBA_DATA_DIR:-$root/../shared/data}"
mkdir -p "$work"

source "$root/benchmarks/reconstruct_runs.sh"

[ -d "$work/drive_render" ] || "$bin/rba_render" --scenario=drive --out="$work/drive_render" > /dev/null
sequences=(
  "desk|tum|$data/vamr/desk_checkerboard_736"
  "kitti06|kitti|$data/kitti/odometry_06_first51"
  "kitti07|kitti|$data/kitti/odometry_07_first160"
  "drive|tum|$work/drive_render"
)
echo "| sequence | placed at once | by descriptors | pose difference median / max | descriptor try ms median / max | tracked, normal run | tracked, with forgetting |"
echo "|---|---|---|---|---|---|---|"
for entry in "${sequences[@]}"; do
  IFS='|' read -r name type path <<< "$entry"
  run "$name" "$type" "$path"
  run "${name}_forget" "$type" "$path" --forget_pose_frames=20
  python3 - "$work/$name" "$work/${name}_forget" "$name" "$bin" << 'PY'
import glob, json, math, subprocess, sys
normal, forget, name, bin_dir = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4]
def poses(path):
    out = {}
    for line in open(path):
        f = line.split()
        if not f or f[0].startswith('#'): continue
        out[round(float(f[0]), 6)] = tuple(map(float, f[1:4]))
    return out
report = json.load(open(normal + '/report.json'))
report_forget = json.load(open(forget + '/report.json'))
scale = report.get('ate_scale', 1.0)
a = poses(normal + '/trajectory.txt')
# Every segment of the forgetting run, aligned to the normal run's trajectory.
b = {}
for f in sorted(glob.glob(forget + '/trajectory*.txt')):
    if f.endswith('_aligned.txt') or len(poses(f)) < 3: continue
    aligned = f[:-4] + '_aligned.txt'
    subprocess.run([bin_dir + '/rba_eval', '--estimate=' + f, '--groundtruth=' + normal + '/trajectory.txt',
                    '--aligned=' + aligned], check=True, stdout=subprocess.DEVNULL)
    b.update(poses(aligned))
rows = [l.strip().split(',') for l in open(forget + '/relocalisations.csv')][1:]
placed = [r for r in rows if r[2] == '1']
by_descriptors = [r for r in placed if r[3] == '1']
diffs = []
for r in placed:
    t = round(float(r[1]), 6)
    if t in a and t in b:
        diffs.append(scale * math.dist(a[t], b[t]))
tries = sorted(float(r[6]) for r in rows if float(r[6]) > 0)
def med(v): return sorted(v)[len(v) // 2] if v else float('nan')
d = f"{100 * med(diffs):.2f} / {100 * max(diffs):.2f} cm" if diffs else "-"
m = f"{med(tries):.0f} / {max(tries):.0f}" if tries else "-"
print(f"| {name} | {len(placed)}/{len(rows)} | {len(by_descriptors)} | {d} | {m} | "
      f"{report['frames_tracked']}/{report['frames']} | {report_forget['frames_tracked']}/{report_forget['frames']} |")
PY
done
