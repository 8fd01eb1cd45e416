#include "motion/stage_layout.h"

#include "core/error.h"

namespace waymark {

StageLayout stage_layout(const std::string& stage) {
  StageLayout s;
  s.name = stage;
  if (stage == "milestone_points") {
    s.tokens = kMaxMilestones;
    s.x_dim = kMilestoneDim;
    s.prefix = {kLengthClasses, kPoseDim,   kPoseDim,           kObjectGridValues, kObjectGridValues,
                kEnvValues,     kEnvValues, kTransformStyleDim, kTransformStyleDim};
    s.length_classes = kLengthClasses;
    s.length_min = kMinMilestones;
  } else if (stage == "trajectory") {
    s.tokens = kSegment + 1;
    s.x_dim = kMilestoneDim;
    s.prefix = {kStateDim + 4, kStateDim + 4, kObjectGridValues, kEnvValues, kEnvValues};
  } else if (stage == "milestone_poses") {
    s.tokens = kMaxMilestones;
    s.x_dim = kPoseDim;
    s.prefix = {kPoseDim, kPoseDim, kObjectGridValues};
    s.frame_cond = kFrameCondDim;
  } else if (stage == "infilling") {
    s.tokens = kInfillWindow;
    s.x_dim = kPoseDim;
    s.prefix = {kPoseDim, kPoseDim, kObjectGridValues};
    s.frame_cond = kFrameCondDim;
  } else if (stage == "goal_pose_gpt") {
    s.tokens = kCodeSlots;
    s.x_dim = kCodeSlots * kCodesPerSlot;
    s.prefix = {kEnvValues, 2, kObjectGridValues};
    s.causal = true;
    s.self_condition = false;
  } else {
    throw Error("unknown stage \"" + stage +
                "\" (stages: goal_pose_vq, goal_pose_gpt, milestone_points, trajectory, milestone_poses, infilling)");
  }
  return s;
}

const std::vector<std::string>& diffusion_stage_names() {
  static const std::vector<std::string> names = {"milestone_points", "trajectory", "milestone_poses", "infilling"};
  return names;
}

std::vector<std::vector<int>> goal_pose_parts() {
  const std::vector<std::vector<int>> joints = {
      {0, 3, 6, 9, 12, 15}, {1, 4, 7, 10}, {2, 5, 8, 11}, {14, 17, 19, 21}, {13, 16, 18, 20}};
  std::vector<std::vector<int>> parts;
  for (const auto& g : joints) {
    std::vector<int> cols;
    for (int j : g)
      for (int c = 0; c < 12; ++c) cols.push_back(j * 12 + c);
    parts.push_back(cols);
  }
  std::vector<int> contacts;
  for (int c = 0; c < kContacts; ++c) contacts.push_back(kPoseDim + c);
  parts.push_back(contacts);
  return parts;
}

Vec transform_style(const Root& from, const Root& to, int action, int phase) {
  Vec v = Vec::Zero(kTransformStyleDim);
  v.head<4>() = relative_root(from, to);
  v[4] = action == kLie ? 0.0 : 1.0;
  v[5] = action == kLie ? 1.0 : 0.0;
  v[6] = phase == 0 ? 1.0 : 0.0;
  v[7] = phase == 0 ? 0.0 : 1.0;
  return v;
}

}  // namespace waymark
