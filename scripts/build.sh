#!/usr/bin/env bash
# Configures and builds the project (Release) in build/ beside this script's repository.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
# RBA_WERROR=1 (as .ci/run sets it): a compiler warning fails the build.
werror=OFF
[ "${RBA_WERROR:-0}" = 1 ] && werror=ON
cmake -S "$root" -B "$root/build" -DCMAKE_BUILD_TYPE=Release -DRBA_WERROR="$werror" \
  > "$root/build.configure.log" \
  || { cat "$root/build.configure.log"; exit 1; }
cmake --build "$root/build" -j "$(nproc)"
