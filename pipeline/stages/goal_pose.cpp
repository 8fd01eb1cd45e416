// Stage 1, goal pose: the GPT samples the part VQ-VAE's codes (body, left leg, right leg,
// right arm, left arm) conditioned on env and I at the anchor and the action; the VQ-VAE
// decodes them into θ in the goal root's frame.
#include "diffusion/codes.h"
#include "motion/stage_layout.h"
#include "pipeline/stages/stages.h"

namespace waymark {

namespace {
constexpr int kGoalActionDim = 2;  // the GPT's action condition: sit, lie
}  // namespace

Root goal_root(const ScenePlan& plan) {
  return root_at({plan.anchor.position.x(), plan.anchor.position.z()}, plan.anchor.facing_deg);
}

std::vector<Vec> sample_goal_poses(const PartVqVae& vq, const StageNetwork& gpt, const std::vector<Root>& goal_roots,
                                   int action, const StageContext& ctx) {
  ScopedTimer timer(ctx.timing, "goal_pose");
  const GenerateOptions& o = ctx.options;
  const int samples = static_cast<int>(goal_roots.size());
  ctx.say("generate: goal pose (" + std::to_string(samples) + " samples)");
  std::vector<Vec> env, act, grid;
  std::vector<std::uint64_t> ids;
  for (int s = 0; s < samples; ++s) {
    const Root& g = goal_roots[static_cast<std::size_t>(s)];
    env.push_back(ctx.features.env(g));
    Vec a(kGoalActionDim);  // one-hot: sit, lie
    a << (action == kSit ? 1.0 : 0.0), (action == kLie ? 1.0 : 0.0);
    act.push_back(a);
    grid.push_back(ctx.features.grid(g));
    ids.push_back(stream_id(s, kGoalPoseStream, 0));
  }
  Conditions c;
  c.prefix = {rows_of(env, kEnvValues), rows_of(act, kGoalActionDim), rows_of(grid, kObjectGridValues)};
  const std::vector<int> codes = sample_codes(gpt, c, samples, kCodeSlots, o.temperature, o.seed, ids, o.threads);
  const RowMatrix x = vq.normalization().denormalize(vq.decode(codes, samples));
  std::vector<Vec> poses;
  for (int s = 0; s < samples; ++s) {
    Vec th = x.row(s).head(kPoseDim).cast<double>().transpose();
    // Lift the pelvis so the feet do not sink below kMinFootHeight. The anchor sets the
    // pelvis height on the seat: the root frame is the floor below it.
    double low = 1e9;
    for (int j : {kLeftAnkle, kRightAnkle, kLeftFoot, kRightFoot}) low = std::min(low, th[pose_offset(j, kPosePosition) + 1]);
    if (low < kMinFootHeight)
      for (int j = 0; j < kJoints; ++j) th[pose_offset(j, kPosePosition) + 1] += kMinFootHeight - low;
    poses.push_back(th);
  }
  return poses;
}

}  // namespace waymark
