#pragma once
// The scene planner: voxelize, build and inflate the walkable map, pick the target's anchor
// and its approach (the first free cell in front of the anchor), then A* start → approach
// and approach → end, string-pull both on the inflated map and resample them into guide
// milestones. Leg 1 ends at the anchor (the final steps from the approach to the seat);
// leg 2 starts there. Impossible tasks (start/end outside the bounds or inside an obstacle,
// no approach, no path, no anchor) throw Error(Plan) with a message naming what failed.
#include <memory>
#include <string>
#include <vector>

#include "core/timing.h"
#include "planning/milestones.h"
#include "scene/anchors.h"
#include "scene/scene.h"
#include "scene/voxelize.h"
#include "scene/walkable_map.h"

namespace waymark {

struct PlanOptions {
  double voxel = 0.05;        // 3D voxel and 2D cell size (m)
  double body_radius = 0.25;  // inflation (m)
  double min_height = 0.2;    // walkable band above the floor (m)
  double max_height = 1.9;
  int anchor_index = 0;   // which anchor candidate to approach
  double max_snap = 0.5;  // a start/end within the inflation is moved to free space up to this far
  MilestoneOptions milestones;
  int threads = 0;
};

struct PlannedLeg {
  std::string name;                        // "approach" or "leave"
  std::vector<Eigen::Vector2d> grid_path;  // A* cell centres (world x, z)
  std::vector<Eigen::Vector2d> path;       // smoothed, with the anchor end attached (world x, z)
  std::vector<GuideMilestone> milestones;
  double length = 0;  // of `path`, metres
  std::size_t expanded = 0;
};

// The expensive part of planning, built once per scene and options and shared by the plans
// toward every anchor candidate: the occupancy grid, the walkable map and its inflation by
// the body radius, and the target's anchor candidates.
struct PlanningMap {
  OccupancyGrid occupancy;
  WalkableMap walkable;
  InflatedMap inflated;
  std::vector<Anchor> anchors;  // every candidate, best first
};
PlanningMap build_planning_map(const Scene& scene, const PlanOptions& options = {}, TimingContext* timing = nullptr);

struct ScenePlan {
  std::shared_ptr<const PlanningMap> map;  // shared by the plans of one scene
  Anchor anchor;                           // the chosen candidate
  Eigen::Vector2d approach = Eigen::Vector2d::Zero();
  Eigen::Vector2d start = Eigen::Vector2d::Zero(), end = Eigen::Vector2d::Zero();
  bool has_end = false;
  double start_facing_deg = 0;
  std::vector<PlannedLeg> legs;
  std::vector<std::string> warnings;
};

// The route toward options.anchor_index over a built map (A*, string pulling, milestones).
ScenePlan plan_on_map(const Scene& scene, std::shared_ptr<const PlanningMap> map, const PlanOptions& options = {},
                      TimingContext* timing = nullptr);
// build_planning_map, then plan_on_map.
ScenePlan plan_scene(const Scene& scene, const PlanOptions& options = {}, TimingContext* timing = nullptr);

}  // namespace waymark
