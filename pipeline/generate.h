#pragma once
// The hierarchy of `waymark generate` (reference-implementation.md, "Order and lengths"):
// goal pose (GPT codes -> part VQ-VAE) at the anchor -> milestone points by DDIM with the
// A* guide injected (eq. 3) and K from the path, or from the length head without guidance
// -> trajectory completion for every milestone pair (one batch) -> milestone poses ->
// motion infilling in 91-frame windows, blended -> a 30 fps clip per sample. Samples are
// batched through every stage; noise is keyed by (seed, sample, stage), so a sample gets the
// same noise whatever else is in its batch, and the output is bit-identical for any thread
// count. (Across different --samples counts a sample agrees only up to float rounding: its
// rows fall into different fixed-size matrix-product blocks; measured: roots equal to 1e-4 m.)
#include <algorithm>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "core/timing.h"
#include "diffusion/model.h"
#include "diffusion/vq.h"
#include "motion/foot_contact.h"
#include "motion/representation.h"
#include "motion/skeleton.h"
#include "planning/route.h"
#include "scene/scene.h"

namespace waymark {

// The six model files of `models/` (goal_pose_vq, goal_pose_gpt, milestone_points,
// trajectory, milestone_poses, infilling), checked against motion/stage_layout.h.
struct ModelSet {
  PartVqVae vq;
  StageNetwork gpt, points, trajectory, poses, infilling;
  std::vector<std::pair<std::string, std::string>> files;  // (name, FNV-1a hash)
  // The infilling model's training roots' smoothing (root_smoothing_of): the trajectory is
  // smoothed as much before infilling reads it.
  double root_smoothing = 0;
  static ModelSet load(const std::filesystem::path& dir);
};

struct GenerateOptions {
  int samples = 1;
  // DDIM steps per diffusion stage. 20 gave FD about 1.5 points lower than 10 on the quality
  // benchmark (docs/benchmark/history.md, 2026-12-18, fifth session) at about twice the time:
  // 2.1 s per 720 frames on a 2-core AMD EPYC, over the 1.5 s goal, so 10 stays the default.
  int steps = 10;
  // DDIM steps of the motion-infilling stage alone (0: `steps`). The infilling stage makes the
  // body (all but the path), and is most of the time (683 of 1,281 ms for 1,081 frames).
  int infill_steps = 0;
  int infill_steps_or_default() const { return infill_steps > 0 ? infill_steps : steps; }
  // DDIM η of the path stages (milestone points, trajectory), as the paper's code: 1. With ε̂
  // from the network's x̂₀ (below), 0 lowered FD (held out 49.1 → 48.1 at s = 0.5) and foot
  // sliding (0.219 → 0.166) but raised the cluttered obstacle frames (2.29 → 2.86 %; 3.01 %
  // against 5.94 % unguided with today's models, over the half-of-unguided goal), so `--eta 0`
  // is a quality setting, not the default (docs/benchmark/history.md, 2026-12-19).
  double eta = 1.0;
  // DDIM η of the pose stages (milestone poses, infilling): 0 there changed nothing measurable
  // (held-out FD 49.5 → 49.6), so they keep 1.
  double pose_eta = 1.0;
  // DDIM's ε̂ from the network's own x̂₀, so guidance and inpainting move the next x_t in full
  // (DdimOptions::eps_from_prediction). False (`--reference-ddim`): from the guided x̂₀, as the
  // paper's code.
  bool eps_from_prediction = true;
  bool guided = true;
  double guidance = 0.5;  // s of eq. 3 (1 = off)
  // Guidance applies while t >= t_stop. The paper's code: 100 of T = 1000 with 250 DDIM steps.
  // With 10 steps (999, 888, …, 111, 0) 50 and 100 are the same: all but the last step. With
  // 20 (999, 946, …, 105, 52, 0) 100 left the last two unguided and raised the cluttered
  // obstacle frames 2.2 → 4.0 %; 50 guides all but the last.
  int t_stop = 50;
  // Beyond the paper (docs/design-notes.md, "Trajectories that keep to free space"): the
  // planned path also guides trajectory completion (each frame's root pulled toward the path
  // through its two milestones, eq. 3's blend, while t >= t_stop), and walking roots left
  // inside the body-radius inflation of an obstacle are pushed out along its clearance
  // gradient (at any s and without guidance too: a cleanup of the trajectory). Off
  // (`--milestones-only`): only the milestones are guided, as in the paper.
  bool path_guidance = true;
  // Beyond the paper: every sample but the first walks its own line. Its guide path wanders
  // sideways from the A* path by a smooth bump, amplitude ~ N(0, path_jitter²) metres (zero at
  // the leg's ends and flat there, so starts, joins and the final steps onto an object keep
  // their direction), kept inside free space (pipeline/stages/legs.cpp). At s = 0.5 guided
  // samples had 0.60 (held out) and 0.47 (cluttered) of the unguided trajectory diversity
  // (APD_T) with 0.3 m, the earlier default and the earlier wander rule; with 1 m, 0.85 and
  // 0.48 at as many obstacle frames; with a bump the furniture holds back taking a detour
  // round the far side of the obstacle, and guide paths over 1.15 × the plan's given more
  // milestones, 0.89 and 0.82 at 2.80 % obstacle frames (docs/benchmark/history.md,
  // 2026-12-20). 0: every sample follows the A* path, as in the paper.
  double path_jitter = 1.0;
  double temperature = 1.0;  // GPT code sampling
  std::uint64_t seed = 0;
  int threads = 0;
  std::optional<GlobalPose> start_pose;  // default: a standing pose
  // Contact cleanup (motion/foot_contact.h): feet locked while in contact. Off: the
  // network's motion as is (`--raw`).
  bool foot_lock = true;
  FootLockOptions foot;
  // The written joints' rotations fitted to the generated joint positions (motion/skeleton.h,
  // clip_from_joints; `--fit-rotations`), with or without the cleanup: the networks'
  // rotations and positions are separate outputs and disagree. None (the default): the
  // rotations as predicted, on bones averaged from the positions. Legs, at s = 0.5 over seeds
  // 1 and 2: cleaned sliding 0.106 → 0.085 and 0.082 → 0.067 held out, raw 1.63 → 1.58, feet
  // below the floor raw 30.9 → 19.4 %, but FD 0.2–0.9 higher on every row (cluttered 40.1 →
  // 40.5, the goal still open): not the default (docs/benchmark/history.md, 2026-12-21).
  RotationFit fit_rotations = RotationFit::None;
  // Seated feet on the floor (motion/foot_contact.h, place_seated_feet), part of the contact
  // cleanup: Auto places them for an interaction only where the generated legs hit an
  // obstacle and the placement hits less (pipeline/generate.cpp); Always, everywhere (as
  // before 2026-12-18); Never, the network's seated legs.
  enum class SeatedFeet { Auto, Always, Never };
  SeatedFeet seated_feet = SeatedFeet::Auto;
  // The ankle labels motion infilling reads (pipeline/stages/motion_infilling.cpp): from the
  // stride of a first infilling pass (motion/foot_contact.h, stride_ankle_labels; the stage
  // runs twice), or the trajectory stage's (on for both feet on nearly every frame, as before
  // 2026-12-24). The contact cleanup reads the trajectory stage's labels either way. Stride,
  // shipped models, cluttered set at s = 0.5, seeds 1-4: FD 40.4 / 37.6 / 40.2 / 40.7 →
  // 40.0 / 37.5 / 39.8 / 40.3, obstacle frames lower on every seed (mean 1.65 → 1.53 %),
  // cleaned sliding 0.069 → 0.077 (mean), raw sliding 1.63 → 1.58 (docs/benchmark/history.md,
  // twenty-second session).
  enum class AnkleLabels { Trajectory, Stride };
  AnkleLabels ankle_labels = AnkleLabels::Stride;
  // DDIM steps of the first infilling pass, the one the stride labels are read from (at most
  // the infilling steps; 0: as many). That pass only has to give the gait's phase, and the
  // infilling network reads next to nothing from x_t (docs/design-notes.md), so 2 steps give
  // the labels of 10: benchmark at s = 0.5, seed 1, held out / cluttered, raw sliding 1.582 /
  // 1.581 → 1.581 / 1.580, raw FD 37.2 / 40.0 → 37.2 / 40.1, FD 37.8 / 40.0 → 37.8 / 40.0,
  // cleaned sliding 0.113 / 0.083 → 0.123 / 0.084; `bench_generate` infilling 1,061 → 555 ms
  // for the bundled room, side by side beside a training run (docs/benchmark/history.md,
  // twenty-third session).
  int stride_pass_steps = 2;
  int stride_pass_steps_or_default() const {
    const int n = infill_steps_or_default();
    return stride_pass_steps > 0 ? std::min(stride_pass_steps, n) : n;
  }
  PlanOptions plan;
  std::function<void(const std::string&)> progress;
};

struct GeneratedLeg {
  std::string name;
  int task = 0;                  // the interaction it approaches or leaves (ScenePlan::tasks)
  std::vector<Root> milestones;  // generated (world)
  // The guide this sample's leg followed: the plan's path, or (GenerateOptions::path_jitter)
  // its own wandering of it, and the guide milestones on it.
  std::vector<Eigen::Vector2d> guide_path;
  std::vector<GuideMilestone> guide;
  int first_frame = 0;           // of the sample's clip
  int frames = 0;                // 60 (K − 1) + 1
};

// One interaction of a sample (ScenePlan::tasks[task]) and its frames.
struct GeneratedTask {
  int task = 0;
  int first_frame = 0, last_frame = 0;  // the frames of its legs (approach and leave), inclusive
  int interaction_frame = 0;            // the interaction pose: the approach's last frame (0 when seated at the start)
  // Its seated feet were placed on the floor (place_seated_feet over its frames): always with
  // SeatedFeet::Always, with Auto where the placement hit the obstacles less (cleanup only).
  bool seated_feet = false;
  // Where they were placed: each ankle (left, right) this far beyond the thigh's reach
  // (SeatedFeetOptions::knee_ahead; Auto tucks one or both back where that hits the obstacles less).
  std::array<double, 2> seated_knee_ahead = SeatedFeetOptions{}.knee_ahead;
};

// The place_seated_feet options of a task's frames.
SeatedFeetOptions seated_feet_range(const GeneratedTask& task);

struct GeneratedSample {
  int anchor = 0;            // the first interaction's anchor candidate
  std::vector<int> anchors;  // every interaction's candidate
  int plan = 0;              // index into GenerateResult::plans (the plan of those anchors)
  MotionClip clip;
  std::vector<Root> roots;
  std::vector<ActionWeights> actions;
  std::vector<std::array<double, kContacts>> contacts;
  std::vector<GeneratedLeg> legs;
  std::vector<GeneratedTask> tasks;
  std::vector<int> frame_task;  // per frame: the interaction of its leg (a leg's shared boundary frame: the earlier leg's)
  std::vector<int> milestone_frames;
  int interaction_frame = 0;  // the first interaction's pose frame
};

struct GenerateResult {
  std::vector<ScenePlan> plans;  // per anchor used (plans[0] is anchor 0's)
  std::vector<GeneratedSample> samples;
};

GenerateResult generate_motions(const Scene& scene, const ModelSet& models, const GenerateOptions& options,
                                TimingContext* timing = nullptr);

// A relaxed standing pose (arms down) of the default skeleton, facing +z at the origin.
GlobalPose default_standing_pose();

}  // namespace waymark
