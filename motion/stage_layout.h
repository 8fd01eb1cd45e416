#pragma once
// What every model of the hierarchy sees: token counts, output widths and the condition
// vectors, in order (representation.md, "Model I/O per stage"). The trainer builds its
// inputs from the feature files with this layout and the pipeline builds the same vectors
// from a scene; a model file whose architecture disagrees is refused.
//
//   milestone_points  19 tokens × 134 (padded). Prefix: K one-hot (20), start pose (264),
//                     goal pose (264), I in the start frame (2048), I in the goal frame
//                     (2048), env at start (315), env at goal (315), start transform+style
//                     (8), goal transform+style (8). Length head: 20 classes, 0–2 masked.
//   trajectory        61 tokens × 134. Prefix: first milestone (state 122 + last milestone
//                     seen from it 4), last milestone (state + first seen from it), I (2048),
//                     env at both ends (315 each).
//   milestone_poses   19 tokens × 264 (padded). Prefix: start pose, goal pose, I (start
//                     frame). Per token: the milestone's state (122) and env (315).
//   infilling         91 tokens × 264. Prefix: the fixed poses at frames 15 and 75, I (at
//                     frame 15). Per token: the frame's state and env.
//   goal_pose_gpt     6 code tokens (one-hot inputs 6 × 8), causal. Prefix: env at the goal
//                     (315), action (sit, lie), I in the goal frame (2048).
//   goal_pose_vq      pose + contacts (269) in 6 parts (body, left leg, right leg, right arm,
//                     left arm — the sampling order — and contacts), codebooks 8 × 4.
//
// Transform+style (8): the other end's root seen from this one (x, z, fx, fz), then sit,
// lie, approach, leave (one-hot pairs). Conditions are raw values (not normalized); the
// diffused outputs are normalized with the statistics stored in each model file.
#include <string>
#include <vector>

#include "motion/representation.h"

namespace waymark {

constexpr int kMaxMilestones = 19;
constexpr int kMinMilestones = 3;
constexpr int kSegment = 60;  // frames between milestones
constexpr int kInfillWindow = 91;
constexpr int kInfillContext = 15;
constexpr int kLengthClasses = 20;
constexpr int kGoalPoseDim = kPoseDim + kContacts;  // 269
constexpr int kCodeSlots = 6, kCodesPerSlot = 8, kCodeLatent = 4;
constexpr int kObjectGridValues = 2048, kEnvValues = 315;  // scene/features.h: kObjectGridDim, kEnvDim
constexpr int kTransformStyleDim = 8;
constexpr int kFrameCondDim = kStateDim + kEnvValues;  // 437
// Data std in the normalized space for the denoisers' skip preconditioning (diffusion/model.h):
// the median per-dimension std of every stage's SAMP training data is 0.31–0.35.
constexpr double kSkipSigma = 0.33;

struct StageLayout {
  std::string name;
  int tokens = 0, x_dim = 0;
  std::vector<int> prefix;
  int frame_cond = 0, length_classes = 0, length_min = 0;
  bool causal = false, self_condition = true;
};

// Diffusion and GPT stages: milestone_points, trajectory, milestone_poses, infilling,
// goal_pose_gpt. Throws for an unknown name.
StageLayout stage_layout(const std::string& stage);
const std::vector<std::string>& diffusion_stage_names();

// Columns of the 269-vector per VQ part, in the sampling order.
std::vector<std::vector<int>> goal_pose_parts();

// The 8 transform+style values of `from` (the other end `to`, action kSit/kLie, phase 0
// approach / 1 leave).
Vec transform_style(const Root& from, const Root& to, int action, int phase);

}  // namespace waymark
