#!/usr/bin/env bash
# Formats every C++ file of the repository with clang-format (.clang-format); with --check,
# changes nothing and fails, listing the files, when any file is not formatted.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
cd "$root"
if ! command -v clang-format > /dev/null; then
  echo "format.sh: clang-format is not installed (apt-get install clang-format)" >&2
  exit 1
fi
# Tracked files and new ones not yet added (untracked, not ignored), so a new file is formatted
# (and checked) before its first commit.
mapfile -t files < <(git ls-files --cached --others --exclude-standard '*.cc' '*.h')
if [ "${1:-}" = --check ]; then
  unformatted=()
  for f in "${files[@]}"; do
    clang-format --style=file "$f" | cmp -s - "$f" || unformatted+=("$f")
  done
  if [ ${#unformatted[@]} -gt 0 ]; then
    echo "format.sh: ${#unformatted[@]} files are not clang-formatted (run scripts/format.sh):" >&2
    printf '  %s\n' "${unformatted[@]}" >&2
    exit 1
  fi
  echo "format.sh: all ${#files[@]} files formatted"
else
  clang-format --style=file -i "${files[@]}"
fi
