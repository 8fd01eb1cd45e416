#pragma once
// The stages of the hierarchy (the paper's Sec. 3; reference-implementation.md, "Order and
// lengths"), one file each, every stage a free function over the plain structs below.
// generate_motions (pipeline/generate.cpp) calls them in this order:
//   legs.cpp                  the legs of each sample from its plan (approach, leave)
//   goal_pose.cpp             1 goal pose: GPT codes → part VQ-VAE, at the anchor
//   milestone_points.cpp      2 milestone points: DDIM with the A* guide injected (eq. 3);
//                               K from the guide, or from the length head unguided
//   trajectory_completion.cpp 3 trajectory completion: every milestone pair, one batch
//   milestone_poses.cpp       4 milestone poses, the leg's end poses inpainted
//   motion_infilling.cpp      5 motion infilling: 91-frame windows, blended
//   assembly.cpp              a sample's legs → one skeleton clip
// sampling.cpp holds what the diffusion stages share. Every stage batches all legs of all
// samples; noise is keyed by (seed, sample, stage, item) so a sample's result does not
// depend on what else is in its batch.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "core/smoothing.h"
#include "diffusion/model.h"
#include "diffusion/schedule.h"
#include "diffusion/vq.h"
#include "motion/representation.h"
#include "pipeline/generate.h"
#include "planning/milestones.h"
#include "scene/features.h"
#include "scene/scene.h"

namespace waymark {

// ---- what the stages share -----------------------------------------------------------------

// The scene as the networks see it: the cylinder sensor env over the scene's occupancy and
// the object grid I over an interaction object's distance field (each leg's own: the object
// it approaches or leaves), both in a root's floor frame (heights above the scene's floor,
// so a raised scene looks the same to the models).
struct SceneFeatures {
  const OccupancyGrid* occupancy = nullptr;
  const InflatedMap* inflated = nullptr;  // the planner's map (push out of obstacles)
  struct Target {
    const TriangleMesh* mesh = nullptr;
    DistanceField field;
  };
  std::map<int, Target> targets;  // by object index: every object of an interaction
  double floor = 0.0;

