#!/usr/bin/env bash
# Builds every test with AddressSanitizer and UndefinedBehaviorSanitizer in build-asan/ and runs
# the whole suite (the package test's consumer linked with the same flags); any report fails
# it. Run by .ci/run after the tests; assumes scripts/setup_debian.sh has run.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
build="$root/build-asan"
mkdir -p "$build"
werror=OFF
[ "${RBA_WERROR:-0}" = 1 ] && werror=ON
# -O1: the sanitizers' usual level, several times faster than -O0 for the solver tests.
# Without use-after-scope poisoning: it poisons and unpoisons every stack temporary as its
# scope ends, and Eigen's small fixed-size temporaries in the solver's inner loops made it
# half of the suite's time (RELIABILITY.md, "CI time"). Out-of-bounds accesses on the heap and
# the stack, use after free, double free, leaks and UBSan (vptr aside: CMakeLists.txt) stay.
cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g -fno-sanitize-address-use-after-scope" \
  -DRBA_SANITIZER=address -DRBA_BUILD_BENCHMARKS=OFF -DRBA_WERROR="$werror" \
  > "$build/configure.log" || { cat "$build/configure.log"; exit 1; }
cmake --build "$build" -j "$(nproc)"
# Leaks are reported too; halt on the first error of any kind. The signal tests run the tool
# under stdbuf, whose LD_PRELOAD library then comes before ASan's runtime: harmless, but ASan
# refuses to start unless told not to check the order.
export ASAN_OPTIONS="halt_on_error=1 detect_leaks=1 abort_on_error=0 exitcode=66 verify_asan_link_order=0"
export UBSAN_OPTIONS="halt_on_error=1 print_stacktrace=1 exitcode=67"
cd "$build"
ctest --output-on-failure -j "$(nproc)" --timeout 900
