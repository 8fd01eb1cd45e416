#include "pipeline/generate.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <map>

#include "collision/body.h"
#include "collision/penetration.h"
#include "core/error.h"
#include "core/hash.h"
#include "motion/stage_layout.h"
#include "pipeline/stages/stages.h"
#include "scene/scene_file.h"

namespace waymark {
namespace fs = std::filesystem;

// ---- models -------------------------------------------------------------------------------

namespace {

void check_layout(const StageNetwork& n, const std::string& stage, const std::string& file) {
  const StageLayout L = stage_layout(stage);
  const Architecture& a = n.architecture();
  const int out = stage == "goal_pose_gpt" ? kCodesPerSlot : L.x_dim;
  auto fail = [&](const std::string& what) {
    throw Error(file + ": not a " + stage + " model of this version of Waymark (" + what +
                "); retrain it with 'waymark train --stage " + stage + "'");
  };
  if (a.input_dim != L.x_dim || a.output_dim != out)
    fail("token width " + std::to_string(a.input_dim) + " -> " + std::to_string(a.output_dim) + ", expected " +
         std::to_string(L.x_dim) + " -> " + std::to_string(out));
  if (a.prefix != L.prefix) fail("its condition tokens differ");
  if (a.frame_cond != L.frame_cond) fail("its frame condition differs");
  if (a.length_classes != L.length_classes || a.length_min != L.length_min) fail("its length head differs");
  if (a.causal != L.causal) fail("causal attention differs");
  if (a.max_tokens < L.tokens + static_cast<int>(L.prefix.size())) fail("its position table is too short");
  if (stage != "goal_pose_gpt" && n.normalization().empty()) fail("it carries no normalization statistics");
}

}  // namespace

ModelSet ModelSet::load(const fs::path& dir) {
  if (!fs::is_directory(dir))
    throw Error(dir.string() +
                ": the models folder does not exist (use --models DIR; the shipped models are in models/)");
  ModelSet m;
  auto path_of = [&](const std::string& stage) {
    const fs::path p = dir / (stage + ".safetensors");
    if (!fs::exists(p))
      throw Error(p.string() + ": missing model file (train it with 'waymark train --stage " + stage + "')");
    m.files.emplace_back(stage, fnv1a_hex(std::vector<fs::path>{p}));
    return p;
  };
  m.vq = PartVqVae::load(path_of("goal_pose_vq"));
  {
    const VqArchitecture& a = m.vq.architecture();
    if (a.input_dim != kGoalPoseDim || a.parts != goal_pose_parts() || a.codes != kCodesPerSlot)
      throw Error((dir / "goal_pose_vq.safetensors").string() +
                  ": the VQ-VAE's parts or sizes do not match this version");
    if (m.vq.normalization().empty())
      throw Error((dir / "goal_pose_vq.safetensors").string() + ": carries no normalization statistics");
  }
  const std::vector<std::pair<std::string, StageNetwork*>> nets = {{"goal_pose_gpt", &m.gpt},
                                                                   {"milestone_points", &m.points},
                                                                   {"trajectory", &m.trajectory},
                                                                   {"milestone_poses", &m.poses},
                                                                   {"infilling", &m.infilling}};
  for (const auto& [stage, net] : nets) {
    const fs::path p = path_of(stage);
    *net = StageNetwork::load(p);
    check_layout(*net, stage, p.string());
    if (stage == "infilling") m.root_smoothing = root_smoothing_of(*net, p.string());
  }
  return m;
}

namespace {

// θ of a single pose (zero velocities).
Vec pose_theta(const GlobalPose& p) {
  const std::vector<GlobalPose> two = {p, p};
  const std::vector<Root> roots = roots_of(two);
  return pose_vector(two, roots, 0, kFps);
}

// The standing pose's lowest foot joint (the ankle-to-toe joint) sits this high above the
// floor, as in SAMP's standing frames.
constexpr double kStandingSoleHeight = 0.04;

// Feet on the floor while seated, only where they help (issue 14): the network's seated legs
// are kept unless they hit an obstacle. Placing the feet everywhere cost 2 points of held-out
// FD in rooms where nothing stands in front of the seat; without it the cluttered rooms'
// obstacle frames rose 2.0 → 7.5 % (docs/benchmark/history.md, 2026-12-17). The collision
// check is the benchmark's own (check_penetration) over the task's frames, of the motion as
// the cleanup leaves it (after the foot lock: where the feet stood while seated decides the
// plants of getting up), with and without the placement, against the objects a seated leg
// can reach: every object but the task's target whose box is within kSeatedFeetReach of the
// target's (an index of the whole scene took 0.5 s in the bundled room, most of it the sofa
// the character sits on). Indexes (one per target object) and the body proxy are built once
// per call, on first use. Where the feet placed under the knees still hit an obstacle in
// front of the seat, one foot or both are tried tucked back (kSeatedKneeTucked: the ankle
// nearer the seat, its shin sloping back, as people sit with a crate or a low table in front
// of their chair), and the placement that hits least is taken, the fewer feet tucked on ties.
// One foot at a time because the tuck moves the seated legs away from how people sit in SAMP:
// on the benchmark's cluttered rooms both feet, tucked by 10 or 20 cm where that hit least,
// took the obstacle frames from 1.76 to 1.46 % and raised FD from 40.1 to 41.0; both by 10 cm
// at most, 1.50 % and 40.4; one foot or both by 10 cm (this rule), 1.47 % and 40.4
// (docs/benchmark/history.md, 2026-12-23).
constexpr double kSeatedFeetReach = 1.5;  // m, horizontal gap between boxes
constexpr double kSeatedKneeTucked = -0.10;  // SeatedFeetOptions::knee_ahead of a tucked foot
class SeatedFeetJudge {
 public:
  SeatedFeetJudge(const Scene& scene, const GenerateOptions& o, TimingContext* timing)
      : scene_(scene), o_(o), timing_(timing) {}

