#!/usr/bin/env bash
# Builds the tests of the threaded modules (the split mappers, the MapAdjuster seam, SlamSystem's
# mapping thread, the Schur minimiser's parts and the trajectory refiner's) with ThreadSanitizer
# in build-tsan/ and runs them; fails on any report that test/tsan.supp does not suppress. Run by
# .ci/run after the tests; assumes scripts/setup_debian.sh has run.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
build="$root/build-tsan"
# Each entry: test binary and the gtest filter of its tests that start threads (the others run
# single-threaded, where ThreadSanitizer has nothing to check).
runs=("scism_mapper_test:*Threaded*:*ANewKeyframe*:*LowerPriority*" "scism_adjuster_test:*Mutex*:*Behind*" "submap_adjuster_test:*Threaded*"
      "map_adjuster_test:*Mutex*" "ptam_adjuster_test:*Threaded*"
      "slam_system_test:*MappingThread*:*MapCounts*" "schur_minimizer_test:*Threads*:*Sparse*"
      "trajectory_refiner_test:*ReoptimisesFrames*")
tests=()
for run in "${runs[@]}"; do tests+=("${run%%:*}"); done
mkdir -p "$build"
cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DRBA_SANITIZER=thread \
  -DRBA_BUILD_TOOLS=OFF -DRBA_BUILD_BENCHMARKS=OFF > "$build/configure.log" \
  || { cat "$build/configure.log"; exit 1; }
cmake --build "$build" -j "$(nproc)" --target "${tests[@]}"
export TSAN_OPTIONS="suppressions=$root/test/tsan.supp halt_on_error=1 exitcode=66 second_deadlock_stack=1"
status=0
for run in "${runs[@]}"; do
  t="${run%%:*}"
  echo "== ThreadSanitizer: $t --gtest_filter=${run#*:}"
  if ! "$build/test/$t" --gtest_brief=1 --gtest_filter="${run#*:}"; then
    echo "ThreadSanitizer run of $t failed (a data race or a test failure above)" >&2
    status=1
  fi
done
exit $status
