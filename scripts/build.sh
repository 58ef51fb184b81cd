#!/usr/bin/env bash
# Configures and builds the project (Release) in build/ beside this script's repository.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
cmake -S "$root" -B "$root/build" -DCMAKE_BUILD_TYPE=Release > "$root/build.configure.log" \
  || { cat "$root/build.configure.log"; exit 1; }
cmake --build "$root/build" -j "$(nproc)"
