#!/usr/bin/env bash
# Installs every system package vmdsm needs on Debian 12, and nothing that is already there.
# Idempotent: `apt-get` runs only when a package is missing. Needs root (or sudo) for that.
set -euo pipefail

PACKAGES=(
  build-essential cmake ninja-build pkg-config git
  clang                 # CI's sanitizer build (ASan, UBSan and -Wthread-safety) in .ci/run
  liburing-dev          # io_uring (message layer, brick reads)
  libglm-dev            # vector maths
  libopenimageio-dev    # PNG / EXR output
  libgtest-dev          # unit tests
  libcli11-dev          # command line
  help2man              # man pages from --help (cmake --install)
  nlohmann-json3-dev    # JSON headers, scenes, sessions
  zlib1g-dev            # gzip (NRRD, NIfTI .nii.gz, raw.gz)
  libtiff-dev           # TIFF stacks (vmdsm brick)
  libexpat1-dev         # VTK XML image data (.vti)
  libhdf5-dev           # HDF5 datasets
  libdcmtk-dev          # DICOM series (DCMTK)
  libssl-dev            # HMAC-SHA256 peer authentication
  libboost-dev          # Boost.Beast HTTP/WebSocket for the viewer
  libjpeg-dev           # JPEG frames for the viewer
  openmpi-bin libopenmpi-dev  # `mpirun` launch tests; the MPI bootstrap built with Open MPI
  mpich libmpich-dev    # ... and with MPICH (a second program, vmdsm-mpich, for the tests)
  python3 python3-matplotlib  # plots in docs/
  python3-dev pybind11-dev python3-pybind11  # the Python module (import vmdsm; docs/python.md)
  python3-numpy python3-pytest  # its arrays and its tests (tests/python)
  procps psmisc         # ps/pkill used by cluster tests
  time bc               # /usr/bin/time -v and arithmetic in bench/bricking_bench.sh
  iproute2              # ip netns, tc: the emulated gigabit cluster of bench/netns_cluster.py
  chromium nodejs       # browser test of `vmdsm view` (playwright-core from npm drives /usr/bin/chromium)
)

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done
# Debian's nodejs ships without npm (NodeSource's includes it): add Debian's npm only if absent.
if ! command -v npm >/dev/null; then missing+=(npm); fi

if ((${#missing[@]} == 0)); then
  echo "setup: all ${#PACKAGES[@]} packages present"
  exit 0
fi

echo "setup: installing ${missing[*]}"
SUDO=""
if [[ $(id -u) -ne 0 ]]; then
  if command -v sudo >/dev/null; then SUDO=sudo; else
    echo "setup: need root to install: ${missing[*]}" >&2; exit 1
  fi
fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
echo "setup: done"
