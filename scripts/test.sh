#!/usr/bin/env bash
# Sets everything up on Debian 12 and runs every test.
# Tests that read ../shared/data skip when it is absent, unless RBA_REQUIRE_DATA=1 (as in CI).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
bash "$root/scripts/setup_debian.sh"
bash "$root/scripts/build.sh"
cd "$root/build"
ctest --output-on-failure -j "$(nproc)" --timeout 300
