#!/usr/bin/env bash
# Downloads the public checkpoints BlendedPC uses, converts them to blendedpc weight
# files (scripts/convert.py) and fills a models directory. See README.md, "Getting the real models".
#
# Usage: scripts/get-models.sh [--models DIR] [--categories "chair table lamp"]
#                              [--downloads DIR] [--from-dir DIR] [--no-metrics]
#                              [--shapetalk-classifier DIR] [--changeit3d-part-predictors DIR]
#                              [--blendedpc PATH] [--keep-downloads] [--skip-sha256]
#
#   --models DIR        where the converted files go (default: $BLENDEDPC_MODELS, else data/models)
#   --categories LIST   BPCDiff categories (any of: airplane cap chair guitar knife lamp skateboard
#                       table; default "chair table lamp", the ones run_inference.py offers; "all")
#   --downloads DIR     where the originals are downloaded (default: DIR/.downloads); kept files whose
#                       sha256 matches are not fetched again
#   --from-dir DIR      no network: take the originals from DIR (same file names as the downloads)
#   --no-metrics        skip the evaluation models (CLIP ViT-B/32, ShapeTalk classifier)
#   --shapetalk-classifier DIR  a folder with ChangeIt3D's best_model.pkl (+ class_name_to_idx.pkl);
#                       ShapeTalk's files are distributed under its terms of use, not downloaded here
#   --changeit3d-part-predictors DIR  a folder with ChangeIt3D's best_seg_model_<class>.pth
#                       (its pretrained/part_predictors/shapenet_core_based/), for eval's ChangeIt3D l-GD;
#                       each becomes changeit3d-partseg-<class>.safetensors (ShapeTalk terms, not downloaded)
#   --blendedpc PATH    the blendedpc CLI used for 'blendedpc info' (default: on PATH, else build/)
#   --keep-downloads    keep the originals (default: delete DIR/.downloads once all converted)
#   --skip-sha256       do not check the published sha256 sums (for re-saved or test files)
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/.." && pwd)"
PY=/usr/bin/python3

# a checkout: data/models; installed (<prefix>/share/blendedpc/scripts): ../models
if [ -d "$root/data" ]; then default_models="$root/data/models"; else default_models="$root/models"; fi
models="${BLENDEDPC_MODELS:-$default_models}"
categories="chair table lamp"
downloads=""
from_dir=""
metrics=1
clf_dir=""
partseg_dir=""
bpc=""
keep=0
verify=1
while [ $# -gt 0 ]; do
  case "$1" in
    --models) models="$2"; shift 2 ;;
    --categories) categories="$2"; shift 2 ;;
    --downloads) downloads="$2"; shift 2 ;;
    --from-dir) from_dir="$2"; shift 2 ;;
    --no-metrics) metrics=0; shift ;;
    --shapetalk-classifier) clf_dir="$2"; shift 2 ;;
    --changeit3d-part-predictors) partseg_dir="$2"; shift 2 ;;
    --blendedpc) bpc="$2"; shift 2 ;;
    --keep-downloads) keep=1; shift ;;
    --skip-sha256) verify=0; shift ;;
    -h|--help) sed -n '2,24p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "get-models.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
[ "$categories" = "all" ] && categories="airplane cap chair guitar knife lamp skateboard table"

