#!/bin/bash
# One `blendedpc eval` shard per Slurm array task, then a dependent merge job.
#
#   export BPC_EVAL_OUT=/scratch/$USER/bpc-eval          # shard-K-of-N/ and report/ go here
#   export BPC_EVAL_ARGS="--csv test.csv --shapetalk /data/shapetalk --models /data/models"
#   sbatch --array=0-15 scripts/slurm/eval-array.sbatch  # 16 shards
#
# Array task K of N runs
#   blendedpc eval $BPC_EVAL_ARGS --shard K/N --out $BPC_EVAL_OUT/shard-K-of-N
# (K = SLURM_ARRAY_TASK_ID, N = SLURM_ARRAY_TASK_COUNT: use --array=0-(N-1), a
# contiguous range from 0, so that the shards cover every row). The lowest task
# also submits the merge job with --dependency=afterok:<array job>, which runs
#   blendedpc eval --report $BPC_EVAL_OUT/shard-*-of-N --out $BPC_EVAL_OUT/report
# Resubmitting the same array after a failure (or a time limit) resumes every
# shard where it stopped (results.jsonl) and merges again.
#
# Environment (sbatch exports the submitting shell's environment by default):
#   BPC_EVAL_OUT     required: the run folder
#   BPC_EVAL_ARGS    required: eval arguments except --shard/--out (shell words; quote paths with spaces)
#   BLENDEDPC        the binary (default: blendedpc on PATH)
#   BPC_EVAL_NO_MERGE=1  do not submit the merge job
#SBATCH --job-name=bpc-eval
#SBATCH --array=0-3
#SBATCH --cpus-per-task=1
#SBATCH --output=bpc-eval-%A_%a.out
set -euo pipefail

: "${BPC_EVAL_OUT:?set BPC_EVAL_OUT to the run folder}"
: "${BPC_EVAL_ARGS:?set BPC_EVAL_ARGS to the eval arguments (--csv ... --shapetalk ... --models ...)}"
BLENDEDPC="${BLENDEDPC:-blendedpc}"
K="${SLURM_ARRAY_TASK_ID:?run this as an array job: sbatch --array=0-(N-1)}"
N="${SLURM_ARRAY_TASK_COUNT:?}"
mkdir -p "$BPC_EVAL_OUT"

if [ "$K" = "${SLURM_ARRAY_TASK_MIN:-0}" ] && [ -z "${BPC_EVAL_NO_MERGE:-}" ]; then
  q() { printf '%q' "$1"; }
  sbatch --parsable --job-name=bpc-eval-merge --dependency="afterok:${SLURM_ARRAY_JOB_ID}" \
         --output="$BPC_EVAL_OUT/merge-%j.out" \
         --wrap "$(q "$BLENDEDPC") eval --report $(q "$BPC_EVAL_OUT")/shard-*-of-$N --out $(q "$BPC_EVAL_OUT/report")"
fi

eval "set -- $BPC_EVAL_ARGS"
exec "$BLENDEDPC" eval "$@" --shard "$K/$N" --out "$BPC_EVAL_OUT/shard-$K-of-$N" \
     --threads "${SLURM_CPUS_PER_TASK:-0}" --quiet
