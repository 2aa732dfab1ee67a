#!/usr/bin/env bash
# Installs what blendedpc needs to build, test and convert, from Debian packages.
# Idempotent: installs only what is missing; runs 'apt-get update' once if needed.
#   scripts/setup.sh              the build, test and convert packages
#   scripts/setup.sh --with-pcl   also libpcl-dev (~1 GB with VTK): the PCL interop (-DBLENDEDPC_WITH_PCL=ON)
set -euo pipefail
with_pcl=0
for arg in "$@"; do
  case "$arg" in
    --with-pcl) with_pcl=1 ;;
    *) echo "setup.sh: unknown option '$arg' (expected --with-pcl)" >&2; exit 2 ;;
  esac
done

# One package a line, with what it is for. Cross-compiling for arm64 (qemu-user,
# g++-aarch64-linux-gnu, the :arm64 -dev packages) is scripts/test-arm64.sh's
# own business: it installs those itself.
pkgs=(
  build-essential       # the C++20 compiler and make
  cmake                 # the build
  ninja-build           # the build tool scripts/test.sh picks: it compiles a library's sources while the
                        # libraries it needs still link, where make waits (sanitizer tree: 538 -> 386 s)
  pkg-config            # finds OpenBLAS (and blendedpc.pc for consumers)
  libeigen3-dev         # small dense linear algebra, vectorised activations (header-only)
  libcli11-dev          # the command line (header-only)
  nlohmann-json3-dev    # JSON: configs, reports, fixtures (header-only)
  libgtest-dev          # the unit, oracle and CLI tests
  zlib1g-dev            # .npz / zip readers (inflate)
  libpng-dev            # blendedpc render
  libopenblas-dev       # sgemm (the portable kernel path; its own CPU dispatch)
  libssl-dev            # sha256 of model and CSV files (libcrypto EVP)
  liblzf-dev            # tests only: writes real LZF streams for PCD binary_compressed
  help2man              # the man page generated from --help (optional: skipped if absent)
  python3-torch         # converters (scripts/convert.py) and test tools
  python3-numpy         # converters, test tools, the compressed .npz test input
  python3-onnx          # convert.py pointnet-onnx (ailia's PointNet .onnx) and its test
  libjs-three           # three.js, inlined into the viewer pages (blendedpc view, edit --html, serve)
  libcpp-httplib-dev    # the HTTP server of blendedpc serve (header-only)
  chromium              # tests only: the browser tests of the viewer and the web app
  chromium-driver       # tests only: Selenium's driver for headless Chromium
  python3-selenium      # tests only: drives the browser tests
  clang-14              # tests only: the libFuzzer harnesses (ctest -L fuzz, scripts/fuzz.sh)
  libclang-rt-14-dev    # tests only: libFuzzer and the sanitizer runtimes for clang
  ccache                # rebuilds of unchanged sources are free (scripts/test.sh uses it when present)
  pybind11-dev          # the Python module (python/, BLENDEDPC_PYTHON)
  python3-pybind11      # pybind11's CMake package for Debian's python3
  python3-pytest        # tests only: the Python module's tests (ctest -L python)
)
if [ "$with_pcl" = 1 ]; then
  pkgs+=(libpcl-dev)    # PCL interop: include/blendedpc/pcl.hpp, examples/pcl_edit, ctest -L pcl
fi
# The Slurm test's extras are installed by that test's own setup step.

missing=()
for p in "${pkgs[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  exit 0
fi

SUDO=""
if [ "$(id -u)" -ne 0 ]; then
  if command -v sudo >/dev/null 2>&1; then SUDO=sudo; else
    echo "setup.sh: missing packages (${missing[*]}) and not root; install them and retry" >&2
    exit 1
  fi
fi
echo "setup.sh: installing ${missing[*]}" >&2
export DEBIAN_FRONTEND=noninteractive
if ! $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null 2>&1; then
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi
