#pragma once
// Per-frame penetration of a body proxy into a scene (metrics.md). A SceneIndex is built
// once per scene: the occupancy grid decides most body points by a lookup (outside or
// inside voxels); points in voxels near a surface get the exact per-object test — Embree
// first-hit facing with three rays and a vote for closed, consistently oriented meshes,
// the nearest-face pseudo-normal sign (CGAL AABB tree) for open or broken ones.
#include <functional>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "collision/body.h"
#include "motion/representation.h"
#include "scene/features.h"
#include "scene/scene.h"
#include "scene/voxelize.h"

namespace waymark {

class EmbreeIndex;
class CgalIndex;

enum class InsideMethod { FirstHitRays, PseudoNormal };
// The inside test an object gets, from its mesh checks (the one rule for `check`, `generate`
// and `inspect`): closed, consistently and outward oriented meshes without self-intersections
// vote with Embree first-hit rays; anything else uses the sign of the nearest face's
// angle-weighted pseudo-normal.
InsideMethod inside_method(const MeshChecks& checks);
// Its name in report.json and `inspect --json` ("embree_first_hit_3_rays",
// "nearest_face_pseudo_normal"), and in words for people.
const char* inside_method_id(InsideMethod m);
const char* inside_method_words(InsideMethod m);

struct SceneIndex {
  struct Object {
    std::string name;
    const TriangleMesh* mesh = nullptr;
    Aabb3 box;
    InsideMethod method = InsideMethod::PseudoNormal;
    std::string why;  // the mesh check behind the method
  };
  std::vector<Object> objects;
  double floor = 0.0;  // the scene's floor height: contacts measure the distance to it
  VoxelGridGeometry grid;
  // Per voxel: -2 near a surface (exact test), -1 outside, k >= 0 inside object k.
  std::vector<std::int16_t> voxel;
  // Distance (m) from each voxel centre to the nearest voxel that is not plain outside: a
  // whole capsule or a contact joint farther than that from everything is skipped.
  DistanceField clearance;
  // Exact distance from each voxel centre to the nearest object surface, for voxels that
  // are inside or near an object (-1 elsewhere). The distance is 1-Lipschitz, so at a point
  // p it bounds the depth to within |p − centre|: most inside points need no exact query.
  std::vector<float> centre_distance;
  bool reused_scene_voxels = false;  // the grid came from the planning voxels (no voxelization)
  std::unique_ptr<EmbreeIndex> embree;
  std::unique_ptr<CgalIndex> cgal;

  SceneIndex();
  ~SceneIndex();
  SceneIndex(SceneIndex&&) noexcept;
  SceneIndex& operator=(SceneIndex&&) noexcept;

