// Stage 4, milestone poses: θ at each milestone of a leg, conditioned on the leg's end poses
// and I, with each milestone's state and env per token; the first and last milestone are
// inpainted with the leg's start and goal poses (x̂₀ replaced there at every step).
#include "motion/stage_layout.h"
#include "pipeline/stages/stages.h"

namespace waymark {

namespace {

// One batch of legs (indices into `legs`): DDIM over their milestones, the start inpainted
// with the leg's start pose and the goal with its goal pose (but at a join, whose pose is
// generated here).
void sample_batch(const StageNetwork& net, std::vector<Leg>& legs, const std::vector<std::size_t>& batch,
                  const StageContext& ctx) {
  const int B = static_cast<int>(batch.size());
  if (B == 0) return;
  std::vector<Vec> start_pose, goal_pose, grid, frame;
  std::vector<std::uint8_t> pad(static_cast<std::size_t>(B * kMaxMilestones), 0);
  RowMatrix fixed = RowMatrix::Zero(B * kMaxMilestones, kPoseDim), mask = fixed;
  std::vector<std::uint64_t> ids;
  for (int b = 0; b < B; ++b) {
    const Leg& L = legs[batch[static_cast<std::size_t>(b)]];
    start_pose.push_back(L.start_pose);
    goal_pose.push_back(L.goal_pose);
    grid.push_back(L.grid_start);
    ids.push_back(stream_id(L.sample, kMilestonePoseStream, L.index));
    for (int k = 0; k < kMaxMilestones; ++k) {
      if (k < L.K) {
        const std::size_t f = static_cast<std::size_t>(k * kSegment);
        frame.push_back(concat(L.states[f], L.env[f]));
      } else {
        frame.push_back(Vec::Zero(kFrameCondDim));
        pad[static_cast<std::size_t>(b * kMaxMilestones + k)] = 1;
      }
    }
    const int first = b * kMaxMilestones, last = b * kMaxMilestones + L.K - 1;
    fixed.row(first) = L.start_pose.cast<float>().transpose();
    mask.row(first).setOnes();
    if (!L.ends_in_join) {
      fixed.row(last) = L.goal_pose.cast<float>().transpose();
      mask.row(last).setOnes();
    }
  }
  Conditions c;
  c.prefix = {rows_of(start_pose, kPoseDim), rows_of(goal_pose, kPoseDim), rows_of(grid, kObjectGridValues)};
  c.frame = rows_of(frame, kFrameCondDim);
  const RowMatrix x = sample_inpainted(net, c, B, kMaxMilestones, &pad, ids, fixed, mask, ctx.options, ctx.options.steps);
  for (int b = 0; b < B; ++b) {
    Leg& L = legs[batch[static_cast<std::size_t>(b)]];
    for (int k = 0; k < L.K; ++k) L.milestone_poses.push_back(x.row(b * kMaxMilestones + k).cast<double>().transpose());
    L.milestone_poses.front() = L.start_pose;
    // A join's pose is what was generated there; the leg eases into it (infilling).
    if (L.ends_in_join)
      L.goal_pose = L.milestone_poses.back();
    else
      L.milestone_poses.back() = L.goal_pose;
  }
}

}  // namespace

void sample_milestone_poses(const StageNetwork& net, std::vector<Leg>& legs, const StageContext& ctx) {
  ScopedTimer timer(ctx.timing, "milestone_poses");
  ctx.say("generate: milestone poses (" + std::to_string(legs.size()) + " legs)");
  // Legs that begin at a join wait for the leg before it: rounds until every leg is done.
  std::vector<bool> done(legs.size(), false);
  for (std::size_t left = legs.size(); left > 0;) {
    std::vector<std::size_t> batch;
    for (std::size_t i = 0; i < legs.size(); ++i)
      if (!done[i] && (legs[i].prev < 0 || done[static_cast<std::size_t>(legs[i].prev)])) batch.push_back(i);
    for (std::size_t i : batch)
      if (legs[i].prev >= 0) legs[i].start_pose = legs[static_cast<std::size_t>(legs[i].prev)].goal_pose;
    sample_batch(net, legs, batch, ctx);
    for (std::size_t i : batch) done[i] = true;
    left -= batch.size();
  }
}

}  // namespace waymark
