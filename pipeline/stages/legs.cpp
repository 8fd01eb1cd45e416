// The plans of the samples (one per anchor candidate used) and the legs they make.
#include <algorithm>
#include <cmath>
#include <map>
#include <memory>

#include "core/error.h"
#include "diffusion/rng.h"
#include "motion/stage_layout.h"
#include "planning/astar.h"
#include "planning/smoothing.h"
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
// A guide path this much longer than the plan's gets more milestones.
constexpr double kMoreMilestonesStretch = 1.15;
}  // namespace

int hold_milestones(double hold_s) {
  return std::clamp(static_cast<int>(std::lround(hold_s / kMilestoneSeconds)), 0, kMaxMilestones - kMinMilestones);
}

namespace {
// Arc length along `path` of its point nearest to q.
double arc_length_at(const std::vector<Eigen::Vector2d>& path, const Eigen::Vector2d& q) {
  double best = 1e300, at = 0, run = 0;
  for (std::size_t i = 1; i < path.size(); ++i) {
    const Eigen::Vector2d v = path[i] - path[i - 1];
    const double len = v.norm();
    const double t = len > 1e-12 ? std::clamp((q - path[i - 1]).dot(v) / (len * len), 0.0, 1.0) : 0.0;
    const double d = (path[i - 1] + t * v - q).norm();
    if (d < best) {
      best = d;
      at = run + t * len;
    }
    run += len;
  }
  return at;
}

// Whether the floor point q (x, z) lies on the map in a free cell of the inflated map.
bool free_on(const InflatedMap& map, const Eigen::Vector2d& q) {
  const GridGeometry2& g = map.map.geom;
  if (!g.contains(q)) return false;
  const Eigen::Vector2i c = g.cell_of(q);
  return !map.map.is_blocked(c.x(), c.y());
}

// `path` resampled at n + 1 points evenly spaced along it.
std::vector<Eigen::Vector2d> resample_evenly(const std::vector<Eigen::Vector2d>& path, int n) {
  const double length = path_length(path);
  std::vector<Eigen::Vector2d> at(static_cast<std::size_t>(n) + 1);
  std::size_t seg = 1;
  double run = 0;
  for (int i = 0; i <= n; ++i) {
    const double want = length * i / n;
    while (seg + 1 < path.size() && run + (path[seg] - path[seg - 1]).norm() < want) {
      run += (path[seg] - path[seg - 1]).norm();
      ++seg;
    }
    const double len = (path[seg] - path[seg - 1]).norm();
    const double f = len > 1e-12 ? std::clamp((want - run) / len, 0.0, 1.0) : 0.0;
    at[static_cast<std::size_t>(i)] = path[seg - 1] + f * (path[seg] - path[seg - 1]);
  }
  return at;
}

// The detour of a wander (a bump of over kDetourMinBump metres) that obstacles hold back to
// under kDetourHeld of its peak: a route round the far side of the obstacle, through the
// point past it along the peak's normal with the most clearance (the search ends at the first
// with kDetourVia beyond the body radius, or at the end of the free stretch; under
// kWanderMargin: no way through; none within kDetourReach: no detour). The route is A* on the
// inflated map with a cost for cells near its blocked edge (kDetourCost cells per cell at the
// edge, falling off as the square of the clearance deficit to 0 at kDetourSoft beyond the body
// radius), so it keeps to the middle of the free space it takes; string pulling shortcuts only
// where the segment keeps kDetourPull beyond the body radius. Refused: a route longer than
// kDetourStretch × the path, or one whose new part (points over kDetourOffPlan from the path)
// comes closer than kDetourGap beyond the body radius to an obstacle — a motion squeezing
// through a gap the plan did not need hits its sides (docs/benchmark/history.md, 2026-12-20).
constexpr double kDetourMinBump = 0.2, kDetourHeld = 0.5, kDetourVia = 0.2, kDetourReach = 2.5, kDetourSoft = 0.3;
constexpr double kDetourCost = 4.0, kDetourPull = 0.15, kDetourStretch = 1.8, kDetourOffPlan = 0.3, kDetourGap = 0.12;

// The detour for `path` (evenly resampled as `at`, n + 1 points) held back at `from`, whose
// normal towards the bump is `normal`; n + 1 evenly spaced points, or empty for none.
std::vector<Eigen::Vector2d> detour_path(const std::vector<Eigen::Vector2d>& path, const std::vector<Eigen::Vector2d>& at,
                                         const Eigen::Vector2d& from, const Eigen::Vector2d& normal,
                                         const InflatedMap& map, int n) {
  const GridGeometry2& g = map.map.geom;
  if (map.clearance.size() != g.size()) return {};
  auto clearance_at = [&](const Eigen::Vector2d& q) {
    if (!g.contains(q)) return -1.0;
    const Eigen::Vector2i c = g.cell_of(q);
    return static_cast<double>(map.clearance[g.index(c.x(), c.y())]);
  };
  const GridView inflated{map.map.blocked.data(), g.width, g.height};
  auto free_at = [&](const Eigen::Vector2d& q) { return free_on(map, q); };
  constexpr double kProbe = 0.02;
  bool crossed = false;
  double best = -1;
  Eigen::Vector2d via;
  for (double r = 0; r <= kDetourReach; r += kProbe) {
    const Eigen::Vector2d q = from + r * normal;
    const double c = clearance_at(q);
    if (c < 0) break;
    if (c < map.radius) {
      if (best >= 0) break;  // the far side's free stretch has ended
      crossed = true;
    } else if (crossed && c > best) {
      best = c;
      via = q;
      if (c >= map.radius + kDetourVia) break;
    }
  }
  if (best < map.radius + kWanderMargin) return {};
  // The route runs between the first and the last of the evenly spaced points that are free
  // (a leg's path ends on its anchor, inside the object's inflation); before and after them,
  // the path's own points.
  std::size_t first_free = 0, last_free = at.size() - 1;
  while (first_free < at.size() && !free_at(at[first_free])) ++first_free;
  while (last_free > first_free && !free_at(at[last_free])) --last_free;
  if (last_free <= first_free) return {};
  std::vector<float> cost(g.size(), 0.0f);
  std::vector<std::uint8_t> narrow(g.size(), 0);
  for (std::size_t i = 0; i < g.size(); ++i) {
    const double deficit = std::max(0.0, (map.radius + kDetourSoft - map.clearance[i]) / kDetourSoft);
    cost[i] = static_cast<float>(kDetourCost * deficit * deficit);
    narrow[i] = map.clearance[i] < map.radius + kDetourPull;
  }
  AStar astar;
  const Eigen::Vector2i a = g.cell_of(at[first_free]), v = g.cell_of(via), b = g.cell_of(at[last_free]);
  const AStarResult to_via = astar.search(inflated, a, v, cost.data());
  if (!to_via.found) return {};
  const AStarResult from_via = astar.search(inflated, v, b, cost.data());
  if (!from_via.found) return {};
  // Each half pulled on its own, so the route keeps its via point.
  const GridView pull_view{narrow.data(), g.width, g.height};
  std::vector<Eigen::Vector2d> route(at.begin(), at.begin() + static_cast<std::ptrdiff_t>(first_free));
  for (const Eigen::Vector2d& c : string_pull(pull_view, to_via.cells)) route.push_back(g.origin + g.cell * c);
  const std::vector<Eigen::Vector2d> back = string_pull(pull_view, from_via.cells);
  for (std::size_t i = 1; i < back.size(); ++i) route.push_back(g.origin + g.cell * back[i]);
  route.insert(route.end(), at.begin() + static_cast<std::ptrdiff_t>(last_free) + 1, at.end());
  route.front() = path.front();
  route.back() = path.back();
  if (path_length(route) > kDetourStretch * path_length(path)) return {};
  std::vector<Eigen::Vector2d> out = resample_evenly(route, n);
  out.front() = path.front();
  out.back() = path.back();
  for (std::size_t i = 1; i < out.size(); ++i)
    if (free_at(out[i - 1]) && free_at(out[i]) &&
        !line_of_sight(inflated, (out[i - 1] - g.origin) / g.cell, (out[i] - g.origin) / g.cell))
      return {};
  for (const Eigen::Vector2d& q : out) {
    if (!free_at(q)) continue;
    double off = 1e300;
    for (const Eigen::Vector2d& p : at) off = std::min(off, (q - p).norm());
    if (off > kDetourOffPlan && clearance_at(q) < map.radius + kDetourGap) return {};
  }
  return out;
}
}  // namespace

