// Stage 3, trajectory completion: the 61 frames (60 steps) between every pair of
// consecutive milestones, all segments of all legs in one batch. Each frame's root is the
// blend of its prediction relative to the first and to the last milestone of the segment;
// the frames two segments share are averaged.
//
// With path guidance (GenerateOptions::path_guidance, beyond the paper) the planner's path
// guides this stage as eq. 3 guides the milestones: while t >= t_stop each frame's root in
// x̂₀ is blended toward its corridor point, the closest point of the path between the
// segment's two milestones shifted by their offsets from the path (so the corridor runs
// through both milestones and bends where the path bends; the network keeps its own timing
// along it). After the stage, walking roots still inside the body-radius inflation of an
// obstacle are pushed out along the clearance gradient.
#include <algorithm>
#include <cmath>

#include "motion/foot_contact.h"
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

// A polyline with its arc lengths.
struct PathLine {
  std::vector<Eigen::Vector2d> p;
  std::vector<double> s;  // arc length at each vertex

  explicit PathLine(const std::vector<Eigen::Vector2d>& pts) {
    for (const auto& q : pts)
      if (p.empty() || (q - p.back()).norm() > 1e-9) {
        s.push_back(p.empty() ? 0.0 : s.back() + (q - p.back()).norm());
        p.push_back(q);
      }
  }
  double length() const { return s.empty() ? 0.0 : s.back(); }
  Eigen::Vector2d at(double a) const {
    if (p.size() == 1) return p[0];
    std::size_t i = static_cast<std::size_t>(std::upper_bound(s.begin(), s.end(), a) - s.begin());
    i = std::clamp<std::size_t>(i, 1, p.size() - 1);
    const double len = s[i] - s[i - 1];
    const double u = std::clamp((a - s[i - 1]) / len, 0.0, 1.0);
    return p[i - 1] + u * (p[i] - p[i - 1]);
  }
  // Arc length of the point of the path within [lo, hi] closest to q.
  double project(const Eigen::Vector2d& q, double lo, double hi) const {
    if (p.size() < 2) return 0.0;
    double best = lo, best_d = (at(lo) - q).squaredNorm();
    for (std::size_t i = 1; i < p.size(); ++i) {
      const double a0 = std::max(lo, s[i - 1]), a1 = std::min(hi, s[i]);
      if (a0 > a1) continue;
      const Eigen::Vector2d d = p[i] - p[i - 1];
      const double len = s[i] - s[i - 1];
      const double a = std::clamp(s[i - 1] + (q - p[i - 1]).dot(d) / len, a0, a1);
      const double dist = (at(a) - q).squaredNorm();
      if (dist < best_d) best_d = dist, best = a;
    }
    return best;
  }
};

// One segment's corridor: the path between the arc lengths of its milestones, shifted by the
// milestones' offsets from the path (interpolated along it).
struct Corridor {
  const PathLine* line = nullptr;  // null: no corridor (the segment holds still)
  double s0 = 0, s1 = 0;
  Eigen::Vector2d o0 = Eigen::Vector2d::Zero(), o1 = Eigen::Vector2d::Zero();
  Eigen::Vector2d point(const Eigen::Vector2d& q) const {
    const double a = line->project(q, s0, s1);
    const double u = (a - s0) / (s1 - s0);
    return line->at(a) + (1 - u) * o0 + u * o1;
  }
};
// A segment shorter than this along the path holds still (the hold at the anchor): nothing
// to guide.
constexpr double kMinCorridor = 0.1;