# ---- what to fetch: name, URL, sha256 (empty where none is published) ---------------------------
# BPCDiff: the Git-LFS objects of noamatia/BPCDiff models/*.ckpt (commit 8a47900b); the same files
# are fetched by run_inference.py from the Hugging Face repo noamatia/BPCDiff.
declare -A BPCDIFF_SHA=(
  [airplane]=f53a0bc358d3c2aeff99937832cd72500d4bbb9dd068166d2777231cc0c41d4b
  [cap]=e23c920b841ece2a912b1d579b7aedef7de9b538772f5e6ca12170867acb240d
  [chair]=a0068a70687190f425a3a8ab77f0f8d5ecbb1a2f99de9fa2be2a0f99e690542e
  [guitar]=bf8cb95481363d50a6d4df1ab7e86c987ce7403df5c7366e8c624cf49c7ee310
  [knife]=8b972415838eb3fe6a5db02aa4129cb64d1746dcbcfc5fca2db08124b37a2e21
  [lamp]=d0674ef2532c3300014d880c92be69876271016560bef172c87901d294b17d6c
  [skateboard]=c3eb8e694b862f1fdbb1d5cb2fb77e809443b740849d5ba015e06e092e923db9
  [table]=051549c52323c142c90f60e2a6af64aac815043c0a9d27e325dd94d377ea55f6
)
BPCDIFF_HF="https://huggingface.co/noamatia/BPCDiff/resolve/main"
BPCDIFF_GH="https://media.githubusercontent.com/media/noamatia/BPCDiff/main/models"
POINTE="https://openaipublic.azureedge.net/main/point-e"
CLIP_L14_SHA=b8cca3fd41ae0c99ba7e8951adf17d267cdb84cd88be6f7c2e0eca1737a03836  # = its URL path (clip/clip.py)
CLIP_B32_SHA=40d365715913c9da98579312b702a82c18be219cc2a73407c4526f58eba950af
CLIP_L14="https://openaipublic.azureedge.net/clip/models/$CLIP_L14_SHA/ViT-L-14.pt"
CLIP_B32="https://openaipublic.azureedge.net/clip/models/$CLIP_B32_SHA/ViT-B-32.pt"
MERGES="https://github.com/openai/CLIP/raw/main/clip/bpe_simple_vocab_16e6.txt.gz"
MERGES_SHA=924691ac288e54409236115652ad4aa250f48203de50a9e4722a6ecd48d6804a
AILIA="https://storage.googleapis.com/ailia-models/pointnet_pytorch"

mkdir -p "$models"
if [ -n "$from_dir" ]; then
  src="$from_dir"
  keep=1
else
  src="${downloads:-$models/.downloads}"
  [ -n "$downloads" ] && keep=1  # never delete a folder the user named
  mkdir -p "$src"
fi

log() { echo "get-models: $*" >&2; }

check_sha() {  # file sha256-or-empty
  [ -z "$2" ] || [ "$verify" = 0 ] && return 0
  local got
  got="$(sha256sum "$1" | cut -d' ' -f1)"
  if [ "$got" != "$2" ]; then
    log "$1: sha256 $got, expected $2"
    return 1
  fi
}

fetch() {  # name sha256 url [fallback-url]
  local name="$1" sha="$2" f="$src/$1"
  shift 2
  if [ -f "$f" ] && check_sha "$f" "$sha"; then return 0; fi
  if [ -n "$from_dir" ]; then log "missing $f (--from-dir: nothing is downloaded)"; return 1; fi
  local url
  for url in "$@"; do
    log "downloading $url"
    if curl -fL --retry 3 -o "$f.part" "$url" && check_sha "$f.part" "$sha"; then
      mv "$f.part" "$f"
      return 0
    fi
    rm -f "$f.part"
  done
  log "could not fetch $name"
  return 1
}

convert() { "$PY" "$here/convert.py" "$@"; }

done_files=()
failed=0
step() {  # output-file command...
  local out="$1"
  shift
  if "$@"; then done_files+=("$out"); else failed=1; log "FAILED: $out"; fi
}

# ---- the editing models -----------------------------------------------------------------------
for c in $categories; do
  if [ -z "${BPCDIFF_SHA[$c]+x}" ]; then log "unknown BPCDiff category '$c'"; exit 2; fi
  if fetch "$c.ckpt" "${BPCDIFF_SHA[$c]}" "$BPCDIFF_HF/$c.ckpt" "$BPCDIFF_GH/$c.ckpt"; then
    step "$models/inpaint-e-$c.safetensors" \
      convert bpcdiff "$src/$c.ckpt" --category "$c" --out "$models/inpaint-e-$c.safetensors"
  else failed=1; fi
  if fetch "${c}_100.onnx" "" "$AILIA/${c}_100.onnx"; then
    step "$models/pointnet-seg-$c.safetensors" \
      convert pointnet-onnx "$src/${c}_100.onnx" --category "$c" --out "$models/pointnet-seg-$c.safetensors"
  else failed=1; fi
done

if fetch upsample_40m.pt "" "$POINTE/upsample_40m.pt"; then
  step "$models/upsampler.safetensors" convert pointe "$src/upsample_40m.pt" --out "$models/upsampler.safetensors"