  Vec env(const Root& r) const;
  Vec grid(const Root& r, int object) const;
};
SceneFeatures scene_features(const Scene& scene, const OccupancyGrid& occupancy, int threads);
// A stage model's `__metadata__.waymark_root_smoothing` (0 when absent); a malformed value is
// an error that names `src`.
double root_smoothing_of(const StageNetwork& net, const std::string& src);

struct StageContext {
  const GenerateOptions& options;
  const SceneFeatures& features;
  TimingContext* timing = nullptr;
  // The trajectory's roots smoothed by a Gaussian of this many frames more (0: none), as the
  // motion-infilling model's training roots were (its `waymark_root_smoothing`,
  // DatasetBuildOptions::root_smoothing; root_smoothing_of).
  double root_smoothing = 0;
  void say(const std::string& line) const {
    if (options.progress) options.progress(line);
  }
};

// One leg of one sample (approach: start → anchor, or leave: anchor → end), filled stage by
// stage. Poses θ (264) and states (122) are in the layouts of motion/representation.h.
struct Leg {
  int sample = 0, index = 0;  // index of the leg within its sample
  int phase = 0;              // 0 approach, 1 leave (transform_style)
  int action = kSit;          // kSit or kLie
  int task = 0;               // the interaction it approaches or leaves (ScenePlan::tasks)
  int object = -1;            // that interaction's object (its I grid)
  // A join between interactions (formats.md, "Chains"): a leave leg that ends at the
  // transition's midpoint, where the next approach leg (`prev` = this leg's index in the
  // legs vector) begins. The join's pose is generated (not a fixed standing pose): the leave
  // leg's last milestone pose, which the next leg's first one takes.
  bool ends_in_join = false;
  int prev = -1;
  std::string name;
  Root start, goal;
  Vec start_pose, goal_pose;
  std::vector<GuideMilestone> guide;  // the planner's milestones (A* path), K of them
  std::vector<Eigen::Vector2d> path;  // the planner's smoothed path (world x, z)
  Eigen::Vector2d anchor = Eigen::Vector2d::Zero();  // the interaction's anchor (x, z)
  double near_anchor = 0;  // roots this close to the anchor take the final steps onto the object
  int K = 0;                          // milestones, ends included
  int hold = 0;                       // leave legs: milestones after the first still at the anchor
  Vec grid_start;                     // I in the start frame
  // I at each infilling window's first milestone (K − 1 of them) where the caller has it
  // (bench/infill_real: a features file's grids); empty: from the scene (SceneFeatures::grid).
  // The trajectory stage reads the same grid for its segment k (I at the segment's first
  // milestone).
  std::vector<Vec> window_grids;
  // env at each milestone (K of them) where the caller has it (bench/infill_real: a features
  // file's), for the trajectory stage's conditions; empty: from the scene (SceneFeatures::env).
  std::vector<Vec> milestone_env;
  // 2. milestone points
  std::vector<Root> milestones;
  std::vector<Vec> milestone_states;
  // 3. trajectory: 60 (K − 1) + 1 frames
  std::vector<Root> roots;
  std::vector<ActionWeights> actions;
  std::vector<std::array<double, kContacts>> contacts;
  std::vector<Vec> states, env;
  // 4. milestone poses (K) and 5. every frame's pose
  std::vector<Vec> milestone_poses, poses;
};

// Every stage works at the data's frame rate (representation.md: 30 fps).
constexpr double kFps = 30.0;

// Stage numbers of the noise streams (one stream per sample, stage and item).
enum StageStream : int {
  kGoalPoseStream = 0,
  kMilestonePointStream = 1,
  kTrajectoryStream = 2,
  kMilestonePoseStream = 3,
  kInfillingStream = 4,
  kGuidePathStream = 5,  // a sample's guide path wander (GenerateOptions::path_jitter)
  kAnchorStream = 7,  // which anchor candidate a sample takes
};
// Items per leg in a stream: room for the ≤ 18 segments or windows of a leg.
constexpr int kItemsPerLeg = 32;
// The length-head draw of leg i uses item kLengthDrawItem + i (apart from its DDIM noise).
constexpr int kLengthDrawItem = 100;
std::uint64_t stream_id(int sample, int stage, int item);

// DDIM through one stage network (its own training schedule) with self-conditioning on the
// previous x̂₀; `hook` edits x̂₀ (guidance, inpainting) before it is fed back. `eta`: the
// stage's DDIM η (GenerateOptions::eta for the path stages, pose_eta for the pose stages);
// `spacing` that of its timesteps (ddim_timesteps).
RowMatrix sample_stage(const StageNetwork& net, const EncodedConditions& enc, int batch, int tokens,
                       const std::vector<std::uint8_t>* pad, const std::vector<std::uint64_t>& ids,
                       const GenerateOptions& o, const X0Hook& hook, double eta, int steps, double spacing = 1.0);

// A pose stage's run (milestone poses, infilling): DDIM with the rows of `mask` inpainted
// with `fixed` (raw values; x̂₀ replaced there at every step), `steps` DDIM steps at timestep
// `spacing`; returns the raw x̂₀.
RowMatrix sample_inpainted(const StageNetwork& net, const Conditions& c, int batch, int tokens,
                           const std::vector<std::uint8_t>* pad, const std::vector<std::uint64_t>& ids,
                           const RowMatrix& fixed, const RowMatrix& mask, const GenerateOptions& o, int steps,
                           double spacing = 1.0);

// Condition rows: one row per vector, as float.
RowMatrix rows_of(const std::vector<Vec>& v, int dim);
Vec concat(const Vec& a, const Vec& b);
// Action weights clamped to [0, 1] and normalized to sum 1 (walk when all are zero).
ActionWeights normalized_actions(const Vec& w);

// Seams between the 60-frame pieces of the stages are smoothed by a Gaussian over frames:
// σ = 2.6 frames, cut at ±7 frames (2.7 σ), which keeps motion above ~2 Hz (steps) intact.
constexpr double kSmoothingSigma = 2.6;
constexpr int kSmoothingRadius = 7;
// Gaussian smoothing along a sequence at the stages' seam width (core/smoothing.h).
template <class T, class Get, class Set>
void gaussian_smooth(std::size_t n, const Get& get, const Set& set) {
  gaussian_smooth<T>(n, get, set, kSmoothingSigma, kSmoothingRadius);
}

// ---- the stages --------------------------------------------------------------------------

// The anchor candidate of every sample and one plan per candidate used: sample 0 takes the
// best anchor, the others draw among the best kAnchorCandidates (a candidate that cannot
// be reached falls back to the best).
constexpr int kAnchorCandidates = 4;
// With several interactions each draws its candidate (stream item = its index in the plan).
struct SamplePlans {
  std::vector<ScenePlan> plans;                  // plans[0] is the best anchors'
  std::vector<std::vector<int>> sample_anchors;  // per sample: the candidate of each interaction
  std::vector<std::size_t> sample_plan;          // per sample: index into plans
};
SamplePlans plan_samples(const Scene& scene, const GenerateOptions& o, TimingContext* timing);

// The interaction poses of one sample: θ at each interaction of its plan (ScenePlan::tasks).
using InteractionPoses = std::vector<Vec>;

// The legs of every sample in order, with their guides (at most kMaxMilestones; a leave leg
// starts with its interaction's hold: hold_s / 2 s milestones at the anchor), roots and end
// poses. A seated start's pose is `poses[s][0]` unless `start_pose` is given.
// Samples after the first take a guide path that wanders from the plan's (wander_path).
std::vector<Leg> make_legs(const SamplePlans& plans, const std::vector<InteractionPoses>& poses,
                           const std::optional<Vec>& start_pose, const Vec& standing_pose, const GenerateOptions& o);
// A path that wanders sideways from `path` (world x, z) by amplitude · sin²(π u) · (1 + ½ b
// (2u − 1)) metres at arc fraction u, amplitude and b drawn from N(0, jitter²) and N(0, 1) by
// (seed, stream); each point moves only as far as the inflated map is free along its normal
// (less kWanderMargin), and a point's shortfall from the bump tapers off to its neighbours at
// ½ m per metre; in free space the bump is whole. A bump held back to under half its peak
// takes a detour instead, when there is one: an A* route round the far side of the obstacle
// that holds it back (legs.cpp, detour_path). The ends stay. Paths shorter than 1 m, or whose
// wandered points lose sight of each other on the inflated map, come back as they were.
// make_legs gives a guide path over 1.15 × the plan's length more milestones, as far apart
// as the plan's.
constexpr double kWanderMargin = 0.05;
std::vector<Eigen::Vector2d> wander_path(const std::vector<Eigen::Vector2d>& path, const InflatedMap& map, double jitter,
                                         std::uint64_t seed, std::uint64_t stream);
// Milestones held at the anchor for hold_s seconds (2 s per milestone, rounded).
int hold_milestones(double hold_s);

// The root of an interaction: the anchor on the floor, facing the anchor's way.
Root goal_root(const PlannedTask& task);
// 1. The interaction pose θ of every interaction of every sample at its anchor (feet lifted
// to at least kMinFootHeight). Noise: item i of the sample's goal-pose stream for the plan's
// interaction i.
constexpr double kMinFootHeight = 0.02;
std::vector<InteractionPoses> sample_goal_poses(const PartVqVae& vq, const StageNetwork& gpt,
                                                const SamplePlans& plans, const StageContext& ctx);

// 2. Milestone points of every leg: fills milestones and milestone_states (K of each; the
// ends are the leg's start and goal). Guided: K from the guide and eq. 3 injection of the
// guide's x, z while t ≥ t_stop; unguided: K drawn from the length head.
void sample_milestone_points(const StageNetwork& net, std::vector<Leg>& legs, const StageContext& ctx);

// 3. Trajectory completion: the 61 frames between each milestone pair (roots, actions,
// contacts), seams averaged and smoothed, the ends pinned to the leg's start and goal; then
// states and env per frame.
void complete_trajectories(const StageNetwork& net, std::vector<Leg>& legs, const StageContext& ctx);

// 4. Milestone poses: θ at every milestone, the first and last inpainted with the leg's
// start and goal poses.
void sample_milestone_poses(const StageNetwork& net, std::vector<Leg>& legs, const StageContext& ctx);

// 5. Motion infilling: θ at every frame from 91-frame windows around each milestone pair
// (the two milestone poses inpainted), overlaps blended, the ends eased into the end poses.
void infill_motion(const StageNetwork& net, std::vector<Leg>& legs, const StageContext& ctx);

// A sample's legs (in order) → its skeleton clip, roots, actions, contacts and leg spans;
// the poses' heights (above the floor) are placed on the scene's floor height; the joints'
// rotations fitted to their positions as `fit_rotations` says (clip_from_joints).
GeneratedSample assemble_sample(const std::vector<Leg>& legs, int sample, double floor, RotationFit fit_rotations);

}  // namespace waymark
