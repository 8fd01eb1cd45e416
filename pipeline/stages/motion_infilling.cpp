// Stage 5, motion infilling: θ at every frame. One 91-frame window per milestone pair: the
// 61 frames between the milestones plus 15 frames of context on each side, the two
// milestone poses inpainted at frames 15 and 75, each frame's state and env per token.
// Consecutive windows share 31 frames, blended with weights ramping across the overlap.
// With stride labels (the default, GenerateOptions::ankle_labels) the windows are sampled
// twice: the second pass reads ankle contact labels from the first pass's stride.
#include "motion/foot_contact.h"
#include "motion/stage_layout.h"
#include "pipeline/stages/stages.h"

namespace waymark {

namespace {

// Frames two consecutive windows share (91 − 60).
constexpr int kWindowOverlap = kInfillWindow - kSegment;
// The first and last frames of a leg ease from its start pose and into its goal pose over
// this many frames (the windows' context there is clamped, not real motion).
constexpr int kEndPoseBlendFrames = 11;

// At a join between two legs (Leg::prev) the motion runs on: the legs' frames there are
// smoothed together over the seam, roots and poses, with the same Gaussian as the stages'
// other seams (the shared boundary frame stays one frame).
void smooth_joins(std::vector<Leg>& legs) {
  for (Leg& b : legs) {
    if (b.prev < 0) continue;
    Leg& a = legs[static_cast<std::size_t>(b.prev)];
    const int r = kSmoothingRadius, na = static_cast<int>(a.roots.size()), nb = static_cast<int>(b.roots.size());
    const int before = std::min(2 * r, na - 1), after = std::min(2 * r, nb - 1);
    // The combined run: a's last `before` frames, the boundary (a's last = b's first), b's next `after`.
    const int n = before + 1 + after;
    auto at = [&](int i) -> std::pair<Leg*, std::size_t> {
      return i <= before ? std::make_pair(&a, static_cast<std::size_t>(na - 1 - before + i))
                         : std::make_pair(&b, static_cast<std::size_t>(i - before));
    };
    std::vector<Vec> pose(static_cast<std::size_t>(n));
    std::vector<Eigen::Vector4d> root(static_cast<std::size_t>(n));
    for (int i = 0; i < n; ++i) {
      const auto [L, f] = at(i);
      pose[static_cast<std::size_t>(i)] = L->poses[f];
      root[static_cast<std::size_t>(i)] << L->roots[f].position, L->roots[f].facing;
    }
    gaussian_smooth<Vec>(
        pose.size(), [&](std::size_t i) { return pose[i]; }, [&](std::size_t i, const Vec& v) { pose[i] = v; });
    gaussian_smooth<Eigen::Vector4d>(
        root.size(), [&](std::size_t i) { return root[i]; },
        [&](std::size_t i, const Eigen::Vector4d& v) { root[i] = v; });
    // Written back within the radius of the seam (the run's own ends are clamped, not real).
    for (int i = std::max(0, before - r); i <= std::min(n - 1, before + r); ++i) {
      const auto ui = static_cast<std::size_t>(i);
      Root q;
      q.position = root[ui].head<2>();
      const Eigen::Vector2d fv = root[ui].tail<2>();
      q.facing = fv.norm() > 1e-9 ? Eigen::Vector2d(fv.normalized()) : Eigen::Vector2d(0, 1);
      const auto [L, f] = at(i);
      L->poses[f] = pose[ui];
      L->roots[f] = q;
      if (i == before) {  // the boundary frame is b's first too
        b.poses[0] = pose[ui];
        b.roots[0] = q;
      }
    }
  }
}

}  // namespace

void infill_motion(const StageNetwork& net, std::vector<Leg>& legs, const StageContext& ctx) {
  ScopedTimer timer(ctx.timing, "infilling");
  const SceneFeatures& feats = ctx.features;
  // The leg after each leg at a join (its window context runs on into it), or -1.
  std::vector<int> next(legs.size(), -1);
  for (std::size_t b = 0; b < legs.size(); ++b)
    if (legs[b].prev >= 0) next[static_cast<std::size_t>(legs[b].prev)] = static_cast<int>(b);
  // The states the windows read: the trajectory stage's, then (ankle labels from the stride)
  // with the first pass's ankle labels.
  std::vector<std::vector<Vec>> states(legs.size());
  for (std::size_t b = 0; b < legs.size(); ++b) states[b] = legs[b].states;
  // A window's frame conditions: the leg's own frames; beyond its ends the neighbour's at a
  // join, else the end frame's (clamped).
  auto frame_cond = [&](std::size_t b, long f) {
    const Leg& L = legs[b];
    const long n = static_cast<long>(L.roots.size());
    if (f < 0 && L.prev >= 0) {
      const Leg& P = legs[static_cast<std::size_t>(L.prev)];
      const long g = std::max(0L, static_cast<long>(P.roots.size()) - 1 + f);
      return concat(states[static_cast<std::size_t>(L.prev)][static_cast<std::size_t>(g)], P.env[static_cast<std::size_t>(g)]);
    }
    if (f >= n && next[b] >= 0) {
      const Leg& N = legs[static_cast<std::size_t>(next[b])];
      const long g = std::min(static_cast<long>(N.roots.size()) - 1, f - n + 1);
      return concat(states[static_cast<std::size_t>(next[b])][static_cast<std::size_t>(g)], N.env[static_cast<std::size_t>(g)]);
    }
    const auto c = static_cast<std::size_t>(std::clamp(f, 0L, n - 1));
    return concat(states[b][c], L.env[c]);
  };
  std::vector<Vec> pose_first, pose_last, grid;
  std::vector<std::pair<std::size_t, int>> wins;  // (leg, k)
  std::vector<std::uint64_t> ids;
  for (std::size_t b = 0; b < legs.size(); ++b) {
    const Leg& L = legs[b];
    for (int k = 0; k + 1 < L.K; ++k) {
      wins.emplace_back(b, k);
      ids.push_back(stream_id(L.sample, kInfillingStream, L.index * kItemsPerLeg + k));
      pose_first.push_back(L.milestone_poses[static_cast<std::size_t>(k)]);
      pose_last.push_back(L.milestone_poses[static_cast<std::size_t>(k + 1)]);
      grid.push_back(L.window_grids.empty() ? feats.grid(L.roots[static_cast<std::size_t>(k * kSegment)], L.object)
                                            : L.window_grids.at(static_cast<std::size_t>(k)));
    }
  }
  const int W = static_cast<int>(wins.size());
  const bool stride = ctx.options.ankle_labels == GenerateOptions::AnkleLabels::Stride;
  ctx.say("generate: motion infilling (" + std::to_string(W) + " windows of " + std::to_string(kInfillWindow) +
          " frames, " + std::to_string(ctx.options.infill_steps_or_default()) + " DDIM steps" +
          (stride ? ", two passes: ankle labels from the stride of a first pass of " +
                        std::to_string(ctx.options.stride_pass_steps_or_default()) + " steps"
                  : "") +
          ")");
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

  // One pass: every window sampled with the frame conditions of `states`, blended into each
  // leg's poses.
  auto run_pass = [&](int steps) {
    std::vector<Vec> frame;
    frame.reserve(static_cast<std::size_t>(W) * kInfillWindow);
    for (const auto& [b, k] : wins)
      for (int i = 0; i < kInfillWindow; ++i) frame.push_back(frame_cond(b, static_cast<long>(k * kSegment - kInfillContext + i)));
    c.frame = rows_of(frame, kFrameCondDim);
    const RowMatrix x =
        sample_inpainted(net, c, W, kInfillWindow, nullptr, ids, fixed, mask, ctx.options, steps);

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
    }
  };
  // With stride labels this first pass only gives the gait's phase: fewer steps
  // (GenerateOptions::stride_pass_steps).
  run_pass(stride ? ctx.options.stride_pass_steps_or_default() : ctx.options.infill_steps_or_default());
  if (stride) {
    // The second pass reads ankle labels that alternate with the first pass's stride (its
    // phase, so the milestone poses' steps and the labels agree). The legs' own contacts (the
    // contact cleanup's) stay the trajectory stage's.
    std::size_t one_foot = 0, all_frames = 0;
    for (std::size_t b = 0; b < legs.size(); ++b) {
      const auto labels = stride_ankle_labels(legs[b].poses, legs[b].roots, kFps);
      for (const auto& l : labels) one_foot += l[0] + l[1] < 1.5 ? 1 : 0;
      all_frames += labels.size();
      for (std::size_t f = 0; f < labels.size() && f < states[b].size(); ++f) {
        states[b][f][kStateContacts + 3] = labels[f][0];
        states[b][f][kStateContacts + 4] = labels[f][1];
      }
    }
    ctx.say("generate: ankle labels from the stride: one foot down on " +
            std::to_string(all_frames ? 100 * one_foot / all_frames : 0) + " % of the frames");
    run_pass(ctx.options.infill_steps_or_default());
  }
  for (std::size_t b = 0; b < legs.size(); ++b) {
    Leg& L = legs[b];
    const std::size_t n = L.roots.size();
    gaussian_smooth<Vec>(
        n, [&](std::size_t i) { return L.poses[i]; }, [&](std::size_t i, const Vec& s) { L.poses[i] = s; });
    for (std::size_t f = 0; f < std::min<std::size_t>(kEndPoseBlendFrames, n); ++f) {
      const double w = static_cast<double>(f) / kEndPoseBlendFrames;
      L.poses[f] = (1 - w) * L.start_pose + w * L.poses[f];
      L.poses[n - 1 - f] = (1 - w) * L.goal_pose + w * L.poses[n - 1 - f];
    }
  }
  smooth_joins(legs);
}

}  // namespace waymark
