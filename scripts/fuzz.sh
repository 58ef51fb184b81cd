#!/usr/bin/env bash
# Fuzzes every parser (fuzz/parsers.cc) with libFuzzer, AddressSanitizer and
# UndefinedBehaviorSanitizer, for FUZZ_SECONDS each (default 30; as many parsers at a time as
# there are cores), starting from a seed corpus of the shared data's files of that kind
# (../shared/data, when present) and of fuzz/seeds/
# (a small map file: the map file's fuzzers; map_file_body's inputs get their header and
# checksum made to fit, so that it reaches the sections). Builds build-fuzz/
# with clang; skips with a message when clang is not installed. A crash ends that fuzzer with
# the reproducing input kept in build-fuzz/crashes/ (make it a regression test); the others
# finish, then the script prints the crashing fuzzer's log and fails.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
seconds="${FUZZ_SECONDS:-30}"
if ! command -v clang++ > /dev/null; then
  echo "fuzz.sh: clang++ is not installed; skipping the fuzzers (apt-get install clang)"
  exit 0
fi
build="$root/build-fuzz"
data="$root/../shared/data"
mkdir -p "$build"
cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_COMPILER=clang++ \
  -DRBA_BUILD_FUZZERS=ON -DRBA_BUILD_TESTS=OFF -DRBA_BUILD_TOOLS=OFF -DRBA_BUILD_BENCHMARKS=OFF \
  > "$build/configure.log" || { cat "$build/configure.log"; exit 1; }

# Each parser and the shared files that seed it.
declare -A seeds=(
  [bal]="bal/dubrovnik_subsets/*.txt bal/shrunk/*"
  [calibration_yaml]="vamr/desk_checkerboard_736/calibration.yaml"
  [tum_list]="vamr/desk_checkerboard_736/rgb.txt"
  [tum_trajectory]="vamr/desk_checkerboard_736/groundtruth.txt"
  [euroc_csv]="euroc/V1_01_easy_95f/mav0/cam0/data.csv"
  [euroc_sensor_yaml]="euroc/V1_01_easy_95f/mav0/cam0/sensor.yaml euroc/V1_01_easy_95f/mav0/cam1/sensor.yaml"
  [euroc_groundtruth]="euroc/V1_01_easy_95f/mav0/state_groundtruth_estimate0/data.csv"
  [kitti_calib]="kitti/odometry_06_first51/sequences/*/calib.txt kitti/odometry_07_first160/sequences/*/calib.txt"
  [kitti_times]="kitti/odometry_06_first51/sequences/*/times.txt"
  [kitti_poses]="kitti/odometry_06_first51/poses/*.txt"
  [map_file]=""
  [map_file_body]=""
)
parsers=(bal calibration_yaml tum_list tum_trajectory euroc_csv euroc_sensor_yaml
         euroc_groundtruth kitti_calib kitti_times kitti_poses map_file map_file_body)
targets=()
for parser in "${parsers[@]}"; do targets+=("fuzz_$parser"); done
cmake --build "$build" -j "$(nproc)" --target "${targets[@]}"

mkdir -p "$build/crashes"
rm -f "$build"/fuzz_*.rc
# The parsers are fuzzed side by side, one per core: each still gets its FUZZ_SECONDS.
jobs="$(nproc)"
fuzz_one() {  # parser; its log and exit status land in build-fuzz/
  local parser="$1" corpus="$build/corpus/$1"
  mkdir -p "$corpus"
  if [ -d "$root/fuzz/seeds/$parser" ]; then cp "$root/fuzz/seeds/$parser/"* "$corpus/"; fi
  if [ -d "$data" ]; then
    for pattern in ${seeds[$parser]}; do
      for file in $data/$pattern; do
        [ -f "$file" ] && cp "$file" "$corpus/seed_$(basename "$(dirname "$file")")_$(basename "$file")"
      done
    done
  fi
  echo "== fuzz_$parser: ${seconds} s from $(ls "$corpus" | wc -l) inputs"
  local rc=0
  "$build/fuzz/fuzz_$parser" "$corpus" -max_total_time="$seconds" -max_len=65536 \
    -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 \
    -artifact_prefix="$build/crashes/${parser}_" > "$build/fuzz_$parser.log" 2>&1 || rc=$?
  echo "$rc" > "$build/fuzz_$parser.rc"
}
running=0
for parser in "${parsers[@]}"; do
  fuzz_one "$parser" &
  running=$((running + 1))
  if [ "$running" -ge "$jobs" ]; then
    wait -n || true
    running=$((running - 1))
  fi
done
wait
status=0
summary=()
for parser in "${parsers[@]}"; do
  log="$build/fuzz_$parser.log"
  if [ "$(cat "$build/fuzz_$parser.rc" 2> /dev/null || echo missing)" != 0 ]; then
    echo "fuzz_$parser found a crash, a hang or a leak; see $log and $build/crashes/" >&2
    tail -30 "$log" >&2
    status=1
  fi
  runs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' || echo "?")
  summary+=("fuzz_$parser: $runs executions in $seconds s")
done
printf '%s\n' "${summary[@]}"
exit $status
