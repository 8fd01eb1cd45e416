#include "planning/route.h"

#include <cmath>
#include <sstream>

#include "core/error.h"
#include "planning/astar.h"
#include "planning/smoothing.h"

namespace waymark {

namespace {

std::string fmt_point(const Eigen::Vector2d& p) {
  std::ostringstream s;
  s.setf(std::ios::fixed);
  s.precision(2);
  s << "(" << p.x() << ", " << p.y() << ")";
  return s.str();
}

GridView view_of(const WalkableMap& m) { return {m.blocked.data(), m.geom.width, m.geom.height}; }

// Names the objects whose footprint is within `reach` of the floor point p, for messages.
std::string obstacle_names(const Scene& scene, const Eigen::Vector2d& p, double reach) {
  std::string names;
  for (const auto& o : scene.objects) {
    if (p.x() >= o.box.min.x() - reach && p.x() <= o.box.max.x() + reach && p.y() >= o.box.min.z() - reach &&
        p.y() <= o.box.max.z() + reach) {
      names += (names.empty() ? "\"" : ", \"") + o.spec.name + "\"";
    }
  }
  return names.empty() ? "an obstacle" : names;
}

// Checks a start or end point and returns the cell to search from.
Eigen::Vector2i place_endpoint(const Scene& scene, const ScenePlan& plan, const PlanOptions& opt,
                               const Eigen::Vector2d& p, const char* what, Eigen::Vector2d* snapped,
                               std::vector<std::string>* warnings) {
  const GridGeometry2& g = plan.map->walkable.geom;
  const std::string file = scene.file.path.string() + ": ";
  if (!g.contains(p)) {
    std::ostringstream s;
    s << file << what << " " << fmt_point(p) << " is outside the planning bounds " << fmt_point(g.origin) << " – "
      << fmt_point(g.origin + g.cell * Eigen::Vector2d(g.width, g.height));
    throw Error(s.str(), ErrorKind::Plan);
  }
  Eigen::Vector2i c = g.cell_of(p);
  if (plan.map->walkable.is_blocked(c.x(), c.y()))
    throw Error(file + what + " " + fmt_point(p) + " is inside obstacle " + obstacle_names(scene, p, g.cell),
                ErrorKind::Plan);
  *snapped = p;
  if (!plan.map->inflated.map.is_blocked(c.x(), c.y())) return c;
  // Within the body radius of an obstacle: move to the nearest free cell nearby.
  const int reach = static_cast<int>(std::ceil(opt.max_snap / g.cell));
  double best = 1e300;
  Eigen::Vector2i best_c(-1, -1);
  for (int dy = -reach; dy <= reach; ++dy)
    for (int dx = -reach; dx <= reach; ++dx) {
      int x = c.x() + dx, y = c.y() + dy;
      if (x < 0 || y < 0 || x >= g.width || y >= g.height || plan.map->inflated.map.is_blocked(x, y)) continue;
      double d = (g.centre(x, y) - p).norm();
      if (d < best - 1e-12) {
        best = d;
        best_c = {x, y};
      }
    }
  if (best_c.x() < 0 || best > opt.max_snap) {
    std::ostringstream s;
    s << file << what << " " << fmt_point(p) << " is closer than the body radius (" << opt.body_radius
      << " m) to obstacle " << obstacle_names(scene, p, opt.body_radius + g.cell) << ", with no free space within "
      << opt.max_snap << " m";
    throw Error(s.str(), ErrorKind::Plan);
  }
  *snapped = g.centre(best_c.x(), best_c.y());
  std::ostringstream s;
  s.precision(2);
  s << what << " " << fmt_point(p) << " is within the body radius of "
    << obstacle_names(scene, p, opt.body_radius + g.cell) << "; the path starts from the nearest free point "
    << fmt_point(*snapped) << " (" << best << " m away)";
  warnings->push_back(s.str());
  return best_c;
}

std::vector<Eigen::Vector2d> to_world(const GridGeometry2& g, const std::vector<Eigen::Vector2d>& cell_points) {
  std::vector<Eigen::Vector2d> out;
  out.reserve(cell_points.size());
  for (const auto& c : cell_points) out.push_back(g.origin + g.cell * c);
  return out;
}

void push_unique(std::vector<Eigen::Vector2d>& path, const Eigen::Vector2d& p) {
  if (path.empty() || (path.back() - p).norm() > 1e-9) path.push_back(p);
}

// A leg from an A* result: the cell path, and the string-pulled path from `from` through the
// pulled cells to `to` (the exact start, anchor or end points rather than cell centres).
PlannedLeg make_leg(const char* name, const GridGeometry2& g, const GridView& inflated, const AStarResult& r,
                    const Eigen::Vector2d& from, const Eigen::Vector2d& to) {
  PlannedLeg leg;
  leg.name = name;
  leg.expanded = r.expanded;
  std::vector<Eigen::Vector2d> centres;
  for (const auto& c : r.cells) centres.emplace_back(c.x() + 0.5, c.y() + 0.5);
  leg.grid_path = to_world(g, centres);
  push_unique(leg.path, from);
  for (const auto& p : to_world(g, string_pull(inflated, r.cells))) push_unique(leg.path, p);
  push_unique(leg.path, to);
  leg.length = path_length(leg.path);
  return leg;
}

}  // namespace

namespace {

// Where an interaction's object stands (its box centre on the floor), for the finder's
// facing hint of the next interaction.
Eigen::Vector2d object_centre(const Scene& scene, int object) {
  const Aabb3& b = scene.objects[static_cast<std::size_t>(object)].box;
  return {0.5 * (b.min.x() + b.max.x()), 0.5 * (b.min.z() + b.max.z())};
}

// Cuts a path at `at` metres along it: the part before (ending at the cut point) and after.
std::pair<std::vector<Eigen::Vector2d>, std::vector<Eigen::Vector2d>> cut_path(const std::vector<Eigen::Vector2d>& p,
                                                                                double at) {
  std::vector<Eigen::Vector2d> a{p.front()}, b;
  double run = 0;
  std::size_t i = 1;
  for (; i < p.size(); ++i) {
    const double seg = (p[i] - p[i - 1]).norm();
    if (run + seg >= at && seg > 0) {
      const Eigen::Vector2d m = p[i - 1] + (at - run) / seg * (p[i] - p[i - 1]);
      push_unique(a, m);
      b.push_back(m);
      break;
    }
    run += seg;
    push_unique(a, p[i]);
  }
  if (b.empty()) b.push_back(p.back());
  for (; i < p.size(); ++i) push_unique(b, p[i]);
  return {a, b};
}

// Metres from each cell's centre to the nearest blocked cell that is not inside `own` (an
// interaction's object, its box grown by a cell); +inf where there is none.
std::vector<float> clearance_from_others(const WalkableMap& walkable, const Aabb3& own) {
  const GridGeometry2& g = walkable.geom;
  std::vector<std::uint8_t> seed(g.size(), 0);
  for (int row = 0; row < g.height; ++row)
    for (int col = 0; col < g.width; ++col) {
      if (!walkable.is_blocked(col, row)) continue;
      const Eigen::Vector2d c = g.centre(col, row);
      const bool mine = c.x() >= own.min.x() - g.cell && c.x() <= own.max.x() + g.cell &&
                        c.y() >= own.min.z() - g.cell && c.y() <= own.max.z() + g.cell;
      seed[g.index(col, row)] = !mine;
    }
  const std::vector<double> d2 = squared_distance_transform(seed, g.width, g.height, 1);
  std::vector<float> out(d2.size());
  for (std::size_t i = 0; i < d2.size(); ++i) out[i] = static_cast<float>(std::sqrt(d2[i]) * g.cell);
  return out;
}

double direction_deg(const Eigen::Vector2d& from, const Eigen::Vector2d& to) {
  const Eigen::Vector2d d = to - from;
  return facing_deg_of(d.norm() > 1e-9 ? d.normalized() : Eigen::Vector2d(0, 1));
}

}  // namespace

std::vector<PlannedTask> plan_interactions(const SceneFile& file) {
  std::vector<PlannedTask> out;
  if (file.start_on) {
    PlannedTask t;
    t.task = -1;
    t.object = file.start_on->object;
    t.action = file.start_on->action;
    t.hold_s = file.start_on->hold_s;
    t.label = "start.on";
    out.push_back(t);
  }
  for (std::size_t i = 0; i < file.tasks.size(); ++i) {
    PlannedTask t;
    t.task = static_cast<int>(i);
    t.object = file.tasks[i].object;
    t.action = file.tasks[i].action;
    t.hold_s = file.tasks[i].hold_s;
    t.label = file.task_list ? "tasks[" + std::to_string(i) + "]" : "target";
    out.push_back(t);
  }
  return out;
}

std::vector<Anchor> interaction_anchors(const Scene& scene, const std::vector<PlannedTask>& tasks, std::size_t i) {
  std::optional<Eigen::Vector2d> hint;
  if (i > 0)
    hint = object_centre(scene, tasks[i - 1].object);
  else if (scene.file.start)
    hint = scene.file.start->position;
  else if (tasks.size() > 1)
    hint = object_centre(scene, tasks[1].object);
  else if (scene.file.end)
    hint = scene.file.end->position;
  const TaskSpec spec =
      tasks[i].task < 0 ? *scene.file.start_on : scene.file.tasks[static_cast<std::size_t>(tasks[i].task)];
  const std::string what = tasks[i].label == "target" ? "target " : tasks[i].label + ": ";
  return task_anchors(scene, spec, what, hint);
}

namespace {

void check_plannable(const Scene& scene) {
  const std::string file = scene.file.path.string() + ": ";
  if (!scene.file.start && !scene.file.start_on) throw Error(file + "\"start\" is required for planning");
  if (scene.file.tasks.empty() && !scene.file.start_on)
    throw Error(file + "no object has \"target\": true and there are no \"tasks\" (planning needs one)",
                ErrorKind::Input);
  if (scene.file.tasks.empty() && !scene.file.end)
    throw Error(file + "a seated start with no \"tasks\" needs an \"end\" to walk to", ErrorKind::Input);
}

}  // namespace

PlanningMap build_planning_map(const Scene& scene, const PlanOptions& opt, TimingContext* timing) {
  check_plannable(scene);
  if (!(opt.body_radius >= 0)) throw Error("body radius must not be negative");
  PlanningMap map;
  std::vector<VoxelizeInput> inputs;
  for (const auto& o : scene.objects) inputs.push_back({&o.world, o.checks.solid()});
  {
    ScopedTimer t(timing, "voxelize");
    map.occupancy = voxelize(inputs, scene_grid_geometry(scene, opt.voxel), opt.threads);
  }
  {
    ScopedTimer t(timing, "walkable_map");
    WalkableOptions wo;
    wo.min_height = opt.min_height;
    wo.max_height = opt.max_height;
    wo.threads = opt.threads;
    map.walkable = build_walkable_map(inputs, map.occupancy, scene.file.floor, wo);
    map.inflated = inflate(map.walkable, opt.body_radius, opt.threads);
  }
  {
    ScopedTimer t(timing, "anchors");
    // Each interaction's finder faces objects without a back towards where the character
    // comes from: the start, or the previous interaction's object.
    const std::vector<PlannedTask> tasks = plan_interactions(scene.file);
    for (std::size_t i = 0; i < tasks.size(); ++i) {
      map.anchors.push_back(interaction_anchors(scene, tasks, i));
      map.clearance_from_others.push_back(
          clearance_from_others(map.walkable, scene.objects[static_cast<std::size_t>(tasks[i].object)].box));
    }
  }
  return map;
}

ScenePlan plan_scene(const Scene& scene, const PlanOptions& opt, TimingContext* timing) {
  return plan_on_map(scene, std::make_shared<const PlanningMap>(build_planning_map(scene, opt, timing)), opt, timing);
}

ScenePlan plan_on_map(const Scene& scene, std::shared_ptr<const PlanningMap> map, const PlanOptions& opt,
                      TimingContext* timing) {
  const std::string file = scene.file.path.string() + ": ";
  check_plannable(scene);
  ScenePlan plan;
  plan.map = std::move(map);
  const PlanningMap& m = *plan.map;
  plan.tasks = plan_interactions(scene.file);
  plan.seated_start = scene.file.start_on.has_value();
  if (m.anchors.size() != plan.tasks.size() || m.clearance_from_others.size() != plan.tasks.size())
    throw Error(file + "the planning map was built for another scene");
  for (std::size_t i = 0; i < plan.tasks.size(); ++i) {
    PlannedTask& t = plan.tasks[i];
    const int a = i < opt.task_anchors.size() ? opt.task_anchors[i] : opt.anchor_index;
    const auto& cands = m.anchors[i];
    if (a < 0 || a >= static_cast<int>(cands.size()))
      throw Error("anchor index " + std::to_string(a) + " is out of range: " +
                      (t.label == "target" ? std::string("the target") : t.label) + " has " +
                      std::to_string(cands.size()) + " anchor candidates",
                  ErrorKind::Plan);
    t.anchor = cands[static_cast<std::size_t>(a)];
    t.anchor_index = a;
  }

  ScopedTimer timer(timing, "plan");
  const GridGeometry2& g = m.walkable.geom;
  const GridView inflated = view_of(m.inflated.map);
  auto anchor2 = [](const PlannedTask& t) { return Eigen::Vector2d(t.anchor.position.x(), t.anchor.position.z()); };
  auto name_of = [&](const PlannedTask& t) {
    return scene.objects[static_cast<std::size_t>(t.object)].spec.name;
  };
  // "target object "sofa"" (one-target form) or "tasks[1] ("sofa")".
  auto describe = [&](const PlannedTask& t) {
    return t.label == "target" ? "target object \"" + name_of(t) + "\"" : t.label + " (\"" + name_of(t) + "\")";
  };

  Eigen::Vector2d start_pt = Eigen::Vector2d::Zero();
  Eigen::Vector2i start_c(0, 0);
  if (scene.file.start) {
    start_c = place_endpoint(scene, plan, opt, scene.file.start->position, "start", &start_pt, &plan.warnings);
    plan.start = scene.file.start->position;
  } else {
    plan.start = anchor2(plan.tasks.front());
  }
  Eigen::Vector2i end_c(0, 0);
  Eigen::Vector2d end_pt = Eigen::Vector2d::Zero();
  if (scene.file.end) {
    end_c = place_endpoint(scene, plan, opt, scene.file.end->position, "end", &end_pt, &plan.warnings);
    plan.end = scene.file.end->position;
    plan.has_end = true;
  }

  // Each interaction's approach: the first free cell in front of the anchor (straight ahead
  // first, then fanning out to ±90°). Sitting: straight ahead of the seat. Lying: the anchor
  // faces along the bed, so the approach is beside it, on the side towards where the
  // character comes from (the start or the previous interaction; the next one for a seated
  // start).
  std::vector<Eigen::Vector2i> approach_c(plan.tasks.size());
  for (std::size_t i = 0; i < plan.tasks.size(); ++i) {
    PlannedTask& t = plan.tasks[i];
    const Eigen::Vector2d a2 = anchor2(t);
    double base_deg = t.anchor.facing_deg;
    if (t.action == Action::Lie) {
      Eigen::Vector2d from = plan.start;
      if (i > 0)
        from = anchor2(plan.tasks[i - 1]);
      else if (plan.seated_start)
        from = i + 1 < plan.tasks.size() ? anchor2(plan.tasks[i + 1]) : plan.end;
      const Eigen::Vector2d to_from = from - a2;
      const Eigen::Vector2d left = facing_vector(base_deg - 90), right = facing_vector(base_deg + 90);
      base_deg += left.dot(to_from) > right.dot(to_from) ? -90 : 90;
    }
    // A ray ends at the first obstacle beyond the object's own footprint: the approach is
    // never found behind a wall (the final steps from it onto the object are not searched).
    // Of the rays (straight ahead first, then fanning out), the first whose final steps keep
    // kApproachClearance from every other object is taken, else the one that keeps the most:
    // the first free cell straight ahead of a chair with a crate 0.5 m in front of it lay
    // beyond the crate, and every sample sat down across it (office bench scene).
    const std::vector<float>& others = m.clearance_from_others[i];
    const double wanted = opt.body_radius + kApproachClearance;
    double best_clear = -1;
    for (int k = 0; k <= 12 && best_clear < wanted; ++k) {
      const double ang = (k % 2 ? 1 : -1) * 15.0 * ((k + 1) / 2);
      const Eigen::Vector2d dir = facing_vector(base_deg + ang);
      bool left_object = false;
      double clear = 1e30;
      for (double d = g.cell; d <= 2.0 + 1e-9; d += g.cell) {
        const Eigen::Vector2d p = a2 + d * dir;
        if (!g.contains(p)) break;
        Eigen::Vector2i c = g.cell_of(p);
        if (m.walkable.is_blocked(c.x(), c.y())) {
          if (left_object) break;
          continue;
        }
        left_object = true;
        clear = std::min(clear, static_cast<double>(others[g.index(c.x(), c.y())]));
        if (!m.inflated.map.is_blocked(c.x(), c.y())) {
          if (clear > best_clear) {
            best_clear = clear;
            approach_c[i] = c;
          }
          break;
        }
      }
    }
    if (best_clear < 0)
      throw Error(file + describe(t) + ": no free floor within 2 m in front of its anchor " + fmt_point(a2) +
                      " (is it against a wall or boxed in?)",
                  ErrorKind::Plan);
    t.approach = g.centre(approach_c[i].x(), approach_c[i].y());
  }

  const std::string radius = std::to_string(opt.body_radius).substr(0, 4);
  AStar astar;
  // Leg 1: start -> approach -> anchor of the first interaction.
  if (!plan.seated_start) {
    const PlannedTask& t = plan.tasks.front();
    plan.start_facing_deg = scene.file.start->facing_deg.value_or(direction_deg(start_pt, t.approach));
    AStarResult r = astar.search(inflated, start_c, approach_c.front());
    if (!r.found)
      throw Error(file + "no path from the start " + fmt_point(start_pt) + " to the approach of " + describe(t) + " " +
                      fmt_point(t.approach) + " for a body of radius " + radius + " m (" +
                      std::to_string(r.expanded) + " cells searched)",
                  ErrorKind::Plan);
    PlannedLeg leg = make_leg("approach", g, inflated, r, plan.start, anchor2(t));
    leg.task = 0;
    leg.milestones = resample_milestones(leg.path, plan.start_facing_deg, t.anchor.facing_deg, opt.milestones);
    plan.legs.push_back(std::move(leg));
  } else {
    plan.start_facing_deg = plan.tasks.front().anchor.facing_deg;
  }
  // Transitions: one A* from approach to approach, cut at half its length.
  for (std::size_t i = 0; i + 1 < plan.tasks.size(); ++i) {
    const PlannedTask &a = plan.tasks[i], &b = plan.tasks[i + 1];
    AStarResult r = astar.search(inflated, approach_c[i], approach_c[i + 1]);
    if (!r.found)
      throw Error(file + "no path from the approach of " + describe(a) + " " + fmt_point(a.approach) +
                      " to the approach of " + describe(b) + " " + fmt_point(b.approach) + " for a body of radius " +
                      radius + " m (" + std::to_string(r.expanded) + " cells searched)",
                  ErrorKind::Plan);
    const PlannedLeg whole = make_leg("transition", g, inflated, r, anchor2(a), anchor2(b));
    auto [first, second] = cut_path(whole.path, 0.5 * whole.length);
    const Eigen::Vector2d mid = first.back();
    // The facing at the cut: the direction of travel through it.
    const Eigen::Vector2d before = first.size() >= 2 ? first[first.size() - 2] : first.front();
    const Eigen::Vector2d after = second.size() >= 2 ? second[1] : second.back();
    const double mid_facing = direction_deg(before, after);
    PlannedLeg leave, approach;
    leave.name = "leave";
    leave.task = static_cast<int>(i);
    approach.name = "approach";
    approach.task = static_cast<int>(i + 1);
    // The A* cells go with the half of the path they are nearest to.
    for (const auto& c : whole.grid_path)
      ((c - mid).dot(after - before) <= 0 ? leave.grid_path : approach.grid_path).push_back(c);
    leave.path = first;
    approach.path = second;
    leave.length = path_length(first);
    approach.length = path_length(second);
    leave.expanded = r.expanded;
    leave.milestones = resample_milestones(leave.path, a.anchor.facing_deg, mid_facing, opt.milestones);
    approach.milestones = resample_milestones(approach.path, mid_facing, b.anchor.facing_deg, opt.milestones);
    plan.legs.push_back(std::move(leave));
    plan.legs.push_back(std::move(approach));
  }
  // Last: the last interaction -> its approach -> end.
  if (plan.has_end) {
    const std::size_t last = plan.tasks.size() - 1;
    const PlannedTask& t = plan.tasks[last];
    AStarResult r = astar.search(inflated, approach_c[last], end_c);
    if (!r.found)
      throw Error(file + "no path from the approach of " + describe(t) + " " + fmt_point(t.approach) + " to the end " +
                      fmt_point(end_pt) + " for a body of radius " + radius + " m",
                  ErrorKind::Plan);
    PlannedLeg leg = make_leg("leave", g, inflated, r, anchor2(t), plan.end);
    leg.task = static_cast<int>(last);
    const Eigen::Vector2d last_dir = leg.path.back() - leg.path[leg.path.size() - 2];
    const double end_facing = scene.file.end->facing_deg.value_or(
        facing_deg_of(last_dir.norm() > 1e-9 ? last_dir.normalized() : Eigen::Vector2d(0, 1)));
    leg.milestones = resample_milestones(leg.path, t.anchor.facing_deg, end_facing, opt.milestones);
    plan.legs.push_back(std::move(leg));
  }
  for (const auto& leg : plan.legs)
    if (leg.milestones.size() > 19)
      plan.warnings.push_back("leg \"" + leg.name + "\" has " + std::to_string(leg.milestones.size()) +
                              " milestones, more than the 19 the models were trained for");
  return plan;
}

}  // namespace waymark
