#!/usr/bin/env bash
# Installs the build tree into a temporary prefix and checks the package as a user gets it:
# the header layout (include/rba/<module>/), the components (test/package/CMakeLists.txt,
# configured with OpenCV hidden), and the examples/ programs built against it and run:
# solve_bal and build_map configured with OpenCV hidden (the solver needs none), track_frames
# with the frontend component, and a frontend request without OpenCV refused naming it.
#   run.sh BUILD_DIR [FLAGS [DATA_DIR]]
# FLAGS are compiler and linker flags for the consumers (a sanitized build's libraries need the
# sanitizer's runtime). The runs on recorded data (DATA_DIR, else $RBA_DATA_DIR, else
# ../shared/data) are skipped with a message when it is missing, or fail with RBA_REQUIRE_DATA=1.
set -euo pipefail
build_dir="$1"
flags="${2:-}"
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
data="${RBA_DATA_DIR:-${3:-$root/../shared/data}}"
# A fixed folder in the build tree (emptied first), so that ccache serves a rerun's compiles.
work="$(cd "$build_dir" && pwd)/package_test"
rm -rf "$work"
mkdir -p "$work"
launcher=()
command -v ccache > /dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
fail() { echo "package test: $*" >&2; exit 1; }
cmake --install "$build_dir" --prefix "$work/install" > "$work/install.log"
prefix="$work/install"

# Headers under include/rba/, nothing in include/ beside it; no OpenCV in the solver's export set.
for header in rba/rba/map.h rba/rba/bundle_adjuster.h rba/frontend/slam_system.h \
              rba/split_map/scism_mapper.h; do
  [ -f "$prefix/include/$header" ] || fail "missing include/$header"
done
[ "$(ls "$prefix/include")" = rba ] || fail "include/ holds more than rba/: $(ls "$prefix/include")"
cmake_dir="$prefix/lib/cmake/rba"
[ -d "$cmake_dir" ] || cmake_dir="$(dirname "$(find "$prefix" -name rbaConfig.cmake | head -1)")"
if grep -qi opencv "$cmake_dir/rba_rba_targets.cmake"; then
  fail "rba_rba_targets.cmake mentions OpenCV"
fi
if grep -rq "/usr/include" "$cmake_dir"; then
  fail "the package's CMake files name a path of this machine: $(grep -rl /usr/include "$cmake_dir")"
fi

configure() {  # configure SOURCE BINARY ARGS...: fails with the log shown
  local source="$1" binary="$2"
  shift 2
  cmake -S "$source" -B "$binary" -DCMAKE_PREFIX_PATH="$prefix" -DCMAKE_BUILD_TYPE=Release \
    -DCMAKE_CXX_FLAGS="$flags" -DCMAKE_EXE_LINKER_FLAGS="$flags" "${launcher[@]}" "$@" \
    > "$binary.log" 2>&1 ||
    { cat "$binary.log"; fail "configuring $source failed"; }
}
build() {  # build BINARY [TARGET]
  cmake --build "$1" ${2:+--target "$2"} > "$1.build.log" 2>&1 ||
    { cat "$1.build.log"; fail "building $1 failed"; }
}
data_file() {  # data_file PATH: 0 if present; else skip (1) or fail with RBA_REQUIRE_DATA=1
  [ -e "$1" ] && return 0
  [ "${RBA_REQUIRE_DATA:-0}" = 1 ] && fail "data '$1' is missing (RBA_REQUIRE_DATA=1)"
  echo "package test: skipped the run on '$1': missing (set RBA_DATA_DIR)"
  return 1
}

configure "$here" "$work/check" -DCMAKE_DISABLE_FIND_PACKAGE_OpenCV=ON

# The solver alone, OpenCV hidden from the search.
configure "$root/examples" "$work/solver" -DRBA_EXAMPLES_TRACKER=OFF \
  -DCMAKE_DISABLE_FIND_PACKAGE_OpenCV=ON
grep -q "^OpenCV_DIR:" "$work/solver/CMakeCache.txt" && fail "the solver's configure looked for OpenCV"
build "$work/solver"
"$work/solver/build_map"
bal="$data/bal/shrunk/bal-ladybug-problem-49-7776-pre-shrink-1800.txt"
if data_file "$bal"; then
  for frame in relative global; do "$work/solver/solve_bal" "$bal" "$frame"; done
fi
if "$work/solver/solve_bal" "$work/no_such_problem.txt" 2> "$work/error.txt"; then
  fail "solve_bal succeeded on a missing file"
fi
grep -q "no_such_problem.txt" "$work/error.txt" || fail "solve_bal's error names no file: $(cat "$work/error.txt")"

# Asking for the frontend without OpenCV fails, and says that OpenCV is what is missing.
if cmake -S "$root/examples" -B "$work/no_opencv" -DCMAKE_PREFIX_PATH="$prefix" \
     -DCMAKE_DISABLE_FIND_PACKAGE_OpenCV=ON > "$work/no_opencv.log" 2>&1; then
  fail "find_package(rba COMPONENTS frontend) succeeded with OpenCV hidden"
fi
grep -q OpenCV "$work/no_opencv.log" || { cat "$work/no_opencv.log"; fail "the failure does not name OpenCV"; }

# The tracker, frame by frame, with the frontend component.
configure "$root/examples" "$work/all"
build "$work/all" track_frames
kitti="$data/kitti/odometry_06_first51"
if data_file "$kitti"; then
  "$work/all/track_frames" kitti "$kitti" 40 > "$work/track.txt"
  tail -1 "$work/track.txt"
  read -r tracked _ total _ < <(tail -1 "$work/track.txt")
  [ "$tracked" -ge $((total / 2)) ] || fail "track_frames tracked $tracked of $total frames"
fi
echo "package test: passed"
