// Stage 2, milestone points: the leg's milestone roots and states by DDIM. With guidance the
// A* guide is injected into x̂₀ (eq. 3 of the supplement: x̂₀ ← s·x̂₀ + (1 − s)·guide on the
// guided entries while t ≥ t_stop) and K comes from the guide; without it K is drawn from
// the network's length head.
#include "diffusion/rng.h"
#include "motion/stage_layout.h"
#include "pipeline/stages/stages.h"

namespace waymark {

namespace {

// K drawn from the length head's softmax over kMinMilestones..19 (one uniform per leg).
void draw_lengths(const StageNetwork& net, const Conditions& c, std::vector<Leg>& legs, std::uint64_t seed,
                  int threads) {
  const int B = static_cast<int>(legs.size());
  const RowMatrix logits = net.length_logits(net.encode(c, B, kMaxMilestones, threads), threads);
  for (int b = 0; b < B; ++b) {
    Leg& L = legs[static_cast<std::size_t>(b)];
    const auto row = logits.row(b);
    const float mx = row.maxCoeff();
    std::vector<double> p(kLengthClasses, 0.0);
    double sum = 0;
    for (int k = kMinMilestones; k < kLengthClasses; ++k) sum += p[static_cast<std::size_t>(k)] = std::exp(row(k) - mx);
    double u = counter_uniform(seed, stream_id(L.sample, kMilestonePointStream, kLengthDrawItem + L.index), 0) * sum;
    int K = kLengthClasses - 1;
    for (int k = kMinMilestones; k < kLengthClasses; ++k)
      if ((u -= p[static_cast<std::size_t>(k)]) <= 0) {
        K = k;
        break;
      }
    L.K = K;
  }
}

}  // namespace

void sample_milestone_points(const StageNetwork& net, std::vector<Leg>& legs, const StageContext& ctx) {
  ScopedTimer timer(ctx.timing, "milestone_points");
  const GenerateOptions& o = ctx.options;
  const SceneFeatures& feats = ctx.features;
  const int B = static_cast<int>(legs.size());
  ctx.say("generate: milestone points (" + std::to_string(B) + " legs, " + std::to_string(o.steps) + " DDIM steps)");
  // The prefix conditions (stage_layout.h): K one-hot, start and goal poses, I and env at
  // both ends, transform+style of both ends.
  std::vector<Vec> start_pose, goal_pose, grid_start, grid_goal, env_start, env_goal, style_start, style_goal;
  for (Leg& L : legs) {
    start_pose.push_back(L.start_pose);
    goal_pose.push_back(L.goal_pose);
    grid_start.push_back(feats.grid(L.start, L.object));
    grid_goal.push_back(feats.grid(L.goal, L.object));
    env_start.push_back(feats.env(L.start));
    env_goal.push_back(feats.env(L.goal));
    style_start.push_back(transform_style(L.start, L.goal, L.action, L.phase));
    style_goal.push_back(transform_style(L.goal, L.start, L.action, L.phase));
    L.grid_start = grid_start.back();
  }
  auto conditions = [&]() {
    std::vector<Vec> length;
    for (const Leg& L : legs) {
      Vec one_hot = Vec::Zero(kLengthClasses);
      one_hot[L.K] = 1.0;
      length.push_back(one_hot);
    }
    Conditions c;
    c.prefix = {rows_of(length, kLengthClasses),        rows_of(start_pose, kPoseDim),
                rows_of(goal_pose, kPoseDim),           rows_of(grid_start, kObjectGridValues),
                rows_of(grid_goal, kObjectGridValues),  rows_of(env_start, kEnvValues),
                rows_of(env_goal, kEnvValues),          rows_of(style_start, kTransformStyleDim),
                rows_of(style_goal, kTransformStyleDim)};
    return c;
  };
  if (!o.guided) draw_lengths(net, conditions(), legs, o.seed, o.threads);
  const EncodedConditions enc = net.encode(conditions(), B, kMaxMilestones, o.threads);

  // The guide: for milestone k its root seen from the previous guide milestone, from the
  // start and from the goal (x, z only; the facings stay free).
  std::vector<std::uint8_t> pad(static_cast<std::size_t>(B * kMaxMilestones), 0);
  RowMatrix guide = RowMatrix::Zero(B * kMaxMilestones, kMilestoneDim), mask = guide;
  std::vector<std::uint64_t> ids;
  for (int b = 0; b < B; ++b) {
    const Leg& L = legs[static_cast<std::size_t>(b)];
    ids.push_back(stream_id(L.sample, kMilestonePointStream, L.index));
    for (int k = L.K; k < kMaxMilestones; ++k) pad[static_cast<std::size_t>(b * kMaxMilestones + k)] = 1;
    if (!o.guided) continue;
    for (int k = 0; k < L.K; ++k) {
      const GuideMilestone& g = L.guide[static_cast<std::size_t>(k)];
      const GuideMilestone& prev = L.guide[static_cast<std::size_t>(std::max(0, k - 1))];
      const Root m = root_at(g.position, g.facing_deg), pm = root_at(prev.position, prev.facing_deg);
      // The reference guides the previous- and start-relative x, z; the goal-relative x, z
      // are guided too, because the milestone roots blend start- and goal-relative
      // predictions (weights rising along the sequence) and an unguided second half would
      // leave the path.
      const Eigen::Vector4d rp = relative_root(pm, m), rs = relative_root(L.start, m), rg = relative_root(L.goal, m);
      const Eigen::Index r = b * kMaxMilestones + k;
      guide(r, kMilestoneFromPrevious) = static_cast<float>(rp[0]);
      guide(r, kMilestoneFromPrevious + 1) = static_cast<float>(rp[1]);
      guide(r, kMilestoneFromStart) = static_cast<float>(rs[0]);
      guide(r, kMilestoneFromStart + 1) = static_cast<float>(rs[1]);
      guide(r, kMilestoneFromGoal) = static_cast<float>(rg[0]);
      guide(r, kMilestoneFromGoal + 1) = static_cast<float>(rg[1]);
      for (int c : {kMilestoneFromPrevious, kMilestoneFromStart, kMilestoneFromGoal}) {
        mask(r, c) = 1.0f;
        mask(r, c + 1) = 1.0f;
      }
    }
  }
  // What the plan knows of each milestone's action, inpainted at every step, guided or not:
  // at the interaction (an approach's goal, a leave's start and hold) the task's action alone;
  // at a standing end (the start, the end point, a join) no sitting or lying. The rest is the
  // network's. Without it, a take's low step (held-out reebokstep022) came out seated from the
  // standing start to the end in 10 of 10 samples.
  RowMatrix known = RowMatrix::Zero(B * kMaxMilestones, kMilestoneDim), known_mask = known;
  for (int b = 0; b < B; ++b) {
    const Leg& L = legs[static_cast<std::size_t>(b)];
    for (int k = 0; k < L.K; ++k) {
      const bool at_interaction = L.phase == 0 ? k == L.K - 1 : k <= L.hold;
      const bool standing = L.phase == 0 ? k == 0 : k == L.K - 1;
      const Eigen::Index r = b * kMaxMilestones + k;
      if (at_interaction) {
        for (int a = 0; a < kActions; ++a) {
          known(r, kMilestoneActions + a) = a == L.action ? 1.0f : 0.0f;
          known_mask(r, kMilestoneActions + a) = 1.0f;
        }
      } else if (standing) {
        known_mask(r, kMilestoneActions + kSit) = known_mask(r, kMilestoneActions + kLie) = 1.0f;
      }
    }
  }
  const RowMatrix guide_n = net.normalization().normalize(guide), known_n = net.normalization().normalize(known);
  X0Hook inject = [&](RowMatrix& x0, int t) {
    if (o.guided && t >= o.t_stop) blend_towards(x0, guide_n, mask, o.guidance);
    blend_towards(x0, known_n, known_mask, 0.0);
  };
  const RowMatrix x = net.normalization().denormalize(sample_stage(net, enc, B, kMaxMilestones, &pad, ids, o, inject, o.eta, o.steps));

  // Milestone roots: the start- and goal-relative predictions blended, the goal's weight
  // rising along the leg; the ends are the leg's own.
  for (int b = 0; b < B; ++b) {
    Leg& L = legs[static_cast<std::size_t>(b)];
    for (int k = 0; k < L.K; ++k) {
      const auto row = x.row(b * kMaxMilestones + k).cast<double>();
      const Eigen::Vector4d rs = row.segment<4>(kMilestoneFromStart).transpose();
      const Eigen::Vector4d rg = row.segment<4>(kMilestoneFromGoal).transpose();
      const double w = static_cast<double>(k) / (L.K - 1);
      Root m = blend_roots(compose_root(L.start, rs), compose_root(L.goal, rg), w);
      if (k == 0) m = L.start;
      if (k == L.K - 1) m = L.goal;
      L.milestones.push_back(m);
      L.milestone_states.push_back(row.tail(kStateDim).transpose());
    }
  }
}

}  // namespace waymark
