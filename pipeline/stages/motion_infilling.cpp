// Stage 5, motion infilling: θ at every frame. One 91-frame window per milestone pair: the
// 61 frames between the milestones plus 15 frames of context on each side, the two
// milestone poses inpainted at frames 15 and 75, each frame's state and env per token.
// Consecutive windows share 31 frames, blended with weights ramping across the overlap.
#include "motion/stage_layout.h"
#include "pipeline/stages/stages.h"

namespace waymark {

namespace {

// Frames two consecutive windows share (91 − 60).
constexpr int kWindowOverlap = kInfillWindow - kSegment;
// The first and last frames of a leg ease from its start pose and into its goal pose over
// this many frames (the windows' context there is clamped, not real motion).
constexpr int kEndPoseBlendFrames = 11;

}  // namespace

void infill_motion(const StageNetwork& net, std::vector<Leg>& legs, const StageContext& ctx) {
  ScopedTimer timer(ctx.timing, "infilling");
  const SceneFeatures& feats = ctx.features;
  std::vector<Vec> pose_first, pose_last, grid, frame;
  std::vector<std::pair<std::size_t, int>> wins;  // (leg, k)
  std::vector<std::uint64_t> ids;
  for (std::size_t b = 0; b < legs.size(); ++b) {
    const Leg& L = legs[b];
    const long n = static_cast<long>(L.roots.size());
    for (int k = 0; k + 1 < L.K; ++k) {
      wins.emplace_back(b, k);
      ids.push_back(stream_id(L.sample, kInfillingStream, L.index * kItemsPerLeg + k));
      pose_first.push_back(L.milestone_poses[static_cast<std::size_t>(k)]);
      pose_last.push_back(L.milestone_poses[static_cast<std::size_t>(k + 1)]);
      grid.push_back(feats.grid(L.roots[static_cast<std::size_t>(k * kSegment)]));
      for (int i = 0; i < kInfillWindow; ++i) {
        const auto f =
            static_cast<std::size_t>(std::clamp(static_cast<long>(k * kSegment - kInfillContext + i), 0L, n - 1));
        frame.push_back(concat(L.states[f], L.env[f]));
      }
    }
  }
  const int W = static_cast<int>(wins.size());
  ctx.say("generate: motion infilling (" + std::to_string(W) + " windows of " + std::to_string(kInfillWindow) +
          " frames)");
  RowMatrix fixed = RowMatrix::Zero(W * kInfillWindow, kPoseDim), mask = fixed;
  for (int w = 0; w < W; ++w) {
    const int first = w * kInfillWindow + kInfillContext, last = w * kInfillWindow + kInfillWindow - 1 - kInfillContext;
    fixed.row(first) = pose_first[static_cast<std::size_t>(w)].cast<float>().transpose();
    fixed.row(last) = pose_last[static_cast<std::size_t>(w)].cast<float>().transpose();
    mask.row(first).setOnes();
    mask.row(last).setOnes();
  }
  Conditions c;
  c.prefix = {rows_of(pose_first, kPoseDim), rows_of(pose_last, kPoseDim), rows_of(grid, kObjectGridValues)};
  c.frame = rows_of(frame, kFrameCondDim);
  const RowMatrix x = sample_inpainted(net, c, W, kInfillWindow, nullptr, ids, fixed, mask, ctx.options);

  // Blend overlapping windows: weights ramp over the shared frames; frames covered once keep
  // their window's values.
  std::vector<std::vector<Vec>> acc(legs.size());
  std::vector<std::vector<double>> wsum(legs.size());
  for (std::size_t b = 0; b < legs.size(); ++b) {
    acc[b].assign(legs[b].roots.size(), Vec::Zero(kPoseDim));
    wsum[b].assign(legs[b].roots.size(), 0.0);
  }
  for (int w = 0; w < W; ++w) {
    const auto [b, k] = wins[static_cast<std::size_t>(w)];
    const long n = static_cast<long>(legs[b].roots.size());
    for (int i = 0; i < kInfillWindow; ++i) {
      const long f = static_cast<long>(k * kSegment - kInfillContext + i);
      if (f < 0 || f >= n) continue;
      const double ramp =
          std::min({1.0, (i + 1.0) / kWindowOverlap, static_cast<double>(kInfillWindow - i) / kWindowOverlap});
      acc[b][static_cast<std::size_t>(f)] += ramp * x.row(w * kInfillWindow + i).cast<double>().transpose();
      wsum[b][static_cast<std::size_t>(f)] += ramp;
    }
  }
  for (std::size_t b = 0; b < legs.size(); ++b) {
    Leg& L = legs[b];
    const std::size_t n = L.roots.size();
    L.poses.resize(n);
    for (std::size_t f = 0; f < n; ++f) L.poses[f] = acc[b][f] / wsum[b][f];
    gaussian_smooth<Vec>(
        n, [&](std::size_t i) { return L.poses[i]; }, [&](std::size_t i, const Vec& s) { L.poses[i] = s; });
    for (std::size_t f = 0; f < std::min<std::size_t>(kEndPoseBlendFrames, n); ++f) {
      const double w = static_cast<double>(f) / kEndPoseBlendFrames;
      L.poses[f] = (1 - w) * L.start_pose + w * L.poses[f];
      L.poses[n - 1 - f] = (1 - w) * L.goal_pose + w * L.poses[n - 1 - f];
    }
  }
}

}  // namespace waymark
