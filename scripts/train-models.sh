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
"$W" dataset build "$DATA" -o "$FEAT" -q
common=(--data "$FEAT" --holdout "$HOLD" --threads 1 --batch 32 --d-model 128 --layers 4 --heads 4)
(
  "$W" train --stage goal_pose_vq "${common[@]}" --steps 3000 -o models/goal_pose_vq.safetensors
  "$W" train --stage goal_pose_gpt "${common[@]}" --steps 2000 --vq models/goal_pose_vq.safetensors \
    -o models/goal_pose_gpt.safetensors
  "$W" train --stage milestone_points "${common[@]}" --steps 5000 -o models/milestone_points.safetensors
  "$W" train --stage trajectory "${common[@]}" --steps 4000 -o models/trajectory.safetensors
) > out/train-queue1.log 2>&1 &
q1=$!
(
  "$W" train --stage infilling "${common[@]}" --steps 4000 -o models/infilling.safetensors
  "$W" train --stage milestone_poses "${common[@]}" --steps 5000 -o models/milestone_poses.safetensors
) > out/train-queue2.log 2>&1 &
q2=$!
wait $q1 $q2
rm -rf models/*.ckpt
echo "trained: $(ls models/*.safetensors | tr '\n' ' ')"
