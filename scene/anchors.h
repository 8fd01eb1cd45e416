#pragma once
// Interaction anchors: where the pelvis goes when sitting or lying on the target object.
// Either the scene file's `anchor`, or a geometric finder on the target's world mesh:
//   1. a 2 cm height field of the mesh's top surface (x–z);
//   2. near-horizontal regions at a plausible height above the floor (sit 0.2–0.8 m,
//      preferring 0.35–0.75; lie 0.25–0.9 m and at least 1.4 m long);
//   3. each region eroded by the body's footprint (sit 0.12 m, lie 0.2 m): the remaining
//      cells are places a pelvis fits;
//   4. facing away from the tall part next to the region (the back); objects with no back
//      face towards `approach_hint` (usually the start);
//   5. large regions give several candidates (every 0.55 m along a sofa; both head
//      directions when lying), so samples can differ.
// The pelvis target is `pelvis_offset` above the surface (SAMP: seated pelvis 4–19 cm
// above the seat).
#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "scene/mesh.h"
#include "scene/scene_file.h"

namespace waymark {

struct Scene;

struct Anchor {
  Eigen::Vector3d position;   // pelvis target, world
  double facing_deg = 0;      // 0 faces +z
  double surface_height = 0;  // height of the supporting surface above the floor
  double score = 0;           // higher is better; candidates are sorted by it
  std::string source;         // "scene file" or "finder"
};

struct AnchorFinderOptions {
  double cell = 0.02;
  double pelvis_offset_sit = 0.10;
  double pelvis_offset_lie = 0.08;
  double candidate_spacing = 0.55;
};

// Candidates, best first; empty when the mesh has no usable surface (see `why`).
std::vector<Anchor> find_anchors(const TriangleMesh& world_mesh, Action action, double floor,
                                 const std::optional<Eigen::Vector2d>& approach_hint,
                                 const AnchorFinderOptions& options = {}, std::string* why = nullptr);

// A task's anchors (its object, its action): the task's `anchor` if it has one, else the
// finder's, facing towards `approach_hint` where the object has no back. Throws Error(Plan)
// naming the object, after the prefix `what` (e.g. "tasks[1]: "), when there is no usable
// anchor.
std::vector<Anchor> task_anchors(const Scene& scene, const TaskSpec& task, const std::string& what,
                                 const std::optional<Eigen::Vector2d>& approach_hint,
                                 const AnchorFinderOptions& options = {});

// The first task's anchors (the one-target form: the target object's), facing towards the
// start. Throws Error(Plan) when there is no task or no usable anchor.
std::vector<Anchor> target_anchors(const Scene& scene, const AnchorFinderOptions& options = {});

}  // namespace waymark
