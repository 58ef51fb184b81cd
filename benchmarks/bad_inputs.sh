#!/usr/bin/env bash
# Runs every tool on a list of bad inputs, as a careful user would try them, and sorts each
# outcome: refused (exit 1 with a message naming the file, flag or value at fault), crash
# (killed by a signal or exit >= 128), hang (over 60 s), accepted (exit 0), and whether any
# output was left behind by a refused run. RELIABILITY.md records its summary.
#   benchmarks/bad_inputs.sh [BUILD_DIR] [WORK_DIR]
set -uo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
build="${1:-$root/build}"
work="${2:-$(mktemp -d /tmp/rba_bad_inputs.XXXXXX)}"
data="$root/../shared/data"
tools="$build/tools"
mkdir -p "$work"
desk="$data/vamr/desk_checkerboard_736"
kitti="$data/kitti/odometry_06_first51"
bal="$data/bal/dubrovnik_subsets/dubrovnik-3-7-pre.txt"

# A small TUM folder (5 desk frames) whose files the cases below break one at a time.
tum() {
  local dir="$work/tum_$1"
  rm -rf "$dir"; mkdir -p "$dir/images"
  grep -v '^#' "$desk/rgb.txt" | head -n 5 > "$dir/rgb.txt"
  while read -r _ image; do cp "$desk/$image" "$dir/$image"; done < "$dir/rgb.txt"
  cp "$desk/calibration.yaml" "$dir/"
  echo "$dir"
}
text() { printf '%b' "$2" > "$work/$1"; echo "$work/$1"; }

declare -a names commands
add() { names+=("$1"); commands+=("$2"); }

R="$tools/rba_reconstruct --progress=false"
S="$tools/rba_solve"
E="$tools/rba_eval"
out="$work/out"

# rba_reconstruct: flags.
for flags in "--fine_radius=-5" "--coarse_radius=nan" "--keyframe_search_budget=-5" \
    "--keyframe_translation=inf" "--keyframe_translation=0" "--keyframe_min_frames=0" \
    "--max_dt=-1" "--max_dt=inf" "--step=0" "--first_frame=-3" "--last_frame=-7" \
    "--first_frame=9 --last_frame=3" "--lost_fraction=nan" "--lost_fraction=2" \
    "--good_fraction=-1" "--matcher=orb" "--mapping=bogus" "--frame=world" "--dataset=bogus" \
    "--mapping=scism --local_min_keyframes=0" "--mapping=scism --local_max_keyframes=3" \
    "--checkpoint_every=-1" "--max_iterations=0" "--loss=tukey" "--loss_scale=-1" \
    "--loss_scale=inf" "--linear_solver=qr" "--num_threads=0" "--function_tolerance=-1" \
    "--min_shared_landmarks=-1" "--max_children=-2"; do
  add "reconstruct $flags" "$R --dataset=tum --path=$desk --last_frame=20 --out=$out $flags"
done
add "reconstruct no --path" "$R --out=$out"
add "reconstruct no --out" "$R --dataset=tum --path=$desk"
add "reconstruct missing folder" "$R --dataset=tum --path=$work/nowhere --out=$out"
add "reconstruct --out under /proc" "$R --dataset=tum --path=$desk --last_frame=20 --out=/proc/rba_out"
add "reconstruct --out is a file" "$R --dataset=tum --path=$desk --last_frame=20 --out=$(text plain_file 'x')"
# rba_reconstruct: calibrations.
for calibration in "width: 752\nheight: 480\nfx: -420\nfy: 420\ncx: 355\ncy: 250\n" \
    "width: 752\nheight: 480\nfx: 420\nfy: 420\ncx: 355\ncy: 250\nk1: 1e6\n" \
    "width: 752\nheight: 480\nfx: 420\nfy: 420\ncx: 355\ncy: 250\nk1: -3\n" \
    "width: 752\nheight: 480\nfx: 420\nfy: 420\ncx: 355\ncy: 250\nk3: 0.1\n" \
    "width: 0\nheight: 480\nfx: 420\nfy: 420\ncx: 355\ncy: 250\n" \
    "width: 640\nheight: 480\nfx: 420\nfy: 420\ncx: 355\ncy: 250\n" \
    "height: 480\nfx: 420\nfy: 420\ncx: 355\ncy: 250\n" "fx: [1, 2\n" "" ; do
  add "reconstruct calibration '$(echo "$calibration" | head -c 40)'" \
      "$R --dataset=tum --path=$desk --last_frame=20 --out=$out --calibration=$(text "calib_$RANDOM.yaml" "$calibration")"
done
add "reconstruct missing calibration file" "$R --dataset=tum --path=$desk --out=$out --calibration=$work/none.yaml"
# rba_reconstruct: broken datasets.
d=$(tum truncated_jpeg); f=$(sed -n 3p "$d/rgb.txt" | cut -d' ' -f2); truncate -s 20000 "$d/$f"
add "reconstruct truncated JPEG (frame 2 of 5)" "$R --dataset=tum --path=$d --out=$out"
d=$(tum missing_image); rm "$d/$(sed -n 2p "$d/rgb.txt" | cut -d' ' -f2)"
add "reconstruct missing image (frame 1 of 5)" "$R --dataset=tum --path=$d --out=$out"
d=$(tum garbage_list); echo "12x.5 images/a.jpg" >> "$d/rgb.txt"
add "reconstruct rgb.txt bad timestamp" "$R --dataset=tum --path=$d --out=$out"
d=$(tum empty_list); : > "$d/rgb.txt"
add "reconstruct empty rgb.txt" "$R --dataset=tum --path=$d --out=$out"
d=$(tum png_as_jpg); echo "not an image" > "$d/$(sed -n 4p "$d/rgb.txt" | cut -d' ' -f2)"
add "reconstruct text file as an image" "$R --dataset=tum --path=$d --out=$out"
d=$(tum resized); cp "$kitti/sequences/06/image_0/000000.png" "$d/$(sed -n 2p "$d/rgb.txt" | cut -d' ' -f2)"
add "reconstruct image of another size" "$R --dataset=tum --path=$d --out=$out"
add "reconstruct kitti path without sequences" "$R --dataset=kitti --path=$desk --out=$out"
add "reconstruct euroc on a kitti folder" "$R --dataset=euroc --path=$kitti --out=$out"
add "reconstruct video that is not one" "$R --dataset=video --path=$desk/rgb.txt --out=$out"

