#!/usr/bin/env bash
# Installs the Debian 12 packages the project needs, only those that are missing; arguments
# name more packages (.ci/run adds clang and clang-format for the fuzzers and the format check,
# colmap for the test that COLMAP reads our models, chromium for the test that renders
# report.html). pybind11-dev, python3-dev and python3-numpy build and test the Python module pyrba.
set -euo pipefail
packages=(build-essential cmake ccache libceres-dev libeigen3-dev libsuitesparse-dev
          libgflags-dev libgoogle-glog-dev libgtest-dev libbenchmark-dev libopencv-dev
          pybind11-dev python3-dev python3-numpy "$@")
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing ${missing[*]}"
  sudo_cmd=()
  [ "$(id -u)" -eq 0 ] || sudo_cmd=(sudo)
  "${sudo_cmd[@]}" apt-get update -qq
  DEBIAN_FRONTEND=noninteractive "${sudo_cmd[@]}" apt-get install -y -qq "${missing[@]}"
fi