std::vector<Eigen::Vector2d> wander_path(const std::vector<Eigen::Vector2d>& path, const InflatedMap& map, double jitter,
                                         std::uint64_t seed, std::uint64_t stream) {
  const double length = path_length(path);
  if (path.size() < 2 || length < 1.0 || jitter <= 0) return path;
  const GridGeometry2& g = map.map.geom;
  auto free_at = [&](const Eigen::Vector2d& q) { return free_on(map, q); };
  // The skew keeps the bump on one side of the path (its factor stays between ¼ and 1¾).
  const double amplitude = jitter * counter_normal(seed, stream, 0),
               skew = std::clamp(counter_normal(seed, stream, 1), -1.5, 1.5);
  const double side = amplitude < 0 ? -1.0 : 1.0;
  // Points every kStep metres along the path, each moved along its normal by the bump, as far
  // as free space allows.
  constexpr double kStep = 0.1, kProbe = 0.02, kSlope = 0.5;
  const int n = std::max(2, static_cast<int>(std::ceil(length / kStep)));
  const std::vector<Eigen::Vector2d> at = resample_evenly(path, n);
  std::vector<Eigen::Vector2d> normal(at.size(), Eigen::Vector2d::Zero());
  std::vector<double> offset(at.size(), 0.0), want(at.size(), 0.0);
  for (int i = 1; i < n; ++i) {
    const double u = static_cast<double>(i) / n;
    want[static_cast<std::size_t>(i)] =
        std::abs(amplitude) * std::pow(std::sin(M_PI * u), 2) * (1.0 + 0.5 * skew * (2.0 * u - 1.0));
  }
  for (int i = 1; i < n; ++i) {
    const auto iu = static_cast<std::size_t>(i);
    const Eigen::Vector2d tangent = at[iu + 1] - at[iu - 1];
    if (tangent.norm() < 1e-9 || !free_at(at[iu])) continue;
    normal[iu] = side * Eigen::Vector2d(-tangent.y(), tangent.x()).normalized();
    double reach = 0;  // free along the normal, up to the wanted offset plus the margin
    while (reach < want[iu] + kWanderMargin && free_at(at[iu] + (reach + kProbe) * normal[iu])) reach += kProbe;
    offset[iu] = std::clamp(reach - kWanderMargin, 0.0, want[iu]);
  }
  // Where an obstacle holds a point back, its shortfall from the bump tapers off along the
  // path at kSlope per metre, so its neighbours are held back too (no kinks into the
  // inflation); in free space the bump is whole.
  const double step = length / n;
  std::vector<double> shortfall(at.size());
  for (std::size_t i = 0; i < at.size(); ++i) shortfall[i] = want[i] - offset[i];
  for (std::size_t i = 1; i < at.size(); ++i) shortfall[i] = std::max(shortfall[i], shortfall[i - 1] - kSlope * step);
  for (std::size_t i = at.size() - 1; i-- > 0;) shortfall[i] = std::max(shortfall[i], shortfall[i + 1] - kSlope * step);
  for (std::size_t i = 0; i < at.size(); ++i) offset[i] = std::max(0.0, want[i] - shortfall[i]);
  const std::size_t peak = static_cast<std::size_t>(std::max_element(want.begin(), want.end()) - want.begin());
  if (want[peak] > kDetourMinBump && normal[peak].norm() > 0 &&
      *std::max_element(offset.begin(), offset.end()) < kDetourHeld * want[peak]) {
    std::vector<Eigen::Vector2d> d = detour_path(path, at, at[peak], normal[peak], map, n);
    if (!d.empty()) return d;
  }
  std::vector<Eigen::Vector2d> out(at.size());
  for (std::size_t i = 0; i < at.size(); ++i) out[i] = at[i] + offset[i] * normal[i];
  out.front() = path.front();
  out.back() = path.back();
  const GridView view{map.map.blocked.data(), g.width, g.height};
  for (std::size_t i = 1; i < out.size(); ++i)
    if (!line_of_sight(view, (out[i - 1] - g.origin) / g.cell, (out[i] - g.origin) / g.cell) &&
        line_of_sight(view, (at[i - 1] - g.origin) / g.cell, (at[i] - g.origin) / g.cell))
      return path;
  return out;
}