  // The object containing p, or -1 (the floor is not an object).
  int inside(const Eigen::Vector3d& p) const;
  // The exact test only (no grid): for tests and the benchmark's baselines.
  int inside_exact_tests(const Eigen::Vector3d& p) const;
  // The grid's verdict at p: -1 outside, k inside object k, -2 near a surface (exact test).
  int voxel_at(const Eigen::Vector3d& p) const;
  // The open objects' part of the exact test: the first open object containing p, or -1;
  // *needs_rays tells whether a closed object's box holds p (the Embree vote decides those).
  int inside_open_objects(const Eigen::Vector3d& p, bool* needs_rays) const;
  // Distance to the nearest object surface (m), or +inf without objects; objects whose box
  // is farther than `within` are skipped (their distance would be larger).
  double surface_distance(const Eigen::Vector3d& p, double within = std::numeric_limits<double>::infinity()) const;
};

// Builds the index over the scene's objects; the grid spans their boxes plus one voxel in x
// and z, on the planning lattice (scene_grid_geometry).
// Throws Error when the scene has no objects. `scene_voxels`, when given, is the scene's
// planning voxelization (planning/route.h: every object, solid ones filled): where it has
// the same voxel size and holds the index's grid (nothing below the floor or outside the
// planning bounds), the index crops its grid from it instead of voxelizing the scene again:
// the same lattice, so the same verdicts (a face lying exactly on a voxel plane may mark a
// neighbouring cell too in one of the two: both are conservative).
SceneIndex build_scene_index(const Scene& scene, double voxel = 0.05, int threads = 0,
                             const OccupancyGrid* scene_voxels = nullptr);

struct FramePenetration {
  double ratio = 0;                  // fraction of surface points inside any object
  std::vector<double> object_ratio;  // per object
  double max_depth_cm = 0;           // deepest inside point below its object's surface
  // Against the obstacles: every object but the task's target (PenetrationOptions::target).
  double obstacle_ratio = 0;
  double target_depth_cm = 0;  // deepest point inside the target, below the target's surface
  double volume_cm3 = 0;             // tetrahedra inside, weighted by inside corners + centroid
  std::array<double, kContacts> contacts{};
  double foot_slide_cm = 0;   // lower foot's horizontal move since the previous frame
  bool walking = false;       // walks by the motion's geometry (motion/metrics.h)
  double below_floor_cm = 0;  // how far the lowest joint is below the floor (0: not below)
  int action = -1;            // dominant action when known
};

struct PenetrationSummary {
  std::size_t frames = 0;
  double pct_frames_above_0 = 0, pct_frames_above_1 = 0, pct_frames_above_2 = 0, pct_frames_above_5 = 0;
  double mean_ratio = 0, max_ratio = 0, max_depth_cm = 0, max_volume_cm3 = 0;
  std::vector<double> object_pct_frames;  // per object: % frames with any point inside it
  // Feet below the floor, a figure of its own (never object penetration): % of frames whose
  // lowest joint is more than kFloorBand below the floor, and the deepest. (Real SAMP takes:
  // the toe joints dip up to 2.4 cm below y = 0 in most frames.)
  double pct_frames_below_floor = 0, max_below_floor_cm = 0;
  // Obstacle-penetrating frames (obstacle_ratio > 0) and target penetration beyond contact
  // (target_depth_cm > kTargetContactCm), % of frames (metrics.md).
  double pct_frames_obstacle = 0, pct_frames_target_beyond_contact = 0, max_target_depth_cm = 0;
  // Foot sliding (metrics.md): mean foot_slide_cm over the walking frames, and how many.
  double foot_sliding_cm = 0;
  std::size_t walking_frames = 0;
};

// The floor is not an obstacle: body points below the floor height, and points inside scene
// geometry whose top above them is within kFloorBand of the floor (a room's floor slab, a
// rug, a threshold), are not penetration. Feet below the floor are reported on their own.
constexpr double kFloorBand = 0.02;
// A body inside its seat or bed by up to this much is contact (cushions give, the proxy's
// capsules are round): target penetration counts beyond it (metrics.md).
constexpr double kTargetContactCm = 3.0;

struct PenetrationReport {
  std::vector<FramePenetration> frames;
  PenetrationSummary summary;
};

struct PenetrationOptions {
  bool depth = true, volume = true, contacts = true;  // ratios are always computed
  int threads = 0;
  // The task's target (index into SceneIndex::objects), or -1: every object is an obstacle.
  int target = -1;
  // Per frame instead (a chain of interactions: each frame's task's target); when not empty
  // it has one entry per frame and `target` is not used.
  std::vector<int> frame_target;
  // Called now and then (about every 1000 frames) with frames done and the total; may be
  // empty. Called from a worker thread, never concurrently.
  std::function<void(std::size_t, std::size_t)> progress;
};

// Checks every frame of a clip (30 fps or not: time_s uses clip.fps). `actions` may be empty.
PenetrationReport check_penetration(const SceneIndex& index, const MotionClip& clip, const BodyProxy& body,
                                    const std::vector<ActionWeights>& actions, const PenetrationOptions& options);
inline PenetrationReport check_penetration(const SceneIndex& index, const MotionClip& clip, const BodyProxy& body,
                                           const std::vector<ActionWeights>& actions = {}, int threads = 0,
                                           int target = -1) {
  PenetrationOptions o;
  o.threads = threads;
  o.target = target;
  return check_penetration(index, clip, body, actions, o);
}

}  // namespace waymark
