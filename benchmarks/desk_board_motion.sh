#!/usr/bin/env bash
# Does the desk's board stay put? The VAMR desk sequence's ground truth is the camera in the
# checkerboard's frame (per-frame board poses, ../shared/data/README.md), so it is a static-world
# ground truth only while the board lies still. From about frame 385 a hand holds the board's
# corner. This measures, for rba_reconstruct (all frames, default flags) and for COLMAP (frames
# 330-450, every second one, run here; skipped without colmap), each trajectory aligned by
# Sim(3) to the ground truth on its frames up to 380 only, and then its error at later frames:
# two independent reconstructions of the static scene leaving the board-frame ground truth at
# the same frames, by the same amount, while the ground truth says the camera barely moves,
# means the board moved. Then the ATE over frames 1-380 (every fourth frame) for both.
#
#   benchmarks/desk_board_motion.sh [scratch dir, default /tmp/rba_desk_board]
#
# Build first (scripts/build.sh). About 10 minutes on 2 cores with COLMAP.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
work="${1:-/tmp/rba_desk_board}"
bin="$root/build/tools"
data="${RBA_DATA_DIR:-$root/../shared/data}"
desk="$data/vamr/desk_checkerboard_736"
python="${PYTHON:-/usr/bin/python3}"  # With numpy (Debian's python3-numpy).
mkdir -p "$work"

"$bin/rba_reconstruct" --dataset=tum --path="$desk" --out="$work/rba" --progress=false > /dev/null
"$bin/rba_reconstruct" --dataset=tum --path="$desk" --last_frame=379 --out="$work/rba_380" \
  --progress=false > /dev/null

colmap_run() {  # name first last step: COLMAP on those frames, known intrinsics fixed
  local dir="$work/$1"
  [ -f "$dir/trajectory.txt" ] && return
  rm -rf "$dir" && mkdir -p "$dir/images" "$dir/sparse"
  for i in $(seq "$2" "$4" "$3"); do
    f="$desk/images/img_$(printf %04d "$i").jpg"
    [ -f "$f" ] && ln -s "$f" "$dir/images/"
  done
  colmap feature_extractor --database_path "$dir/db.db" --image_path "$dir/images" \
    --ImageReader.camera_model OPENCV --ImageReader.single_camera 1 \
    --ImageReader.camera_params "420.506712,420.61094,355.208298,250.336787,-0.296681,0.080857,0,0" \
    --SiftExtraction.use_gpu 0 > "$dir/log.txt" 2>&1
  colmap sequential_matcher --database_path "$dir/db.db" --SiftMatching.use_gpu 0 \
    --SequentialMatching.overlap 10 >> "$dir/log.txt" 2>&1
  colmap mapper --database_path "$dir/db.db" --image_path "$dir/images" --output_path "$dir/sparse" \
    --Mapper.ba_refine_focal_length 0 --Mapper.ba_refine_principal_point 0 \
    --Mapper.ba_refine_extra_params 0 >> "$dir/log.txt" 2>&1
  colmap model_converter --input_path "$dir/sparse/0" --output_path "$dir" --output_type TXT \
    >> "$dir/log.txt" 2>&1
  # images.txt: world-to-camera; the camera centre is -R^T t; the frame number from the name.
  "$python" - "$dir/images.txt" "$dir/trajectory.txt" << 'PY'
import re, sys
import numpy as np
rows = []
for line in [l for l in open(sys.argv[1]) if not l.startswith('#')][0::2]:
    v = line.split()
    w, x, y, z, tx, ty, tz = map(float, v[1:8])
    R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                  [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                  [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    c = -R.T @ np.array([tx, ty, tz])
    rows.append((int(re.findall(r'\d+', v[9])[-1]), c))
with open(sys.argv[2], 'w') as out:
    out.write('# frame x y z (camera centres; no orientation)\n')
    for f, c in sorted(rows, key=lambda r: r[0]):
        out.write('%d %.9f %.9f %.9f 0 0 0 1\n' % (f, *c))
PY
}
have_colmap=0
if command -v colmap > /dev/null; then
  have_colmap=1
  colmap_run colmap_330_450 330 450 2
  colmap_run colmap_1_380 1 380 4
fi

"$python" - "$desk/groundtruth.txt" "$work" "$have_colmap" << 'PY'
import sys
import numpy as np
truth_file, work, have_colmap = sys.argv[1], sys.argv[2], sys.argv[3] == '1'
def read(path):
    out = {}
    for line in open(path):
        if line.startswith('#') or not line.strip(): continue
        v = line.split()
        out[int(round(float(v[0])))] = np.array([float(x) for x in v[1:4]])
    return out
def umeyama(X, Y):
    mx, my = X.mean(0), Y.mean(0)
    Xc, Yc = X - mx, Y - my
    U, D, Vt = np.linalg.svd(Yc.T @ Xc / len(X))
    E = np.eye(3)
    if np.linalg.det(U) * np.linalg.det(Vt) < 0: E[2, 2] = -1
    R = U @ E @ Vt
    s = np.trace(np.diag(D) @ E) / ((Xc ** 2).sum() / len(X))
    return lambda p: s * (R @ p) + my - s * (R @ mx)
truth = read(truth_file)
runs = [('rba_reconstruct', read(work + '/rba/trajectory.txt'))]
if have_colmap: runs.append(('COLMAP 330-450', read(work + '/colmap_330_450/trajectory.txt')))
aligned = {}
for name, est in runs:
    frames = [f for f in est if f in truth and f <= 380]
    aligned[name] = umeyama(np.array([est[f] for f in frames]), np.array([truth[f] for f in frames]))
print('| frame | ground truth moved since 6 frames before | ' + ' | '.join(n + ' error (aligned on frames up to 380)' for n, _ in runs) + ' |')
print('|---|---|' + '---|' * len(runs))
for f in range(336, 451, 6):
    cells = []
    for name, est in runs:
        cells.append('%.1f mm' % (1000 * np.linalg.norm(aligned[name](est[f]) - truth[f])) if f in est else '-')
    print('| %d | %.1f mm | %s |' % (f, 1000 * np.linalg.norm(truth[f] - truth[f - 6]), ' | '.join(cells)))
print()
frames_1_380 = list(range(1, 381, 4))
def ate(est):
    frames = [f for f in frames_1_380 if f in est and f in truth]
    X, Y = np.array([est[f] for f in frames]), np.array([truth[f] for f in frames])
    S = umeyama(X, Y)
    return len(frames), 100 * np.sqrt(np.mean([np.sum((S(x) - y) ** 2) for x, y in zip(X, Y)]))
n, e = ate(read(work + '/rba_380/trajectory.txt'))
print('rba_reconstruct, frames 1-379 run, scored on every fourth frame: %d frames, ATE %.2f cm' % (n, e))
if have_colmap:
    n, e = ate(read(work + '/colmap_1_380/trajectory.txt'))
    print('COLMAP, every fourth frame of 1-380: %d registered, ATE %.2f cm' % (n, e))
PY
