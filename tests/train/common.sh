# Sourced by the scripts beside it: Debian's python with torch and numpy as $py, or exit 77
# (skipped); a scratch folder $tmp, removed on exit; one thread.
py=/usr/bin/python3
if ! "$py" -c "import torch, numpy" 2>/dev/null; then
  echo "skipped: $py lacks torch or numpy (Debian python3-torch, python3-numpy)"
  exit 77
fi
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
export OMP_NUM_THREADS=1
