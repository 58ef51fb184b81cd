#!/usr/bin/env bash
# The measurements of the split mappers (issue 4; the paper's Figs. 12a-c, 15 and Table 1) on
# rendered sequences, with CSV and SVG outputs in benchmarks/results/scism/ and the work
# (rendered images, runs) in a scratch directory outside the repository.
#
#   benchmarks/scism_figures.sh [scratch dir, default /tmp/rba_scism] [parts...]
#
# Parts (default: all): fig12a fig12b fig12b_threaded table1 fig12c real index. Each prints the
# numbers that BENCHMARKS.md quotes; index (quick, also after any other part) gathers every SVG
# and table in benchmarks/results/scism/ into one self-contained page there, index.html. Build first (scripts/build.sh). Long: fig12a alone takes
# ~15 minutes on 2 cores.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
work="${1:-/tmp/rba_scism}"
shift || true
parts=("$@")
[ ${#parts[@]} -eq 0 ] && parts=(fig12a fig12b fig12b_threaded table1 fig12c real)
[ "${parts[*]}" = index ] || parts+=(index)
bin="$root/build/tools"
results="$root/benchmarks/results/scism"
data="${RBA_DATA_DIR:-$root/../shared/data}"
mkdir -p "$work" "$results"

render() {  # scenario frames -> directory
  local dir="$work/render_$1_$2"
  [ -f "$dir/groundtruth.txt" ] || "$bin/rba_render" --scenario="$1" --frames="$2" --out="$dir" > /dev/null
  echo "$dir"
}
# Every run bounds the keyframe tree's breadth (the parent rule's --max_children): with no bound
# the rule makes hubs of a hundred children on this room-circling path, and a local map, which
# holds the whole subtree of its partition keyframe, then holds them all.
tree="--max_children=8"
reconstruct() {  # name path args... (TUM layout)
  local name="$1" path="$2"
  shift 2
  "$bin/rba_reconstruct" --dataset=tum --path="$path" --out="$work/$name" --progress=false "$@" \
    > "$work/$name.log" 2>&1 || { cat "$work/$name.log"; exit 1; }
}
field() { sed -n "s/^  \"$2\": \(.*\),\{0,1\}$/\1/p" "$work/$1/report.json" | tr -d ',"'; }
summary() {  # name: one line of the report's fields
  printf "| %s | %s | %s | %s | %s | %s | %s | %s | %s | %s |\n" "$1" \
    "$(field "$1" frames_tracked)/$(field "$1" frames)" "$(field "$1" keyframes)" \
    "$(field "$1" landmarks)" "$(field "$1" ate_rmse_m)" "$(field "$1" local_ba_ms_median)" \
    "$(field "$1" local_ba_ms_max)" "$(field "$1" total_reprojection_error)" \
    "$(field "$1" full_ba_reprojection_error)" "$(field "$1" wall_seconds)"
}
header() {
  echo "| run | tracked | keyframes | landmarks | ATE m | local/submap BA ms median | max | cost as mapped | after complete BA | wall s |"
  echo "|---|---|---|---|---|---|---|---|---|---|"
}
# p95 of local_ms over the adjustments whose map_keyframes lie in [lo, hi).
p95() {
  awk -F, -v lo="$2" -v hi="$3" 'NR > 1 && $2 >= lo && $2 < hi {print $3}' "$1" | sort -g |
    awk '{a[NR] = $1} END {if (NR == 0) print "nan"; else print a[int(0.95 * (NR - 1) + 1.5)]}'
}

for part in "${parts[@]}"; do
  case "$part" in
  fig12a)
    # Local adjustment time against the map's size: SCISM (threaded, as it runs live) on 5000
    # frames of the long rendered path with keyframes twice as dense as the default (>= 500
    # keyframes), and the complete adjustment at every keyframe on its first 900 frames.
    long="$(render long 5000)"
    reconstruct fig12a_scism "$long" --mapping=scism --threaded_mapping --keyframe_translation=0.035 $tree
    reconstruct fig12a_full "$long" --mapping=full --threaded_mapping --keyframe_translation=0.035 \
      --last_frame=900 $tree
    cp "$work/fig12a_scism/adjustments.csv" "$results/fig12a_scism.csv"
    cp "$work/fig12a_full/adjustments.csv" "$results/fig12a_full.csv"
    "$bin/rba_plot" --out="$results/fig12a.svg" --title="Local adjustment time (Fig. 12a)" \
      --x=map_keyframes --x_label="keyframes in the map" \
      --series="scism:$results/fig12a_scism.csv,full:$results/fig12a_full.csv" \
      --panels=local_ms --y_labels="adjustment ms"
    last=$(awk -F, 'NR > 1 {k = $2} END {print k}' "$results/fig12a_scism.csv")
    header; summary fig12a_scism; summary fig12a_full
    echo "scism: keyframes $last; p95 local ms at 75-125 keyframes $(p95 "$results/fig12a_scism.csv" 75 125)," \
      "over the last 100 keyframes $(p95 "$results/fig12a_scism.csv" $((last - 100)) $((last + 1)))"
    echo "full: p95 ms at 75-125 keyframes $(p95 "$results/fig12a_full.csv" 75 125)," \
      "at 150-200 $(p95 "$results/fig12a_full.csv" 150 200)"
    ;;
  fig12b)
    # Total cost (every inlier, crossing measurements included) as the mapping leaves the map,
    # and after a complete adjustment of a copy, every 10 keyframes; sequential (deterministic).
    # Variants: the paper's SCISM (crossing measurements excluded), retained in the local
    # problem (section 7.3), retained in both problems; each with a bulk adjustment that counts
    # as done after 4 local ones (a lagging bulk), and both retentions also with a bulk that
    # keeps pace (done after every local one). The reference: the complete adjustment at every
    # keyframe (full), whose gap is what the frontend's outlier flagging after each adjustment
    # leaves. Two runs at a time (2 cores).
    long="$(render long 3000)"
    variants=(excluded retained both both_every1 full)
    for variant in "${variants[@]}"; do
      case $variant in
        excluded) extra="--mapping=scism --bulk_every=4" ;;
        retained) extra="--mapping=scism --bulk_every=4 --retain_bulk_measurements" ;;
        both) extra="--mapping=scism --bulk_every=4 --retain_bulk_measurements --retain_local_measurements" ;;
        both_every1) extra="--mapping=scism --bulk_every=1 --retain_bulk_measurements --retain_local_measurements" ;;
        full) extra="--mapping=full" ;;
      esac
      reconstruct fig12b_$variant "$long" --last_frame=1500 --checkpoint_every=10 $tree $extra &
      case $variant in retained | both_every1) wait ;; esac
    done
    wait
    for variant in "${variants[@]}"; do
      cp "$work/fig12b_$variant/checkpoints.csv" "$results/fig12b_$variant.csv"
    done
    "$bin/rba_plot" --out="$results/fig12b.svg" --title="Total reprojection cost (Fig. 12b)" \
      --x=keyframes --series="scism:$results/fig12b_excluded.csv,retained locally:$results/fig12b_retained.csv,retained in both:$results/fig12b_both.csv,both (bulk keeps pace):$results/fig12b_both_every1.csv,full:$results/fig12b_full.csv" \
      --panels="total_cost+complete_cost;gap_percent" --y_labels="cost;gap %" --markers
    header; for variant in "${variants[@]}"; do summary fig12b_$variant; done
    for variant in "${variants[@]}"; do
      echo "$variant: gap % at each checkpoint:" \
        "$(awk -F, 'NR > 1 {printf "%s:%.2f ", $1, $6}' "$results/fig12b_$variant.csv")"
    done
    ;;
  fig12b_threaded)
    # Fig. 12b as the mapping threads run: every 10 keyframes the map is copied as they have it
    # at that moment (--checkpoint_live; the newest keyframe is then not adjusted yet) and a
    # complete adjustment of the copy measures what they have left undone. The paper's SCISM,
    # both retentions, the complete bulk and full; one run at a time (threaded runs differ).
    long="$(render long 3000)"
    variants=(scism both complete full)
    for variant in "${variants[@]}"; do
      case $variant in
        scism) extra="--mapping=scism" ;;
        both) extra="--mapping=scism --retain_bulk_measurements --retain_local_measurements" ;;
        complete) extra="--mapping=scism --retain_bulk_measurements --complete_bulk" ;;
        full) extra="--mapping=full" ;;
      esac
      reconstruct fig12b_threaded_$variant "$long" --threaded_mapping --last_frame=1500 \
        --checkpoint_every=10 --checkpoint_live $tree $extra
      cp "$work/fig12b_threaded_$variant/checkpoints.csv" "$results/fig12b_threaded_$variant.csv"
    done
    "$bin/rba_plot" --out="$results/fig12b_threaded.svg" \
      --title="Total reprojection cost while the mapping threads run (Fig. 12b, threaded)" \
      --x=keyframes --series="scism:$results/fig12b_threaded_scism.csv,retained in both:$results/fig12b_threaded_both.csv,complete bulk:$results/fig12b_threaded_complete.csv,full:$results/fig12b_threaded_full.csv" \
      --panels="total_cost+complete_cost;gap_percent" --y_labels="cost;gap %" --markers
    header; for variant in "${variants[@]}"; do summary fig12b_threaded_$variant; done
    for variant in "${variants[@]}"; do
      echo "$variant: gap % at each checkpoint:" \
        "$(awk -F, 'NR > 1 {printf "%s:%.2f ", $1, $6}' "$results/fig12b_threaded_$variant.csv")"
    done
    ;;
  table1)
    # SCISM against conventional submapping on the same frames (Table 1 and Fig. 15: how much
    # a complete adjustment removes from each), every mapping threaded (as it runs live), and
    # submapping sequential too.
    long="$(render long 3000)"
    runs=(table1_scism table1_scism_both table1_scism_complete table1_submap table1_submap_seq
          table1_full)
    for run in "${runs[@]}"; do
      case $run in
        table1_scism) extra="--mapping=scism --threaded_mapping" ;;
        table1_scism_both) extra="--mapping=scism --threaded_mapping --retain_bulk_measurements --retain_local_measurements" ;;
        table1_scism_complete) extra="--mapping=scism --threaded_mapping --retain_bulk_measurements --complete_bulk" ;;
        table1_submap) extra="--mapping=submap --threaded_mapping" ;;
        table1_submap_seq) extra="--mapping=submap" ;;
        table1_full) extra="--mapping=full --threaded_mapping" ;;
      esac
      reconstruct $run "$long" --last_frame=1500 $tree $extra
    done
    header; for run in "${runs[@]}"; do summary $run; done
    for run in "${runs[@]}"; do
      echo "$run: adjustment ms mean and max" \
        "$(awk -F, 'NR > 1 {s += $3; n++; if ($3 > m) m = $3} END {print s / n, m}' "$work/$run/adjustments.csv")"
    done
    for run in "${runs[@]}"; do
      echo "$run: submaps $(field $run submaps), bulk/join adjustments $(field $run bulk_ba_count)"
    done
    ;;
  fig12c)
    # Scale through a sharp 90-degree turn: keyframe spacing against the ground truth, per
    # window of 10 keyframes, on a synthetic L-shaped corridor revealed keyframe by keyframe
    # (the frontend loses the rendered turn90 sequence in its turn, so it cannot be used here).
    "$root/build/benchmarks/rba_scism_turn" --keyframes=120 --window=10 \
      --csv="$results/fig12c.csv" | tee "$work/fig12c.out"
    "$bin/rba_plot" --out="$results/fig12c.svg" --title="Keyframe spacing through a 90-degree turn (Fig. 12c)" \
      --x=first_keyframe --x_label="first keyframe of the window (turn at 57-63)" \
      --series="run:$results/fig12c.csv" --panels="full_spacing+scism_spacing+scism_retained_spacing+scism_both_spacing" \
      --y_labels="spacing / truth (first window = 1)" --markers
    ;;
  real)
    desk="$data/vamr/desk_checkerboard_736"
    for mapping in ptam full scism scism_both; do
      flags="--mapping=$mapping"
      [ $mapping = scism_both ] &&
        flags="--mapping=scism --retain_bulk_measurements --retain_local_measurements"
      reconstruct real_desk_$mapping "$desk" $flags
      "$bin/rba_reconstruct" --dataset=kitti --path="$data/kitti/odometry_06_first51" \
        --out="$work/real_kitti_$mapping" --progress=false $flags \
        --keyframe_min_frames=1 --coarse_radius=80 --fine_radius=16 --keyframe_search_budget=0 \
        > "$work/real_kitti_$mapping.log" 2>&1
    done
    header
    for mapping in ptam full scism scism_both; do summary real_desk_$mapping; done
    for mapping in ptam full scism scism_both; do summary real_kitti_$mapping; done
    ;;
  index)
    # The plots inline (their XML declaration dropped), the tables as text: no file beside it
    # is needed to view it.
    escape() { sed -e 's/&/\&amp;/g' -e 's/</\&lt;/g' -e 's/>/\&gt;/g' "$1"; }
    {
      echo '<!DOCTYPE html>'
      echo '<html lang="en"><head><meta charset="utf-8"><title>SCISM figures</title>'
      echo '<style>body { font-family: sans-serif; max-width: 1100px; margin: 1.5em auto; }'
      echo 'svg { max-width: 100%; height: auto; border: 1px solid #ddd; } pre { background: #f6f6f6; padding: 0.5em; overflow-x: auto; }</style>'
      echo '</head><body><h1>SCISM figures (benchmarks/scism_figures.sh)</h1>'
      for svg in "$results"/*.svg; do
        [ -f "$svg" ] || continue
        name="$(basename "$svg" .svg)"
        echo "<section><h2>$name</h2>"
        sed '/^<?xml/d' "$svg"
        [ -f "$results/$name.txt" ] && { echo "<pre>"; escape "$results/$name.txt"; echo "</pre>"; }
        echo "</section>"
      done
      for txt in "$results"/*.txt; do
        [ -f "$txt" ] && [ ! -f "${txt%.txt}.svg" ] || continue
        echo "<section><h2>$(basename "$txt" .txt)</h2><pre>"; escape "$txt"; echo "</pre></section>"
      done
      echo '</body></html>'
    } > "$results/index.html.tmp"
    mv "$results/index.html.tmp" "$results/index.html"
    echo "wrote $results/index.html"
    ;;
  *) echo "unknown part '$part' (fig12a fig12b fig12b_threaded table1 fig12c real index)" >&2; exit 1 ;;
  esac
done
