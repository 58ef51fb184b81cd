#!/usr/bin/env bash
# Installs the build tree into a temporary prefix and builds and runs test/package against it
# with find_package(rba). A second argument gives compiler and linker flags for the consumer
# (a sanitized build's: its libraries need the sanitizer's runtime).
set -euo pipefail
build_dir="$1"
flags="${2:-}"
source_dir="$(cd "$(dirname "$0")" && pwd)"
prefix="$(mktemp -d)"
trap 'rm -rf "$prefix"' EXIT
cmake --install "$build_dir" --prefix "$prefix/install" > "$prefix/install.log"
cmake -S "$source_dir" -B "$prefix/build" -DCMAKE_PREFIX_PATH="$prefix/install" \
  -DCMAKE_BUILD_TYPE=Release -DCMAKE_CXX_FLAGS="$flags" -DCMAKE_EXE_LINKER_FLAGS="$flags" \
  > "$prefix/configure.log" || { cat "$prefix/configure.log"; exit 1; }
cmake --build "$prefix/build" > "$prefix/build.log" || { cat "$prefix/build.log"; exit 1; }
"$prefix/build/consumer"
"$prefix/build/frontend_consumer"
