// Stage 3, trajectory completion: the 61 frames (60 steps) between every pair of
// consecutive milestones, all segments of all legs in one batch. Each frame's root is the
// blend of its prediction relative to the first and to the last milestone of the segment;
// the frames two segments share are averaged.
#include "motion/stage_layout.h"
#include "pipeline/stages/stages.h"

namespace waymark {

namespace {

// Smoothing moves the leg's ends: the difference to the pinned start and goal roots is
// added back, fading out over one second (30 frames) from each end.
constexpr double kEndPinFrames = 30.0;
// A contact label is predicted as a number in [0, 1] (trained on 0/1 labels): above one half
// the joint touches.
constexpr double kContactLabelThreshold = 0.5;
// The conditions carry each end's state and the other end's root seen from it (x, z, fx, fz).
constexpr int kEndConditionDim = kStateDim + 4;

Eigen::Vector4d packed(const Root& r) { return {r.position.x(), r.position.y(), r.facing.x(), r.facing.y()}; }

}  // namespace

void complete_trajectories(const StageNetwork& net, std::vector<Leg>& legs, const StageContext& ctx) {
  ScopedTimer timer(ctx.timing, "trajectory");
  const SceneFeatures& feats = ctx.features;
  // Conditions per segment: both milestones' states with the other end seen from each, I at
  // the first, env at both.
  std::vector<Vec> first, last, grid, env_first, env_last;
  std::vector<std::pair<std::size_t, int>> segs;  // (leg, k)
  std::vector<std::uint64_t> ids;
  for (std::size_t b = 0; b < legs.size(); ++b) {
    const Leg& L = legs[b];
    for (int k = 0; k + 1 < L.K; ++k) {
      const Root &a = L.milestones[static_cast<std::size_t>(k)], &e = L.milestones[static_cast<std::size_t>(k + 1)];
      first.push_back(concat(L.milestone_states[static_cast<std::size_t>(k)], relative_root(a, e)));
      last.push_back(concat(L.milestone_states[static_cast<std::size_t>(k + 1)], relative_root(e, a)));
      grid.push_back(feats.grid(a));
      env_first.push_back(feats.env(a));
      env_last.push_back(feats.env(e));
      segs.emplace_back(b, k);
      ids.push_back(stream_id(L.sample, kTrajectoryStream, L.index * kItemsPerLeg + k));
    }
  }
  const int S = static_cast<int>(segs.size());
  ctx.say("generate: trajectory completion (" + std::to_string(S) + " segments)");
  Conditions c;
  c.prefix = {rows_of(first, kEndConditionDim), rows_of(last, kEndConditionDim), rows_of(grid, kObjectGridValues),
              rows_of(env_first, kEnvValues), rows_of(env_last, kEnvValues)};
  const int T = kSegment + 1;
  const EncodedConditions enc = net.encode(c, S, T, ctx.options.threads);
  const RowMatrix x = net.normalization().denormalize(sample_stage(net, enc, S, T, nullptr, ids, ctx.options, nullptr));

  // Accumulate every segment's frames into its leg (roots packed as x, z, fx, fz; actions
  // and contacts as one vector), then average where segments meet.
  std::vector<std::vector<double>> count(legs.size());
  std::vector<std::vector<Eigen::Vector4d>> acc(legs.size());
  std::vector<std::vector<Vec>> acc_state(legs.size());
  for (std::size_t b = 0; b < legs.size(); ++b) {
    Leg& L = legs[b];
    const std::size_t n = static_cast<std::size_t>(kSegment * (L.K - 1) + 1);
    L.roots.assign(n, Root{});
    L.actions.assign(n, ActionWeights{});
    L.contacts.assign(n, {});
    count[b].assign(n, 0.0);
    acc[b].assign(n, Eigen::Vector4d::Zero());
    acc_state[b].assign(n, Vec::Zero(kActions + kContacts));
  }
  for (int si = 0; si < S; ++si) {
    const auto [b, k] = segs[static_cast<std::size_t>(si)];
    const Leg& L = legs[b];
    const Root &a = L.milestones[static_cast<std::size_t>(k)], &e = L.milestones[static_cast<std::size_t>(k + 1)];
    for (int f = 0; f < T; ++f) {
      const auto row = x.row(si * T + f).cast<double>();
      const double w = static_cast<double>(f) / kSegment;
      const Root r = blend_roots(compose_root(a, row.segment<4>(kMilestoneFromStart).transpose()),
                                 compose_root(e, row.segment<4>(kMilestoneFromGoal).transpose()), w);
      const std::size_t idx = static_cast<std::size_t>(k * kSegment + f);
      acc[b][idx] += packed(r);
      Vec st(kActions + kContacts);
      st << row.segment<kActions>(kMilestoneActions).transpose(), row.tail<kContacts>().transpose();
      acc_state[b][idx] += st;
      count[b][idx] += 1;
    }
  }
  for (std::size_t b = 0; b < legs.size(); ++b) {
    Leg& L = legs[b];
    const std::size_t n = L.roots.size();
    std::vector<Eigen::Vector4d> v(n);
    for (std::size_t i = 0; i < n; ++i) {
      v[i] = acc[b][i] / count[b][i];
      const Vec st = acc_state[b][i] / count[b][i];
      L.actions[i] = normalized_actions(st.head(kActions));
      for (int c2 = 0; c2 < kContacts; ++c2)
        L.contacts[i][static_cast<std::size_t>(c2)] = st[kActions + c2] > kContactLabelThreshold ? 1.0 : 0.0;
    }
    gaussian_smooth<Eigen::Vector4d>(
        n, [&](std::size_t i) { return v[i]; }, [&](std::size_t i, const Eigen::Vector4d& s) { v[i] = s; });
    const Eigen::Vector4d d0 = packed(L.start) - v.front(), d1 = packed(L.goal) - v.back();
    for (std::size_t i = 0; i < n; ++i) {
      const double a0 = std::max(0.0, 1.0 - static_cast<double>(i) / kEndPinFrames);
      const double a1 = std::max(0.0, 1.0 - static_cast<double>(n - 1 - i) / kEndPinFrames);
      v[i] += a0 * d0 + a1 * d1;
      Root r;
      r.position = v[i].head<2>();
      r.facing = v[i].tail<2>().norm() > 1e-6 ? Eigen::Vector2d(v[i].tail<2>().normalized()) : L.start.facing;
      L.roots[i] = r;
    }
    gaussian_smooth<Vec>(
        n, [&](std::size_t i) { return Vec(Eigen::Map<const Vec>(L.actions[i].data(), kActions)); },
        [&](std::size_t i, const Vec& s) { L.actions[i] = normalized_actions(s); });
    // States and env from the smoothed trajectory (the 13-sample windows recomputed).
    for (std::size_t i = 0; i < n; ++i) {
      L.states.push_back(state_vector(trajectory_window(L.roots, L.actions, i), L.contacts[i]));
      L.env.push_back(feats.env(L.roots[i]));
    }
  }
}

}  // namespace waymark
