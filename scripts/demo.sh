#!/usr/bin/env bash
# The main job on a fresh machine: set up, build, then edit a real chair with
# "shorter legs" using the bundled default models, and say where the outputs are.
#
# The example shape is a real CC0 chair from Debian's sweethome3d-furniture
# package (BlendSwap-CC-0 library, "Chair" by Ingoenius, CC0-1.0).
#
# IMPORTANT: the bundled default models are tiny generated test models with
# random weights (tools/make-tiny-weights). Their edits are NOT meaningful; they
# show that the whole pipeline runs. For real edits convert the released
# checkpoints (README: "Getting the real models") and pass --models DIR.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$here"
scripts/setup.sh
build="${BUILD_DIR:-build}"
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$build" -j "$(nproc)" --target blendedpc make-tiny-weights
bin="$build/tools/blendedpc/blendedpc"

models="${BLENDEDPC_MODELS:-$here/data/models}"
if [ ! -f "$models/inpaint-e-chair.safetensors" ]; then
  echo "demo: generating the tiny default models into $models"
  "$build/tools/make-tiny-weights/make-tiny-weights" --out "$models"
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
echo "demo: editing $chair with \"shorter legs\" (tiny random models: the edit is not meaningful)"
# --render: input/copy/masked/output PNGs and before_after.png (input | output), one scale for all
"$bin" edit --in "$chair" --category chair --prompt "shorter legs" --models "$models" --out "$out" --render "$@"
echo
echo "demo: outputs in $out (before_after.png: input left, edit right)"
ls -1 "$out"
echo "demo: note: these came from tiny random test models; see README 'Getting the real models' for real edits."
