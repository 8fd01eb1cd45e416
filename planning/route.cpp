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

PlanningMap build_planning_map(const Scene& scene, const PlanOptions& opt, TimingContext* timing) {
  const std::string file = scene.file.path.string() + ": ";
  if (!scene.file.start) throw Error(file + "\"start\" is required for planning");
  if (!scene.target()) throw Error(file + "no object has \"target\": true (planning needs one)", ErrorKind::Input);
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
    map.anchors = target_anchors(scene);
  }
  return map;
}

ScenePlan plan_scene(const Scene& scene, const PlanOptions& opt, TimingContext* timing) {
  return plan_on_map(scene, std::make_shared<const PlanningMap>(build_planning_map(scene, opt, timing)), opt, timing);
}

ScenePlan plan_on_map(const Scene& scene, std::shared_ptr<const PlanningMap> map, const PlanOptions& opt,
                      TimingContext* timing) {
  const std::string file = scene.file.path.string() + ": ";
  if (!scene.file.start) throw Error(file + "\"start\" is required for planning");
  if (!scene.target()) throw Error(file + "no object has \"target\": true (planning needs one)", ErrorKind::Input);
  ScenePlan plan;
  plan.map = std::move(map);
  const PlanningMap& m = *plan.map;
  if (opt.anchor_index < 0 || opt.anchor_index >= static_cast<int>(m.anchors.size()))
    throw Error("anchor index " + std::to_string(opt.anchor_index) + " is out of range: the target has " +
                    std::to_string(m.anchors.size()) + " anchor candidates",
                ErrorKind::Plan);
  plan.anchor = m.anchors[static_cast<std::size_t>(opt.anchor_index)];

  ScopedTimer t(timing, "plan");
  const GridGeometry2& g = m.walkable.geom;
  const GridView inflated = view_of(m.inflated.map);
  Eigen::Vector2d start_pt;
  Eigen::Vector2i start_c =
      place_endpoint(scene, plan, opt, scene.file.start->position, "start", &start_pt, &plan.warnings);
  plan.start = scene.file.start->position;
  Eigen::Vector2i end_c(0, 0);
  Eigen::Vector2d end_pt = Eigen::Vector2d::Zero();
  if (scene.file.end) {
    end_c = place_endpoint(scene, plan, opt, scene.file.end->position, "end", &end_pt, &plan.warnings);
    plan.end = scene.file.end->position;
    plan.has_end = true;
  }

  // The approach: the first free cell in front of the anchor (straight ahead first, then
  // fanning out to ±90°).
  const Eigen::Vector2d anchor2(plan.anchor.position.x(), plan.anchor.position.z());
  const std::string target_name = scene.target()->spec.name;
  bool found = false;
  Eigen::Vector2i approach_c(0, 0);
  // Sitting: straight ahead of the seat. Lying: the anchor faces along the bed, so the
  // approach is beside it, on the side towards the start.
  double base_deg = plan.anchor.facing_deg;
  if (scene.target()->spec.action == Action::Lie) {
    const Eigen::Vector2d to_start = scene.file.start->position - anchor2;
    const Eigen::Vector2d left = facing_vector(base_deg - 90), right = facing_vector(base_deg + 90);
    base_deg += left.dot(to_start) > right.dot(to_start) ? -90 : 90;
  }
  for (int k = 0; k <= 12 && !found; ++k) {
    const double ang = (k % 2 ? 1 : -1) * 15.0 * ((k + 1) / 2);
    const Eigen::Vector2d dir = facing_vector(base_deg + ang);
    for (double d = g.cell; d <= 2.0 + 1e-9 && !found; d += g.cell) {
      const Eigen::Vector2d p = anchor2 + d * dir;
      if (!g.contains(p)) break;
      Eigen::Vector2i c = g.cell_of(p);
      if (!m.inflated.map.is_blocked(c.x(), c.y())) {
        approach_c = c;
        found = true;
      }
    }
  }
  if (!found)
    throw Error(file + "target object \"" + target_name + "\": no free floor within 2 m in front of its anchor " +
                    fmt_point(anchor2) + " (is it against a wall or boxed in?)",
                ErrorKind::Plan);
  plan.approach = g.centre(approach_c.x(), approach_c.y());

  const double start_facing = scene.file.start->facing_deg.value_or(facing_deg_of(
      (plan.approach - start_pt).norm() > 1e-9 ? (plan.approach - start_pt).normalized() : Eigen::Vector2d(0, 1)));
  plan.start_facing_deg = start_facing;
  AStar astar;

  // Leg 1: start -> approach -> anchor.
  {
    AStarResult r = astar.search(inflated, start_c, approach_c);
    if (!r.found)
      throw Error(file + "no path from the start " + fmt_point(start_pt) + " to the approach of \"" + target_name +
                      "\" " + fmt_point(plan.approach) + " for a body of radius " +
                      std::to_string(opt.body_radius).substr(0, 4) + " m (" + std::to_string(r.expanded) +
                      " cells searched)",
                  ErrorKind::Plan);
    PlannedLeg leg = make_leg("approach", g, inflated, r, plan.start, anchor2);
    leg.milestones = resample_milestones(leg.path, start_facing, plan.anchor.facing_deg, opt.milestones);
    plan.legs.push_back(std::move(leg));
  }
  // Leg 2: anchor -> approach -> end.
  if (plan.has_end) {
    AStarResult r = astar.search(inflated, approach_c, end_c);
    if (!r.found)
      throw Error(file + "no path from the approach of \"" + target_name + "\" " + fmt_point(plan.approach) +
                      " to the end " + fmt_point(end_pt) + " for a body of radius " +
                      std::to_string(opt.body_radius).substr(0, 4) + " m",
                  ErrorKind::Plan);
    PlannedLeg leg = make_leg("leave", g, inflated, r, anchor2, plan.end);
    const Eigen::Vector2d last_dir = leg.path.back() - leg.path[leg.path.size() - 2];
    const double end_facing = scene.file.end->facing_deg.value_or(
        facing_deg_of(last_dir.norm() > 1e-9 ? last_dir.normalized() : Eigen::Vector2d(0, 1)));
    leg.milestones = resample_milestones(leg.path, plan.anchor.facing_deg, end_facing, opt.milestones);
    plan.legs.push_back(std::move(leg));
  }
  for (const auto& leg : plan.legs)
    if (leg.milestones.size() > 19)
      plan.warnings.push_back("leg \"" + leg.name + "\" has " + std::to_string(leg.milestones.size()) +
                              " milestones, more than the 19 the models were trained for");
  return plan;
}

}  // namespace waymark