else failed=1; fi

# ---- text-to-point-cloud and meshing (blendedpc generate / mesh; point_e/models/download.py) ----
if fetch base_40m_textvec.pt "" "$POINTE/base_40m_textvec.pt"; then
  step "$models/pointe-base40m-textvec.safetensors" \
    convert pointe "$src/base_40m_textvec.pt" --out "$models/pointe-base40m-textvec.safetensors"
else failed=1; fi
if fetch sdf.pt "" "$POINTE/sdf.pt"; then
  step "$models/sdf.safetensors" convert pointe-sdf "$src/sdf.pt" --out "$models/sdf.safetensors"
else failed=1; fi

fetch bpe_simple_vocab_16e6.txt.gz "$MERGES_SHA" "$MERGES" || failed=1
# The OpenAI archives hold fp16 weights, so f16 storage is exact and halves the files.
if fetch ViT-L-14.pt "$CLIP_L14_SHA" "$CLIP_L14"; then
  step "$models/clip-vit-l14-text.safetensors" \
    convert clip "$src/ViT-L-14.pt" --tower text --merges "$src/bpe_simple_vocab_16e6.txt.gz" --dtype f16 \
    --out "$models/clip-vit-l14-text.safetensors"
else failed=1; fi

# ---- evaluation models ------------------------------------------------------------------------
if [ "$metrics" = 1 ]; then
  if fetch ViT-B-32.pt "$CLIP_B32_SHA" "$CLIP_B32"; then
    step "$models/clip-vit-b32.safetensors" \
      convert clip "$src/ViT-B-32.pt" --tower both --merges "$src/bpe_simple_vocab_16e6.txt.gz" --dtype f16 \
      --out "$models/clip-vit-b32.safetensors"
  else failed=1; fi
  clf="${clf_dir:-$src}/best_model.pkl"
  if [ -f "$clf" ]; then
    step "$models/pointnet-cls-shapetalk.safetensors" \
      convert pointnet-cls "$clf" --out "$models/pointnet-cls-shapetalk.safetensors"
  else
    log "no ShapeTalk classifier ($clf): Class Distortion and FPD need it; get ChangeIt3D's"
    log "  pretrained/pc_classifiers/rs_2022/all_shapetalk_classes/ under the ShapeTalk terms and"
    log "  rerun with --shapetalk-classifier DIR"
  fi
fi
# ChangeIt3D's part predictors (all_metrics.py Test-6 l-GD): any best_seg_model_<class>.pth in the folder.
if [ -n "$partseg_dir" ]; then
  if [ ! -d "$partseg_dir" ]; then log "--changeit3d-part-predictors $partseg_dir: not a folder"; exit 2; fi
  n_partseg=0
  for f in "$partseg_dir"/best_seg_model_*.pth; do
    [ -f "$f" ] || continue
    c="$(basename "$f" .pth)"
    c="${c#best_seg_model_}"
    n_partseg=$((n_partseg + 1))
    step "$models/changeit3d-partseg-$c.safetensors" \
      convert changeit3d-partseg "$f" --out "$models/changeit3d-partseg-$c.safetensors"
  done
  if [ "$n_partseg" = 0 ]; then log "no best_seg_model_<class>.pth in $partseg_dir"; failed=1; fi
fi

# ---- check every file with the CLI ------------------------------------------------------------
if [ -z "$bpc" ]; then
  if command -v blendedpc >/dev/null 2>&1; then bpc="$(command -v blendedpc)"
  elif [ -x "$root/build/tools/blendedpc/blendedpc" ]; then bpc="$root/build/tools/blendedpc/blendedpc"; fi
fi
if [ -n "$bpc" ] && [ -x "$bpc" ]; then
  for f in "${done_files[@]}"; do
    echo "== $(basename "$f")"
    "$bpc" info "$f" || { failed=1; log "blendedpc info failed on $f"; }
  done
else
  log "blendedpc CLI not found (--blendedpc PATH): 'blendedpc info' not run"
fi

if [ "$keep" = 0 ] && [ "$failed" = 0 ]; then rm -rf "$src"; fi
echo "models in $models:"
for f in "${done_files[@]}"; do du -h "$f"; done
if [ "$failed" != 0 ]; then log "some models are missing (see above)"; exit 1; fi
