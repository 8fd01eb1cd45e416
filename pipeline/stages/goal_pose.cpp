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

Root goal_root(const PlannedTask& task) {
  return root_at({task.anchor.position.x(), task.anchor.position.z()}, task.anchor.facing_deg);
}

std::vector<InteractionPoses> sample_goal_poses(const PartVqVae& vq, const StageNetwork& gpt, const SamplePlans& plans,
                                                const StageContext& ctx) {
  ScopedTimer timer(ctx.timing, "goal_pose");
  const GenerateOptions& o = ctx.options;
  const int samples = static_cast<int>(plans.sample_plan.size());
  // One row per (sample, interaction).
  std::vector<Vec> env, act, grid;
  std::vector<std::uint64_t> ids;
  for (int s = 0; s < samples; ++s) {
    const ScenePlan& p = plans.plans[plans.sample_plan[static_cast<std::size_t>(s)]];
    for (std::size_t i = 0; i < p.tasks.size(); ++i) {
      const PlannedTask& t = p.tasks[i];
      const Root g = goal_root(t);
      env.push_back(ctx.features.env(g));
      Vec a(kGoalActionDim);  // one-hot: sit, lie
      a << (t.action == Action::Sit ? 1.0 : 0.0), (t.action == Action::Lie ? 1.0 : 0.0);
      act.push_back(a);
      grid.push_back(ctx.features.grid(g, t.object));
      ids.push_back(stream_id(s, kGoalPoseStream, static_cast<int>(i)));
    }
  }
  const int rows = static_cast<int>(ids.size());
  ctx.say("generate: goal pose (" + std::to_string(samples) + " samples" +
          (rows > samples ? ", " + std::to_string(rows) + " interactions" : std::string()) + ")");
  Conditions c;
  c.prefix = {rows_of(env, kEnvValues), rows_of(act, kGoalActionDim), rows_of(grid, kObjectGridValues)};
  const std::vector<int> codes = sample_codes(gpt, c, rows, kCodeSlots, o.temperature, o.seed, ids, o.threads);
  const RowMatrix x = vq.normalization().denormalize(vq.decode(codes, rows));
  std::vector<InteractionPoses> poses(static_cast<std::size_t>(samples));
  int r = 0;
  for (int s = 0; s < samples; ++s) {
    const ScenePlan& p = plans.plans[plans.sample_plan[static_cast<std::size_t>(s)]];
    for (std::size_t i = 0; i < p.tasks.size(); ++i, ++r) {
      Vec th = x.row(r).head(kPoseDim).cast<double>().transpose();
      // Lift the pelvis so the feet do not sink below kMinFootHeight. The anchor sets the
      // pelvis height on the seat: the root frame is the floor below it.
      double low = 1e9;
      for (int j : {kLeftAnkle, kRightAnkle, kLeftFoot, kRightFoot})
        low = std::min(low, th[pose_offset(j, kPosePosition) + 1]);
      if (low < kMinFootHeight)
        for (int j = 0; j < kJoints; ++j) th[pose_offset(j, kPosePosition) + 1] += kMinFootHeight - low;
      poses[static_cast<std::size_t>(s)].push_back(th);
    }
  }
  return poses;
}

}  // namespace waymark
