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
  std::map<int, std::size_t> plan_of_anchor;
  sp.sample_anchor.assign(static_cast<std::size_t>(o.samples), 0);
  PlanOptions po = o.plan;
  po.anchor_index = 0;
  po.threads = o.threads;
  // The map once; a route per anchor candidate used.
  const auto map = std::make_shared<const PlanningMap>(build_planning_map(scene, po, timing));
  sp.plans.push_back(plan_on_map(scene, map, po, timing));
  plan_of_anchor[0] = 0;
  const int candidates = static_cast<int>(std::min<std::size_t>(kAnchorCandidates, map->anchors.size()));
  for (int s = 1; s < o.samples; ++s) {
    int a = std::min(candidates - 1,
                     static_cast<int>(counter_uniform(o.seed, stream_id(s, kAnchorStream, 0), 0) * candidates));
    if (!plan_of_anchor.count(a)) {
      try {
        po.anchor_index = a;
        sp.plans.push_back(plan_on_map(scene, map, po, timing));
        plan_of_anchor[a] = sp.plans.size() - 1;
      } catch (const Error&) {
        a = 0;  // that candidate cannot be reached: fall back to the best
      }
    }
    sp.sample_anchor[static_cast<std::size_t>(s)] = a;
  }
  for (int a : sp.sample_anchor) sp.sample_plan.push_back(plan_of_anchor.at(a));
  return sp;
}

namespace {
// The final steps onto the object run from the approach point (the first free cell in front
// of the anchor) to the anchor; this much beyond it still counts as those steps.
constexpr double kNearAnchorMargin = 0.15;
// The way out of an interaction (the leaving leg after its hold) has at least this many
// milestones, ends included.
constexpr std::size_t kMinLeaveMilestones = 4;
}  // namespace

std::vector<Leg> make_legs(const SamplePlans& plans, const std::vector<Root>& goal_roots,
                           const std::vector<Vec>& goal_poses, const Vec& start_pose, const Vec& standing_pose,
                           int action, const MilestoneOptions& milestones) {
  std::vector<Leg> legs;
  for (std::size_t s = 0; s < plans.sample_plan.size(); ++s) {
    const ScenePlan& p = plans.plans[plans.sample_plan[s]];
    for (std::size_t li = 0; li < p.legs.size(); ++li) {
      Leg L;
      L.sample = static_cast<int>(s);
      L.index = static_cast<int>(li);
      L.phase = li == 0 ? 0 : 1;
      L.name = p.legs[li].name;
      L.action = action;
      L.guide = p.legs[li].milestones;
      L.path = p.legs[li].path;
      L.anchor = Eigen::Vector2d(p.anchor.position.x(), p.anchor.position.z());
      L.near_anchor = (p.approach - L.anchor).norm() + kNearAnchorMargin;
      if (L.guide.size() > static_cast<std::size_t>(kMaxMilestones)) {
        // Longer paths than the models know: spread the milestones wider. Each path segment
        // gets ceil(length / spacing) steps, so a spacing of length / (19 − 2.5) leaves
        // room for the rounding up of a few segments within 19.
        MilestoneOptions mo = milestones;
        mo.spacing = p.legs[li].length / (kMaxMilestones - 2.5);
        L.guide = resample_milestones(p.legs[li].path, L.guide.front().facing_deg, L.guide.back().facing_deg, mo);
        if (L.guide.size() > static_cast<std::size_t>(kMaxMilestones)) L.guide.resize(kMaxMilestones);
      }
      if (L.phase == 0) {
        L.start = root_at(p.start, p.start_facing_deg);
        L.goal = goal_roots[s];
        L.start_pose = start_pose;
        L.goal_pose = goal_poses[s];
      } else {
        L.start = goal_roots[s];
        L.goal = root_at(p.end, L.guide.back().facing_deg);
        L.start_pose = goal_poses[s];
        L.goal_pose = standing_pose;
        // The leaving sequences of the data start at the goal frame, mid-interaction: people
        // stay seated a few seconds before they get up. A leg of K from the path alone keeps
        // the character seated to the end on short paths, so the leg starts with
        // kInteractionHold milestones (2 s each) at the anchor.
        // Getting up and walking off takes time too: on a short way out (the end a metre or
        // two from the seat) the path alone gives 3 milestones, and the models keep the
        // character seated until the last 2 s (held-out sofa020, reebokstep022: still seated at
        // the end in 8 and 10 of 10 samples), so the way out gets at least kMinLeaveMilestones.
        if (L.guide.size() < kMinLeaveMilestones) {
          MilestoneOptions mo = milestones;
          mo.min_count = static_cast<int>(kMinLeaveMilestones);
          L.guide = resample_milestones(p.legs[li].path, L.guide.front().facing_deg, L.guide.back().facing_deg, mo);
        }
        const std::size_t hold = std::min<std::size_t>(kInteractionHold, kMaxMilestones - L.guide.size());
        L.guide.insert(L.guide.begin(), hold, L.guide.front());
      }
      L.K = static_cast<int>(L.guide.size());
      legs.push_back(std::move(L));
    }
  }
  return legs;
}

}  // namespace waymark