  // Where to place the seated feet of task `task` (frames first..last of `sample`, the
  // placements decided so far in it, before the foot lock): the knee_ahead per leg — both
  // under the knees, then the left, the right or both tucked — whose placement has the
  // fewest obstacle-penetrating frames in the cleaned-up motion of the task (the earlier on
  // ties), if that is fewer than without placing them; else nothing.
  std::optional<std::array<double, 2>> placement(const GeneratedSample& sample, const GeneratedTask& task, int target) {
    const std::size_t n = std::min(sample.clip.frames.size(), sample.actions.size());
    const auto first = static_cast<std::size_t>(task.first_frame);
    const std::size_t last = std::min(static_cast<std::size_t>(task.last_frame), n - 1);
    const SeatedFeetOptions sf = seated_feet_range(task);
    bool seated = false;
    for (std::size_t t = first; t <= last && !seated; ++t) seated = sample.actions[t][kSit] > sf.from;
    if (!seated) return std::nullopt;
    const SceneIndex* index = index_near(target);
    if (!index) return std::nullopt;  // nothing within reach of the seat
    if (!body_) {
      ScopedTimer t(timing_, "body_proxy");
      body_ = build_body_proxy(sample.clip.skeleton, BodyShape{}, 2048, false);  // no volumes: checked without them
    }
    PenetrationOptions po;
    po.depth = po.volume = po.contacts = false;
    po.threads = o_.threads;
    auto obstacle_frames = [&](std::optional<std::array<double, 2>> knee_ahead) {
      MotionClip c = sample.clip;
      if (knee_ahead) {
        SeatedFeetOptions at = sf;
        at.knee_ahead = *knee_ahead;
        place_seated_feet(c, sample.actions, scene_.file.floor, at);
      }
      lock_foot_contacts(c, sample.contacts, scene_.file.floor, o_.foot);
      MotionClip part{c.skeleton, c.fps, {}};
      part.frames.assign(c.frames.begin() + static_cast<long>(first), c.frames.begin() + static_cast<long>(last) + 1);
      const PenetrationReport r = check_penetration(*index, part, *body_, {}, po);
      return std::count_if(r.frames.begin(), r.frames.end(), [](const FramePenetration& f) { return f.obstacle_ratio > 0; });
    };
    const double under = SeatedFeetOptions{}.knee_ahead[0], tuck = kSeatedKneeTucked;
    const std::array<std::array<double, 2>, 4> tries = {{{under, under}, {tuck, under}, {under, tuck}, {tuck, tuck}}};
    std::optional<std::array<double, 2>> best;
    auto fewest = obstacle_frames(std::nullopt);
    for (const auto& k : tries) {
      if (fewest == 0) break;
      const auto hits = obstacle_frames(k);
      if (hits < fewest) fewest = hits, best = k;
    }
    return best;
  }

 private:
  // The index of the objects within reach of object `target` (not the target itself), or
  // null when there are none.
  const SceneIndex* index_near(int target) {
    auto it = indexes_.find(target);
    if (it != indexes_.end()) return it->second ? &*it->second : nullptr;
    ScopedTimer t(timing_, "seated_feet_index");
    const Aabb3& seat = scene_.objects[static_cast<std::size_t>(target)].box;
    Scene& near = near_[target];  // kept: the index points into its meshes
    near.file = scene_.file;
    for (std::size_t i = 0; i < scene_.objects.size(); ++i) {
      const Aabb3& b = scene_.objects[i].box;
      const double gx = std::max({0.0, b.min.x() - seat.max.x(), seat.min.x() - b.max.x()});
      const double gz = std::max({0.0, b.min.z() - seat.max.z(), seat.min.z() - b.max.z()});
      if (static_cast<int>(i) != target && std::hypot(gx, gz) <= kSeatedFeetReach) near.objects.push_back(scene_.objects[i]);
    }
    std::optional<SceneIndex>& slot = indexes_[target];
    if (!near.objects.empty()) slot = build_scene_index(near, o_.plan.voxel, o_.threads);
    return slot ? &*slot : nullptr;
  }

