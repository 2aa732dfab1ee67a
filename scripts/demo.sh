#!/usr/bin/env bash
# The main job on a fresh machine: set up, build, then edit a real chair with
# "shorter legs" using the bundled default models, and say where the outputs are.
#
# The example shape is a real CC0 chair from Debian's sweethome3d-furniture
# package (BlendSwap-CC-0 library, "Chair" by Ingoenius, CC0-1.0).
#
# The bundled default models (data/models/) are a small model this project
# trained on procedural furniture (scripts/train/): Inpaint-E at width
# 128, 256 points, with its own text tower and part segmenters, and no upsampler.
# What it can and cannot do is in data/models/README.md. For the published
# models, convert the released checkpoints (README: "Getting the real models")
# and pass --models DIR or set BLENDEDPC_MODELS.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$here"
scripts/setup.sh
build="${BUILD_DIR:-build}"
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$build" -j "$(nproc)" --target blendedpc
bin="$build/tools/blendedpc/blendedpc"

models="${BLENDEDPC_MODELS:-$here/data/models}"
if [ ! -f "$models/inpaint-e-chair.safetensors" ]; then
  echo "demo: no inpaint-e-chair.safetensors in $models (the bundled models are tracked in git under" \
       "data/models/; restore them with 'git checkout -- data/models', or set BLENDEDPC_MODELS)" >&2
  exit 1
fi
# A real chair mesh: Debian's sweethome3d-furniture (CC0 BlendSwap library).
work="$here/blendedpc-out/demo-input"
mkdir -p "$work"
chair="$work/chair2.obj"
if [ ! -f "$chair" ]; then
  lib=/usr/share/sweethome3d/furniture/BlendSwap-CC-0.sh3f
  if [ ! -f "$lib" ]; then
    echo "demo: installing Debian's sweethome3d-furniture for a real example chair"
    export DEBIAN_FRONTEND=noninteractive
    apt-get install -y -qq --no-install-recommends sweethome3d-furniture unzip >/dev/null 2>&1 ||
      { apt-get update -qq && apt-get install -y -qq --no-install-recommends sweethome3d-furniture unzip >/dev/null; }
  fi
  unzip -o -q -j "$lib" 'blendswap-cc-0/chair2/*' -d "$work"
fi

out="$here/blendedpc-out/demo-chair-shorter-legs"
echo "demo: editing $chair with \"shorter legs\" (models: $models)"
# --render: input/copy/masked/output PNGs and before_after.png (input | output), one scale for all
# The category comes from the file name (chair2.obj), the part from the prompt; a models folder
# without an upsampler edits at its base resolution and says so. --html: viewer.html beside the outputs.
"$bin" edit --in "$chair" --prompt "shorter legs" --models "$models" --out "$out" --render --html "$@"
echo
echo "demo: outputs in $out (before_after.png: input left, edit right)"
echo "demo: open $out/viewer.html in a browser to turn the shape and flip between before and after"
ls -1 "$out"
