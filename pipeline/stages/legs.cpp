// The plans of the samples (one per anchor candidate used) and the legs they make.
#include <map>
#include <memory>

#include "core/error.h"
#include "diffusion/rng.h"
#include "motion/stage_layout.h"
#include "pipeline/stages/stages.h"

namespace waymark {

SamplePlans plan_samples(const Scene& scene, const GenerateOptions& o, TimingContext* timing) {
  SamplePlans sp;
  std::map<std::vector<int>, std::size_t> plan_of;
  PlanOptions po = o.plan;
  po.anchor_index = 0;
  po.threads = o.threads;
  // The map once; a route per combination of anchor candidates used.
  const auto map = std::make_shared<const PlanningMap>(build_planning_map(scene, po, timing));
  const std::size_t n = map->anchors.size();
  const std::vector<int> best(n, 0);
  po.task_anchors = best;
  sp.plans.push_back(plan_on_map(scene, map, po, timing));
  plan_of[best] = 0;
  for (int s = 0; s < o.samples; ++s) {
    std::vector<int> a = best;
    if (s > 0)
      for (std::size_t i = 0; i < n; ++i) {
        const int candidates = static_cast<int>(std::min<std::size_t>(kAnchorCandidates, map->anchors[i].size()));
        a[i] = std::min(candidates - 1, static_cast<int>(counter_uniform(o.seed,
                                                                        stream_id(s, kAnchorStream, static_cast<int>(i)), 0) *
                                                         candidates));
      }
    if (!plan_of.count(a)) {
      try {
        po.task_anchors = a;
        sp.plans.push_back(plan_on_map(scene, map, po, timing));
        plan_of[a] = sp.plans.size() - 1;
      } catch (const Error&) {
        a = best;  // those candidates cannot be reached: fall back to the best
      }
    }
    sp.sample_anchors.push_back(a);
    sp.sample_plan.push_back(plan_of.at(a));
  }
  return sp;
}

namespace {
// The final steps onto the object run from the approach point (the first free cell in front
// of the anchor) to the anchor; this much beyond it still counts as those steps.
constexpr double kNearAnchorMargin = 0.15;
// The way out of an interaction (the leaving leg after its hold) has at least this many
// milestones, ends included.
constexpr std::size_t kMinLeaveMilestones = 4;
// Seconds per milestone (kSegment frames at 30 fps).
constexpr double kMilestoneSeconds = 2.0;
}  // namespace

int hold_milestones(double hold_s) {
  return std::clamp(static_cast<int>(std::lround(hold_s / kMilestoneSeconds)), 0, kMaxMilestones - kMinMilestones);
}

std::vector<Leg> make_legs(const SamplePlans& plans, const std::vector<InteractionPoses>& poses,
                           const std::optional<Vec>& start_pose, const Vec& standing_pose,
                           const MilestoneOptions& milestones) {
  std::vector<Leg> legs;
  for (std::size_t s = 0; s < plans.sample_plan.size(); ++s) {
    const ScenePlan& p = plans.plans[plans.sample_plan[s]];
    auto pose_of = [&](int task) -> const Vec& {
      if (task == 0 && p.seated_start && start_pose) return *start_pose;
      return poses[s][static_cast<std::size_t>(task)];
    };
    for (std::size_t li = 0; li < p.legs.size(); ++li) {
      const PlannedLeg& pl = p.legs[li];
      const PlannedTask& t = p.tasks[static_cast<std::size_t>(pl.task)];
      Leg L;
      L.sample = static_cast<int>(s);
      L.index = static_cast<int>(li);
      L.phase = pl.name == "approach" ? 0 : 1;
      L.name = pl.name;
      L.action = t.action == Action::Lie ? kLie : kSit;
      L.task = pl.task;
      L.object = t.object;
      L.guide = pl.milestones;
      L.path = pl.path;
      L.anchor = Eigen::Vector2d(t.anchor.position.x(), t.anchor.position.z());
      L.near_anchor = (t.approach - L.anchor).norm() + kNearAnchorMargin;
      if (L.guide.size() > static_cast<std::size_t>(kMaxMilestones)) {
        // Longer paths than the models know: spread the milestones wider. Each path segment
        // gets ceil(length / spacing) steps, so a spacing of length / (19 − 2.5) leaves
        // room for the rounding up of a few segments within 19.
        MilestoneOptions mo = milestones;
        mo.spacing = pl.length / (kMaxMilestones - 2.5);
        L.guide = resample_milestones(pl.path, L.guide.front().facing_deg, L.guide.back().facing_deg, mo);
        if (L.guide.size() > static_cast<std::size_t>(kMaxMilestones)) L.guide.resize(kMaxMilestones);
      }
      // A leg that begins at a transition's midpoint follows the leave leg before it.
      const bool after_join = L.phase == 0 && li > 0;
      const bool before_join = L.phase == 1 && li + 1 < p.legs.size();
      if (L.phase == 0) {
        L.start = after_join ? root_at(pl.path.front(), L.guide.front().facing_deg)
                             : root_at(p.start, p.start_facing_deg);
        L.goal = goal_root(t);
        // At a join the pose is the previous leg's (filled in by the milestone-pose stage);
        // until then the standing pose stands in for it as a condition.
        L.start_pose = after_join ? standing_pose : (start_pose ? *start_pose : standing_pose);
        L.goal_pose = pose_of(pl.task);
        if (after_join) L.prev = static_cast<int>(legs.size()) - 1;
      } else {
        L.start = goal_root(t);
        L.goal = root_at(pl.path.back(), L.guide.back().facing_deg);
        L.start_pose = pose_of(pl.task);
        L.goal_pose = standing_pose;
        L.ends_in_join = before_join;
        // The leaving sequences of the data start at the goal frame, mid-interaction: people
        // stay seated a few seconds before they get up. A leg of K from the path alone keeps
        // the character seated to the end on short paths, so the leg starts with the
        // interaction's hold (hold_s: 4 s by default, 2 milestones) at the anchor.
        // Getting up and walking off takes time too: on a short way out (the end a metre or
        // two from the seat) the path alone gives 3 milestones, and the models keep the
        // character seated until the last 2 s (held-out sofa020, reebokstep022: still seated at
        // the end in 8 and 10 of 10 samples), so the way out gets at least kMinLeaveMilestones.
        if (L.guide.size() < kMinLeaveMilestones) {
          MilestoneOptions mo = milestones;
          mo.min_count = static_cast<int>(kMinLeaveMilestones);
          L.guide = resample_milestones(pl.path, L.guide.front().facing_deg, L.guide.back().facing_deg, mo);
        }
        const std::size_t hold = std::min<std::size_t>(static_cast<std::size_t>(hold_milestones(t.hold_s)),
                                                       kMaxMilestones - L.guide.size());
        L.guide.insert(L.guide.begin(), hold, L.guide.front());
        L.hold = static_cast<int>(hold);
      }
      L.K = static_cast<int>(L.guide.size());
      legs.push_back(std::move(L));
    }
  }
  return legs;
}

}  // namespace waymark