  const Scene& scene_;
  const GenerateOptions& o_;
  TimingContext* timing_;
  std::map<int, Scene> near_;  // map nodes stay put
  std::map<int, std::optional<SceneIndex>> indexes_;
  std::optional<BodyProxy> body_;
};
}  // namespace

SeatedFeetOptions seated_feet_range(const GeneratedTask& task) {
  SeatedFeetOptions sf;
  sf.first = static_cast<std::size_t>(task.first_frame);
  sf.last = static_cast<std::size_t>(task.last_frame);
  sf.knee_ahead = task.seated_knee_ahead;
  return sf;
}

GlobalPose default_standing_pose() {
  const Skeleton sk = default_adult_skeleton();
  PoseFrame f;
  for (auto& r : f.local) r.setIdentity();
  // Arms 70° down from the T-pose (left arm points +x, right arm −x): a relaxed stand with
  // the arms 20° from the body.
  constexpr double kArmsDownDeg = 70.0;
  f.local[kLeftShoulder] =
      Eigen::AngleAxisd(-kArmsDownDeg * M_PI / 180.0, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  f.local[kRightShoulder] =
      Eigen::AngleAxisd(kArmsDownDeg * M_PI / 180.0, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  GlobalPose p = forward_kinematics(sk, f);
  double low = 1e9;
  for (int j : {kLeftFoot, kRightFoot}) low = std::min(low, p.position[static_cast<std::size_t>(j)].y());
  f.root.y() = kStandingSoleHeight - low;
  return forward_kinematics(sk, f);
}

GenerateResult generate_motions(const Scene& scene, const ModelSet& models, const GenerateOptions& o,
                                TimingContext* timing) {
  if (scene.file.tasks.empty() && !scene.file.start_on)
    throw Error(scene.file.path.string() + ": no object has \"target\": true and there are no \"tasks\"",
                ErrorKind::Input);
  if (o.samples < 1) throw Error("--samples must be at least 1");
  if (o.steps < 1) throw Error("--steps must be at least 1");
  if (o.infill_steps < 0) throw Error("--infill-steps must be 0 (the --steps count) or more");
  if (o.stride_pass_steps < 0) throw Error("--stride-pass-steps must be 0 (the infilling steps) or more");

  SamplePlans plans = plan_samples(scene, o, timing);
  SceneFeatures features;
  {
    ScopedTimer timer(timing, "features");
    features = scene_features(scene, plans.plans[0].map->occupancy, o.threads);
    features.inflated = &plans.plans[0].map->inflated;
  }
  const StageContext ctx{o, features, timing, models.root_smoothing};
  const std::vector<InteractionPoses> goal_poses = sample_goal_poses(models.vq, models.gpt, plans, ctx);
  const Vec standing = pose_theta(default_standing_pose());
  const std::optional<Vec> start_pose = o.start_pose ? std::optional<Vec>(pose_theta(*o.start_pose)) : std::nullopt;
  std::vector<Leg> legs = make_legs(plans, goal_poses, start_pose, standing, o);
  sample_milestone_points(models.points, legs, ctx);
  complete_trajectories(models.trajectory, legs, ctx);
  sample_milestone_poses(models.poses, legs, ctx);
  infill_motion(models.infilling, legs, ctx);

  GenerateResult result;
  SeatedFeetJudge judge(scene, o, timing);
  {
    ScopedTimer timer(timing, "assemble");
    for (int s = 0; s < o.samples; ++s) {
      GeneratedSample out = assemble_sample(legs, s, scene.file.floor, o.fit_rotations);
      const ScenePlan& plan = plans.plans[plans.sample_plan[static_cast<std::size_t>(s)]];
      if (o.foot_lock) {
        for (const GeneratedTask& t : out.tasks)
          place_pelvis_on_anchor(out.clip, out.actions, plan.tasks[static_cast<std::size_t>(t.task)].anchor.position,
                                 0.5, 0.8, static_cast<std::size_t>(t.first_frame),
                                 static_cast<std::size_t>(t.last_frame));
        for (GeneratedTask& t : out.tasks) {
          using SF = GenerateOptions::SeatedFeet;
          if (o.seated_feet == SF::Always) {
            t.seated_feet = true;
          } else if (o.seated_feet == SF::Auto) {
            const std::optional<std::array<double, 2>> k =
                judge.placement(out, t, plan.tasks[static_cast<std::size_t>(t.task)].object);
            t.seated_feet = k.has_value();
            if (k) t.seated_knee_ahead = *k;
          }
          if (t.seated_feet) place_seated_feet(out.clip, out.actions, scene.file.floor, seated_feet_range(t));
        }
        lock_foot_contacts(out.clip, out.contacts, scene.file.floor, o.foot);
      }
      out.anchors = plans.sample_anchors[static_cast<std::size_t>(s)];
      out.anchor = out.anchors.front();
      out.plan = static_cast<int>(plans.sample_plan[static_cast<std::size_t>(s)]);
      result.samples.push_back(std::move(out));
    }
  }
  result.plans = std::move(plans.plans);
  return result;
}

}  // namespace waymark
