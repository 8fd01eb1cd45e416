#include "pipeline/generate.h"

#include <algorithm>
#include <cmath>
#include <map>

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
}  // namespace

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

  SamplePlans plans = plan_samples(scene, o, timing);
  SceneFeatures features;
  {
    ScopedTimer timer(timing, "features");
    features = scene_features(scene, plans.plans[0].map->occupancy, o.threads);
    features.inflated = &plans.plans[0].map->inflated;
  }
  const StageContext ctx{o, features, timing};
  const std::vector<InteractionPoses> goal_poses = sample_goal_poses(models.vq, models.gpt, plans, ctx);
  const Vec standing = pose_theta(default_standing_pose());
  const std::optional<Vec> start_pose = o.start_pose ? std::optional<Vec>(pose_theta(*o.start_pose)) : std::nullopt;
  std::vector<Leg> legs = make_legs(plans, goal_poses, start_pose, standing, o);
  sample_milestone_points(models.points, legs, ctx);
  complete_trajectories(models.trajectory, legs, ctx);
  sample_milestone_poses(models.poses, legs, ctx);
  infill_motion(models.infilling, legs, ctx);

  GenerateResult result;
  {
    ScopedTimer timer(timing, "assemble");
    for (int s = 0; s < o.samples; ++s) {
      GeneratedSample out = assemble_sample(legs, s, scene.file.floor);
      const ScenePlan& plan = plans.plans[plans.sample_plan[static_cast<std::size_t>(s)]];
      if (o.foot_lock) {
        for (const GeneratedTask& t : out.tasks)
          place_pelvis_on_anchor(out.clip, out.actions, plan.tasks[static_cast<std::size_t>(t.task)].anchor.position,
                                 0.5, 0.8, static_cast<std::size_t>(t.first_frame),
                                 static_cast<std::size_t>(t.last_frame));
        place_seated_feet(out.clip, out.actions, scene.file.floor);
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