# rba_solve.
add "solve /dev/zero" "$S --bal=/dev/zero"
add "solve empty BAL" "$S --bal=$(text empty.txt '')"
add "solve BAL header only" "$S --bal=$(text header.txt '3 7 18\n')"
add "solve BAL truncated" "$S --bal=$(head -c 1500 "$bal" > "$work/trunc.txt"; echo "$work/trunc.txt")"
add "solve BAL f = 0" "$S --bal=$(text f0.txt '1 1 1\n0 0 5 6\n0\n0\n0\n0\n0\n0\n0\n0\n0\n1\n2\n-3\n')"
add "solve BAL huge counts" "$S --bal=$(text huge.txt '2000000000 2000000000 2000000000\n')"
add "solve BAL missing" "$S --bal=$work/none.txt"
add "solve BAL is a folder" "$S --bal=$work"
add "solve --loss_scale=inf" "$S --bal=$bal --loss_scale=inf"
add "solve --max_iterations=-1" "$S --bal=$bal --max_iterations=-1"
add "solve --output under /proc" "$S --bal=$bal --output=/proc/x.txt --report=$work/solve_report.json"
add "solve --report under /proc" "$S --bal=$bal --report=/proc/x.json"
add "solve --synthetic=bogus" "$S --synthetic=bogus"
add "solve --keyframes=1" "$S --synthetic=explore --keyframes=1"
add "solve --outliers=2" "$S --synthetic=explore --outliers=2"
add "solve --pixel_noise=-1" "$S --synthetic=explore --pixel_noise=-1"

# rba_eval.
gt="$desk/groundtruth.txt"
add "eval no estimate" "$E --groundtruth=$gt"
add "eval estimate missing" "$E --estimate=$work/none.txt --groundtruth=$gt"
add "eval estimate garbage" "$E --estimate=$(text est.txt '1 2 3\n') --groundtruth=$gt"
add "eval estimate quaternion zero" "$E --estimate=$(text q0.txt '0 0 0 0 0 0 0 0\n1 1 0 0 0 0 0 0\n2 0 1 0 0 0 0 0\n') --groundtruth=$gt"
add "eval no matches" "$E --estimate=$(text far.txt '1e9 0 0 0 0 0 0 1\n2e9 1 0 0 0 0 0 1\n3e9 0 1 0 0 0 0 1\n') --groundtruth=$gt"
add "eval --max_dt=-1" "$E --estimate=$gt --groundtruth=$gt --max_dt=-1"
add "eval --alignment=affine" "$E --estimate=$gt --groundtruth=$gt --alignment=affine"
add "eval --format=bogus" "$E --estimate=$gt --groundtruth=$gt --format=bogus"
add "eval --json under /proc" "$E --estimate=$gt --groundtruth=$gt --json=/proc/x.json"

# rba_render.
add "render --scenario=bogus" "$tools/rba_render --scenario=bogus --out=$work/render"
add "render --frames=-1" "$tools/rba_render --frames=-1 --out=$work/render"
add "render --width=0" "$tools/rba_render --width=0 --frames=2 --out=$work/render"
add "render --supersample=9" "$tools/rba_render --supersample=9 --frames=2 --out=$work/render"
add "render --noise=nan" "$tools/rba_render --noise=nan --frames=2 --out=$work/render"
add "render no --out" "$tools/rba_render --frames=2"

printf '| # | case | exit | outcome | first line of the message |\n|---|---|---|---|---|\n'
declare -A counts
for i in "${!names[@]}"; do
  rm -rf "$out"
  log="$work/case_$i.log"
  timeout 60 bash -c "${commands[$i]}" > "$log" 2>&1
  status=$?
  # The skip message of a frame left out, else the last line.
  message=$( (grep -m1 'skipping frame' "$log" || grep -v '^\s*$' "$log" | tail -n 1) | cut -c1-150 | tr '|' '/')
  if [ $status -eq 124 ]; then outcome=hang
  elif [ $status -ge 128 ]; then outcome=crash
  elif [ $status -eq 0 ] && grep -q 'skipping frame' "$log"; then outcome="frame skipped by name"
  elif [ $status -eq 0 ]; then outcome=accepted
  else outcome=refused
  fi
  if [ "$outcome" = refused ] && [ -d "$out" ] && [ -n "$(ls -A "$out" 2>/dev/null)" ]; then
    outcome="refused, left output"
  fi
  counts[$outcome]=$(( ${counts[$outcome]:-0} + 1 ))
  printf '| %d | %s | %d | %s | %s |\n' "$((i + 1))" "${names[$i]}" "$status" "$outcome" "$message"
done
echo
for k in "${!counts[@]}"; do echo "$k: ${counts[$k]}"; done | sort
