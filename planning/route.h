#pragma once
// The scene planner: voxelize, build and inflate the walkable map, pick each interaction's
// anchor and its approach (a free cell in front of the anchor, clear of other objects), then A* between
// them, string-pull on the inflated map and resample into guide milestones. The legs of a
// plan, in order (formats.md, "Chains of interactions"):
//   start → task 1          "approach" (none when the motion starts seated: `start.on`)
//   task i → task i+1       one A* from approach to approach, cut at half its length into a
//                           "leave" leg (task i → the midpoint) and an "approach" leg (the
//                           midpoint → task i+1), so a transition never walks back and forth
//   last task → end         "leave" (none without an end: the motion ends in the last task)
// A seated start is the plan's first interaction (tasks[0] of the plan, scene task −1).
// Approach legs end at their anchor (the final steps from the approach point onto the
// object); leave legs start there. Impossible tasks (start/end outside the bounds or inside
// an obstacle, no approach, no path, no anchor) throw Error(Plan) naming what failed.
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

// Each interaction's approach is the first free cell along one of the rays fanning out from
// its anchor (straight ahead first, then ±15°, ±30° … ±90°): the first ray whose final steps
// (from the object's edge to that cell) stay body_radius + kApproachClearance metres from
// every other object, else the ray that stays farthest from them.
constexpr double kApproachClearance = 0.15;

struct PlanOptions {
  double voxel = 0.05;        // 3D voxel and 2D cell size (m)
  double body_radius = 0.25;  // inflation (m)
  double min_height = 0.2;    // walkable band above the floor (m)
  double max_height = 1.9;
  int anchor_index = 0;           // which anchor candidate of every interaction to take
  std::vector<int> task_anchors;  // per interaction of the plan (seated start first): overrides anchor_index
  double max_snap = 0.5;  // a start/end within the inflation is moved to free space up to this far
  MilestoneOptions milestones;
  int threads = 0;
};

struct PlannedLeg {
  std::string name;                        // "approach" or "leave"
  int task = 0;                            // the interaction it approaches or leaves (ScenePlan::tasks)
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
  // Per interaction of the plan (the seated start first, then the scene's tasks): every
  // anchor candidate, best first.
  std::vector<std::vector<Anchor>> anchors;
  // Per interaction: metres from each walkable cell to the nearest blocked cell of any other
  // object (the approach rule, kApproachClearance).
  std::vector<std::vector<float>> clearance_from_others;
};

// One interaction of a plan: a task of the scene, or the seated start.
struct PlannedTask {
  int task = 0;  // index into SceneFile::tasks; −1 for the seated start (`start.on`)
  int object = -1;
  Action action = Action::Sit;
  double hold_s = 0;
  std::string label;  // "tasks[1]", "start.on" or "target", for messages
  Anchor anchor;      // the chosen candidate
  int anchor_index = 0;
  Eigen::Vector2d approach = Eigen::Vector2d::Zero();  // a free cell in front of the anchor (kApproachClearance)
};

// The interactions of a scene in plan order (the seated start first), without anchors.
std::vector<PlannedTask> plan_interactions(const SceneFile& file);
// The anchor candidates of interaction i of `tasks` (plan_interactions), best first; where
// the object has no back the finder faces where the character comes from (the start or
// the previous interaction's object). Throws Error(Plan) naming the task when there is none.
std::vector<Anchor> interaction_anchors(const Scene& scene, const std::vector<PlannedTask>& tasks, std::size_t i);
PlanningMap build_planning_map(const Scene& scene, const PlanOptions& options = {}, TimingContext* timing = nullptr);

struct ScenePlan {
  std::shared_ptr<const PlanningMap> map;  // shared by the plans of one scene
  std::vector<PlannedTask> tasks;          // in order; tasks[0] is the seated start if there is one
  bool seated_start = false;
  // The start: the floor position (or, seated, the start anchor's floor point) and facing.
  Eigen::Vector2d start = Eigen::Vector2d::Zero(), end = Eigen::Vector2d::Zero();
  bool has_end = false;
  double start_facing_deg = 0;
  std::vector<PlannedLeg> legs;
  std::vector<std::string> warnings;

  const PlannedTask& first_task() const { return tasks.front(); }
};

// The route through the anchor candidates of options (anchor_index, task_anchors) over a
// built map (A*, string pulling, milestones).
ScenePlan plan_on_map(const Scene& scene, std::shared_ptr<const PlanningMap> map, const PlanOptions& options = {},
                      TimingContext* timing = nullptr);
// build_planning_map, then plan_on_map.
ScenePlan plan_scene(const Scene& scene, const PlanOptions& options = {}, TimingContext* timing = nullptr);

}  // namespace waymark
