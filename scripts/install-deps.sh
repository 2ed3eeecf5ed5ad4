#!/usr/bin/env bash
# Installs the Debian 12 packages orient needs to build, test and plot (run as root);
# python3-distributed (Dask) is for orient.run_files on a cluster and its test.
set -euo pipefail
export DEBIAN_FRONTEND=noninteractive
SUDO=""
[ "$(id -u)" -ne 0 ] && SUDO="sudo"
$SUDO apt-get update
$SUDO apt-get install -y --no-install-recommends \
  g++ cmake make pkg-config \
  libeigen3-dev libcli11-dev libfmt-dev libhdf5-dev libfftw3-dev nlohmann-json3-dev \
  libgtest-dev libgmock-dev libbenchmark-dev \
  python3 python3-dev pybind11-dev python3-numpy python3-matplotlib python3-h5py python3-pytest \
  python3-distributed \
  chromium  # headless browser: the report page test (tests/test_report.cpp) opens index.html in it