std::vector<Leg> make_legs(const SamplePlans& plans, const std::vector<InteractionPoses>& poses,
                           const std::optional<Vec>& start_pose, const Vec& standing_pose, const GenerateOptions& o) {
  const MilestoneOptions& milestones = o.plan.milestones;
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
        L.start = after_join ? root_at(L.path.front(), L.guide.front().facing_deg)
                             : root_at(p.start, p.start_facing_deg);
        L.goal = goal_root(t);
        // At a join the pose is the previous leg's (filled in by the milestone-pose stage);
        // until then the standing pose stands in for it as a condition.
        L.start_pose = after_join ? standing_pose : (start_pose ? *start_pose : standing_pose);
        L.goal_pose = pose_of(pl.task);
        if (after_join) L.prev = static_cast<int>(legs.size()) - 1;
      } else {
        L.start = goal_root(t);
        L.goal = root_at(L.path.back(), L.guide.back().facing_deg);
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
      // A sample of its own: the path wanders, and the guide milestones (as many as on the
      // plan's path, so the leg keeps its length in time) move with it, facing along it.
      if (s > 0 && o.guided && o.path_jitter > 0) {
        const std::vector<Eigen::Vector2d> w = wander_path(pl.path, p.map->inflated, o.path_jitter, o.seed,
                                                           stream_id(static_cast<int>(s), kGuidePathStream, static_cast<int>(li)));
        if (w != pl.path) {
          L.path = w;
          const double length = path_length(pl.path);
          const int n = static_cast<int>(w.size()) - 1;
          // Each walking milestone's arc fraction along the plan's path (the hold's stay at
          // the anchor). A guide path over kMoreMilestonesStretch × the plan's (a detour, or a
          // wide wander) gets more milestones, at the same fractions interpolated, so they stay
          // as far apart as the plan's: the motion keeps its pace and follows the route's corners.
          const auto hold = static_cast<std::size_t>(L.hold);
          std::vector<double> f;
          for (std::size_t k = hold; k < L.guide.size(); ++k)
            f.push_back(std::clamp(arc_length_at(pl.path, L.guide[k].position) / length, 0.0, 1.0));
          f.front() = 0;
          f.back() = 1;
          const double stretch = path_length(w) / length;
          const std::size_t walking = f.size();
          std::size_t more = walking;
          if (stretch > kMoreMilestonesStretch)
            more = std::clamp<std::size_t>(static_cast<std::size_t>(std::lround((walking - 1) * stretch)) + 1, walking,
                                           static_cast<std::size_t>(kMaxMilestones) - hold);
          std::vector<GuideMilestone> walk(more);
          walk.front() = L.guide[hold];
          walk.back() = L.guide.back();
          for (std::size_t j = 1; j + 1 < more; ++j) {
            const double at = static_cast<double>(j) * (walking - 1) / (more - 1);
            const auto lo = std::min(walking - 2, static_cast<std::size_t>(at));
            const double frac = f[lo] + (at - lo) * (f[lo + 1] - f[lo]);
            const double x = frac * n;
            const int i = std::min(n - 1, static_cast<int>(x));
            const auto iu = static_cast<std::size_t>(i);
            const Eigen::Vector2d d = w[iu + 1] - w[iu];
            walk[j].position = w[iu] + (x - i) * d;
            walk[j].facing_deg = d.norm() > 1e-9 ? facing_deg_of(d.normalized()) : L.guide[hold + lo].facing_deg;
          }
          L.guide.resize(hold);
          L.guide.insert(L.guide.end(), walk.begin(), walk.end());
        }
      }
      L.K = static_cast<int>(L.guide.size());
      legs.push_back(std::move(L));
    }
  }
  return legs;
}

}  // namespace waymark