// Clearance (metres to the nearest blocked cell centre) at a floor point, bilinear.
double clearance_at(const InflatedMap& m, const Eigen::Vector2d& q) {
  const GridGeometry2& g = m.map.geom;
  const Eigen::Vector2d c = (q - g.origin) / g.cell - Eigen::Vector2d(0.5, 0.5);
  const int c0 = std::clamp(static_cast<int>(std::floor(c.x())), 0, g.width - 2);
  const int r0 = std::clamp(static_cast<int>(std::floor(c.y())), 0, g.height - 2);
  const double u = std::clamp(c.x() - c0, 0.0, 1.0), v = std::clamp(c.y() - r0, 0.0, 1.0);
  auto at = [&](int col, int row) {
    return std::min(static_cast<double>(m.clearance[g.index(col, row)]), 1e3);
  };
  return (1 - v) * ((1 - u) * at(c0, r0) + u * at(c0 + 1, r0)) + v * ((1 - u) * at(c0, r0 + 1) + u * at(c0 + 1, r0 + 1));
}

// Walking roots (farther from the anchor than the final steps onto the object) inside the
// inflation, or within kPushMargin of it, move out along the clearance gradient. The moves
// form a displacement field over the frames that is smoothed after each pass (a wide
// Gaussian) and topped up where it fell short, so the trajectory bends instead of jumping.
// Returns the number of roots that needed a move.
constexpr int kPushPasses = 6;
constexpr int kPushIterations = 8;
constexpr double kPushMargin = 0.15;  // beyond the radius (the swinging arms reach past it)
constexpr double kPushSigma = 12.0;  // frames
int push_out_of_obstacles(const InflatedMap& m, const Leg& L, std::vector<Eigen::Vector4d>& v) {
  const GridGeometry2& g = m.map.geom;
  if (g.width < 2 || g.height < 2 || m.clearance.size() != g.size()) return 0;
  const double want = m.radius + kPushMargin, h = g.cell;
  const std::size_t n = v.size();
  std::vector<Eigen::Vector2d> delta(n, Eigen::Vector2d::Zero());
  std::vector<std::uint8_t> needed(n, 0);
  auto grad_at = [&](const Eigen::Vector2d& q) {
    return Eigen::Vector2d(
        (clearance_at(m, q + Eigen::Vector2d(h, 0)) - clearance_at(m, q - Eigen::Vector2d(h, 0))) / (2 * h),
        (clearance_at(m, q + Eigen::Vector2d(0, h)) - clearance_at(m, q - Eigen::Vector2d(0, h))) / (2 * h));
  };
  for (int pass = 0; pass < kPushPasses; ++pass) {
    bool any = false;
    for (std::size_t i = 1; i + 1 < n; ++i) {
      Eigen::Vector2d q = v[i].head<2>() + delta[i];
      if ((v[i].head<2>() - L.anchor).norm() <= L.near_anchor || !g.contains(q)) continue;
      double c = clearance_at(m, q);
      if (c >= want - 1e-3) continue;
      for (int it = 0; it < kPushIterations && c < want; ++it) {
        const Eigen::Vector2d grad = grad_at(q);
        if (grad.norm() < 1e-6) break;
        q += (want - c) * grad.normalized();
        c = clearance_at(m, q);
      }
      delta[i] = q - v[i].head<2>();
      needed[i] = 1;
      any = true;
    }
    if (!any) break;
    // The ends stay pinned (the leg's start and goal are free space already).
    gaussian_smooth<Eigen::Vector2d>(
        n, [&](std::size_t i) { return delta[i]; }, [&](std::size_t i, const Eigen::Vector2d& d) { delta[i] = d; },
        kPushSigma, static_cast<int>(3 * kPushSigma));
    delta.front() = delta.back() = Eigen::Vector2d::Zero();
  }
  for (std::size_t i = 0; i < n; ++i) v[i].head<2>() += delta[i];
  return static_cast<int>(std::count(needed.begin(), needed.end(), 1));
}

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
      const auto ku = static_cast<std::size_t>(k);
      grid.push_back(L.window_grids.empty() ? feats.grid(a, L.object) : L.window_grids.at(ku));
      env_first.push_back(L.milestone_env.empty() ? feats.env(a) : L.milestone_env.at(ku));
      env_last.push_back(L.milestone_env.empty() ? feats.env(e) : L.milestone_env.at(ku + 1));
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

  // Path guidance: one corridor per segment.
  const GenerateOptions& o = ctx.options;
  const bool guide = o.guided && o.path_guidance;
  std::vector<PathLine> lines;
  std::vector<Corridor> corridors(static_cast<std::size_t>(S));
  if (guide) {
    lines.reserve(legs.size());
    for (const Leg& L : legs) lines.emplace_back(L.path);
    double prev = 0;
    for (int si = 0; si < S; ++si) {
      const auto [b, k] = segs[static_cast<std::size_t>(si)];
      const PathLine& line = lines[b];
      if (line.p.size() < 2) continue;
      const Leg& L = legs[b];
      const Root &a = L.milestones[static_cast<std::size_t>(k)], &e = L.milestones[static_cast<std::size_t>(k + 1)];
      if (k == 0) prev = 0;
      Corridor cor;
      cor.s0 = line.project(a.position, prev, line.length());
      cor.s1 = line.project(e.position, cor.s0, line.length());
      prev = cor.s0;
      if (cor.s1 - cor.s0 < kMinCorridor) continue;
      cor.line = &line;
      cor.o0 = a.position - line.at(cor.s0);
      cor.o1 = e.position - line.at(cor.s1);
      corridors[static_cast<std::size_t>(si)] = cor;
    }
  }
  const int D = net.architecture().input_dim;
  RowMatrix target = RowMatrix::Zero(static_cast<Eigen::Index>(S) * T, D), mask = target;
  for (int si = 0; si < S; ++si)
    if (corridors[static_cast<std::size_t>(si)].line)
      for (int f = 0; f < T; ++f)
        for (int col : {kMilestoneFromStart, kMilestoneFromGoal}) mask(si * T + f, col) = mask(si * T + f, col + 1) = 1.0f;
  X0Hook pull = [&](RowMatrix& x0, int t) {
    if (!guide || t < o.t_stop) return;
    const RowMatrix raw = net.normalization().denormalize(x0);
    for (int si = 0; si < S; ++si) {
      const Corridor& cor = corridors[static_cast<std::size_t>(si)];
      if (!cor.line) continue;
      const auto [b, k] = segs[static_cast<std::size_t>(si)];
      const Leg& L = legs[b];
      const Root &a = L.milestones[static_cast<std::size_t>(k)], &e = L.milestones[static_cast<std::size_t>(k + 1)];
      for (int f = 0; f < T; ++f) {
        const Eigen::Index r = si * T + f;
        const auto row = raw.row(r).cast<double>();
        const Root ra = compose_root(a, row.segment<4>(kMilestoneFromStart).transpose());
        const Root re = compose_root(e, row.segment<4>(kMilestoneFromGoal).transpose());
        const double w = static_cast<double>(f) / kSegment;
        Root q = blend_roots(ra, re, w);
        q.position = cor.point(q.position);
        const Eigen::Vector4d from_a = relative_root(a, q), from_e = relative_root(e, q);
        target(r, kMilestoneFromStart) = static_cast<float>(from_a[0]);
        target(r, kMilestoneFromStart + 1) = static_cast<float>(from_a[1]);
        target(r, kMilestoneFromGoal) = static_cast<float>(from_e[0]);
        target(r, kMilestoneFromGoal + 1) = static_cast<float>(from_e[1]);
      }
    }
    blend_towards(x0, net.normalization().normalize(target), mask, o.guidance);
  };
  const RowMatrix x = net.normalization().denormalize(sample_stage(net, enc, S, T, nullptr, ids, o, guide ? pull : X0Hook(), o.eta, o.steps));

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
    std::vector<Eigen::Vector4d> seg(static_cast<std::size_t>(T));
    for (int f = 0; f < T; ++f) {
      const auto row = x.row(si * T + f).cast<double>();
      const double w = static_cast<double>(f) / kSegment;
      seg[static_cast<std::size_t>(f)] = packed(blend_roots(compose_root(a, row.segment<4>(kMilestoneFromStart).transpose()),
                                                            compose_root(e, row.segment<4>(kMilestoneFromGoal).transpose()), w));
    }
    // The segment's own ends onto its milestones by a ramp over the whole segment: where the
    // network's segment misses a milestone, neighbouring segments would otherwise meet with
    // a jump there, which the smoothing turns into a burst of speed (3 m/s peaks at seams
    // measured; SAMP's roots never exceed 1.2 m/s).
    const Eigen::Vector4d d0 = packed(a) - seg.front(), d1 = packed(e) - seg.back();
    for (int f = 0; f < T; ++f) {
      const auto row = x.row(si * T + f).cast<double>();
      const double w = static_cast<double>(f) / kSegment;
      const std::size_t idx = static_cast<std::size_t>(k * kSegment + f);
      acc[b][idx] += seg[static_cast<std::size_t>(f)] + ((1 - w) * d0 + w * d1);
      Vec st(kActions + kContacts);
      st << row.segment<kActions>(kMilestoneActions).transpose(), row.tail<kContacts>().transpose();
      acc_state[b][idx] += st;
      count[b][idx] += 1;
    }
  }
  int pushed = 0;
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
    if (ctx.root_smoothing > 0)
      gaussian_smooth<Eigen::Vector4d>(
          n, [&](std::size_t i) { return v[i]; }, [&](std::size_t i, const Eigen::Vector4d& s) { v[i] = s; },
          ctx.root_smoothing, static_cast<int>(std::ceil(3 * ctx.root_smoothing)));
    const Eigen::Vector4d d0 = packed(L.start) - v.front(), d1 = packed(L.goal) - v.back();
    for (std::size_t i = 0; i < n; ++i) {
      const double a0 = std::max(0.0, 1.0 - static_cast<double>(i) / kEndPinFrames);
      const double a1 = std::max(0.0, 1.0 - static_cast<double>(n - 1 - i) / kEndPinFrames);
      v[i] += a0 * d0 + a1 * d1;
    }
    // The push out is a cleanup of the trajectory (like the contact cleanup of the feet): it
    // runs at any s and without guidance too; only --milestones-only turns it off.
    if (o.path_guidance && feats.inflated) pushed += push_out_of_obstacles(*feats.inflated, L, v);
    for (std::size_t i = 0; i < n; ++i) {
      Root r;
      r.position = v[i].head<2>();
      r.facing = v[i].tail<2>().norm() > 1e-6 ? Eigen::Vector2d(v[i].tail<2>().normalized()) : L.start.facing;
      L.roots[i] = r;
    }
    // No sitting or lying far from the leg's object: what the network labels so there becomes
    // walking (motion/foot_contact.h, interaction_reach), before the pose stages read it.
    for (std::size_t i = 0; i < n; ++i) {
      ActionWeights& w = L.actions[i];
      const double keep = interaction_reach((L.roots[i].position - L.anchor).norm());
      w[kWalk] += (1.0 - keep) * (w[kSit] + w[kLie]);
      w[kSit] *= keep;
      w[kLie] *= keep;
    }
    gaussian_smooth<Vec>(
        n, [&](std::size_t i) { return Vec(Eigen::Map<const Vec>(L.actions[i].data(), kActions)); },
        [&](std::size_t i, const Vec& s) { L.actions[i] = normalized_actions(s); });
    // States and env from the smoothed trajectory (the 13-sample windows recomputed). Without
    // an occupancy grid (bench/infill_real, on a features file's takes) the caller fills env.
    for (std::size_t i = 0; i < n; ++i) {
      L.states.push_back(state_vector(trajectory_window(L.roots, L.actions, i), L.contacts[i]));
      if (feats.occupancy) L.env.push_back(feats.env(L.roots[i]));
    }
  }
  if (pushed) ctx.say("generate: " + std::to_string(pushed) + " walking roots pushed out of obstacles' inflation");
}

}  // namespace waymark
