#!/usr/bin/env bash
# Installs what blendedpc needs to build, test and convert, from Debian packages.
# Idempotent: installs only what is missing; runs 'apt-get update' once if needed.
set -euo pipefail

pkgs=(
  build-essential cmake pkg-config
  libeigen3-dev libflann-dev libcli11-dev nlohmann-json3-dev libgtest-dev
  zlib1g-dev libpng-dev libopenblas-dev
  python3-torch python3-numpy python3-onnx
)
# Optional extras for the Slurm test (issue: batch evaluation) are added by
# that test's own setup step.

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
