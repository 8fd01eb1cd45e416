#!/usr/bin/env bash
# Trains the shipped models (models/*.safetensors + model cards) on SAMP with the project's
# own `waymark train`, two stages at a time (one LibTorch thread each on a 2-core machine).
# Usage: scripts/train-models.sh [BUILD_DIR]   (a build configured with -DWAYMARK_TRAINING=ON)
set -euo pipefail
cd "$(dirname "$0")/.."
W=${1:-build}/waymark
DATA=../shared/data/samp
FEAT=out/samp-features
# One take per object type is held out for validation (docs/models.md).
HOLD=armchair018,chair_mo017,highstool015,lie_down_9,reebokstep022,sofa020,table018
mkdir -p models out
# One BLAS thread per process: OpenBLAS's own pool busy-waits and starves a second process.
export OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1
[ -f "$FEAT/summary.json" ] || "$W" dataset build "$DATA" -o "$FEAT" -q
common=(--data "$FEAT" --holdout "$HOLD" --threads 1 --batch 32 --d-model 128 --layers 4 --heads 4)
# train STAGE STEPS [extra...]: skips a stage whose model exists, resumes an interrupted one.
train() {
  local stage=$1 steps=$2
  shift 2
  local out=models/$stage.safetensors resume=()
  [ -f "$out" ] && return 0
  [ -f "$out.ckpt/step.txt" ] && resume=(--resume)
  "$W" train --stage "$stage" "${common[@]}" --steps "$steps" "$@" "${resume[@]}" -o "$out"
}
(
  train goal_pose_vq 3000
  train goal_pose_gpt 2000 --vq models/goal_pose_vq.safetensors
  # Milestone points carry the A* guidance through x_t: the skip preconditioning makes the
  # network follow x_t at low noise (docs/design-notes.md).
  train milestone_points 5000 --skip-sigma 0.33
  train trajectory 4000
) >> out/train-queue1.log 2>&1 &
q1=$!
(
  train infilling 4000
  train milestone_poses 5000
) >> out/train-queue2.log 2>&1 &
q2=$!
wait $q1 $q2
rm -rf models/*.ckpt
echo "trained: $(ls models/*.safetensors | tr '\n' ' ')"
