#include "pipeline/generate.h"

#include <algorithm>
#include <cmath>
#include <map>

#include "core/error.h"
#include "core/hash.h"
#include "diffusion/codes.h"
#include "diffusion/rng.h"
#include "diffusion/schedule.h"
#include "motion/rotation.h"
#include "motion/stage_layout.h"
#include "scene/features.h"
#include "scene/scene_file.h"
#include "scene/voxelize.h"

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

// ---- helpers -------------------------------------------------------------------------------

namespace {

Root root_from(const Eigen::Vector2d& p, double facing_deg) {
  Root r;
  r.position = p;
  r.facing = facing_vector(facing_deg);
  return r;
}

Eigen::Vector2d right_of_root(const Root& r) { return {r.facing.y(), -r.facing.x()}; }

// The root whose coordinates seen from `ref` are rel (x, z, fx, fz).
Root compose(const Root& ref, const Eigen::Vector4d& rel) {
  const Eigen::Vector2d right = right_of_root(ref);
  Root o;
  o.position = ref.position + rel[0] * right + rel[1] * ref.facing;
  Eigen::Vector2d f = rel[2] * right + rel[3] * ref.facing;
  o.facing = f.norm() > 1e-6 ? f.normalized() : ref.facing;
  return o;
}

Eigen::Vector3d dir_from_root_frame(const Root& ref, const Eigen::Vector3d& d) {
  const Eigen::Vector2d right = right_of_root(ref);
  const Eigen::Vector2d w = d.x() * right + d.z() * ref.facing;
  return {w.x(), d.y(), w.y()};
}

Root blend_roots(const Root& a, const Root& b, double w) {
  Root o;
  o.position = (1 - w) * a.position + w * b.position;
  const Eigen::Vector2d f = (1 - w) * a.facing + w * b.facing;
  o.facing = f.norm() > 1e-6 ? f.normalized() : b.facing;
  return o;
}

Vec pose_theta(const GlobalPose& p) {
  const std::vector<GlobalPose> two = {p, p};
  const std::vector<Root> roots = roots_of(two);
  return pose_vector(two, roots, 0, 30.0);
}

// Gaussian smoothing along the sequence (kernel 2·radius + 1, edges clamped).
template <class T, class Get, class Set>
void gaussian_smooth(std::size_t n, double sigma, int radius, const Get& get, const Set& set) {
  if (n < 3) return;
  std::vector<double> k(static_cast<std::size_t>(2 * radius + 1));
  double sum = 0;
  for (int i = -radius; i <= radius; ++i)
    sum += k[static_cast<std::size_t>(i + radius)] = std::exp(-0.5 * i * i / (sigma * sigma));
  for (double& v : k) v /= sum;
  std::vector<T> src(n);
  for (std::size_t i = 0; i < n; ++i) src[i] = get(i);
  for (std::size_t i = 0; i < n; ++i) {
    T acc = src[i] * 0.0;
    for (int d = -radius; d <= radius; ++d) {
      const long j = std::clamp(static_cast<long>(i) + d, 0L, static_cast<long>(n) - 1);
      acc = acc + src[static_cast<std::size_t>(j)] * k[static_cast<std::size_t>(d + radius)];
    }
    set(i, acc);
  }
}

struct SceneFeatures {
  const OccupancyGrid* occupancy = nullptr;
  const TriangleMesh* target = nullptr;
  DistanceField df;

  Vec env(const Root& r) const { return cylinder_sensor(*occupancy, {r.position, r.facing}); }
  Vec grid(const Root& r) const { return object_grid_feature(*target, df, {r.position, r.facing}); }
};

SceneFeatures scene_features(const Scene& scene, const OccupancyGrid& occupancy, int threads) {
  SceneFeatures f;
  f.occupancy = &occupancy;
  const SceneObject* t = scene.target();
  f.target = &t->world;
  VoxelGridGeometry g;
  g.voxel = 0.02;
  const double m = 0.3;
  g.origin = Eigen::Vector3d(t->box.min.x() - m, 0.0, t->box.min.z() - m);
  g.nx = static_cast<int>(std::ceil((t->box.max.x() - t->box.min.x() + 2 * m) / g.voxel));
  g.nz = static_cast<int>(std::ceil((t->box.max.z() - t->box.min.z() + 2 * m) / g.voxel));
  g.ny = static_cast<int>(std::ceil((t->box.max.y() + 0.1) / g.voxel));
  f.df = distance_field(voxelize({{&t->world, t->checks.solid()}}, g, threads), threads);
  return f;
}

RowMatrix rows_of(const std::vector<Vec>& v, int dim) {
  RowMatrix m(static_cast<Eigen::Index>(v.size()), dim);
  for (std::size_t i = 0; i < v.size(); ++i) m.row(static_cast<Eigen::Index>(i)) = v[i].cast<float>().transpose();
  return m;
}

Vec concat(const Vec& a, const Vec& b) {
  Vec o(a.size() + b.size());
  o << a, b;
  return o;
}

// DDIM through one stage network with self-conditioning on the previous x̂₀.
RowMatrix sample_stage(const StageNetwork& net, const EncodedConditions& enc, int batch, int tokens,
                       const std::vector<std::uint8_t>* pad, const std::vector<std::uint64_t>& ids,
                       const GenerateOptions& o, const X0Hook& hook) {
  static const NoiseSchedule schedule = NoiseSchedule::cosine(1000);
  const int D = net.architecture().input_dim;
  // Self-conditioning input: the previous step's x̂₀ after clamping and the hook, so guided
  // or inpainted entries reach the network through it too (not only through x_t).
  RowMatrix sc = RowMatrix::Zero(static_cast<Eigen::Index>(batch) * tokens, D);
  Denoiser d = [&](const RowMatrix& xt, int t) {
    return net.forward(xt, sc, std::vector<int>(static_cast<std::size_t>(batch), t), batch, tokens, pad, &enc);
  };
  X0Hook keep = [&](RowMatrix& x0, int t) {
    if (hook) hook(x0, t);
    sc = x0;
  };
  DdimOptions opt;
  opt.steps = o.steps;
  opt.eta = o.eta;
  opt.seed = o.seed;
  return ddim_sample(d, schedule, static_cast<Eigen::Index>(batch) * tokens, D, ids, opt, keep);
}

constexpr std::size_t kInteractionHold = 2;

// Noise stream ids: distinct per (sample, stage, item) so no two draws share noise.
std::uint64_t stream_id(int sample, int stage, int item) {
  return (static_cast<std::uint64_t>(sample) * 8 + static_cast<std::uint64_t>(stage)) * 4096 +
         static_cast<std::uint64_t>(item);
}

struct Leg {
  int sample = 0, index = 0, phase = 0, action = kSit;
  std::string name;
  Root start, goal;
  Vec start_pose, goal_pose;
  std::vector<GuideMilestone> guide;
  int K = 0;
  // Milestone points
  std::vector<Root> milestones;
  std::vector<Vec> milestone_states;
  // Trajectory
  std::vector<Root> roots;
  std::vector<ActionWeights> actions;
  std::vector<std::array<double, kContacts>> contacts;
  std::vector<Vec> states, env;
  // Poses
  std::vector<Vec> milestone_poses, poses;
  Vec grid_start;
};

ActionWeights normalized_actions(const Vec& w) {
  ActionWeights a{};
  double s = 0;
  for (int i = 0; i < kActions; ++i) s += a[static_cast<std::size_t>(i)] = std::clamp(w[i], 0.0, 1.0);
  if (s < 1e-6) {
    a = {0, 1, 0, 0, 0};
    s = 1;
  }
  for (double& v : a) v /= s;
  return a;
}

}  // namespace

GlobalPose default_standing_pose() {
  const Skeleton sk = default_adult_skeleton();
  PoseFrame f;
  for (auto& r : f.local) r.setIdentity();
  // Arms down from the T-pose (left arm points +x, right arm −x).
  f.local[kLeftShoulder] = Eigen::AngleAxisd(-70.0 * M_PI / 180.0, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  f.local[kRightShoulder] = Eigen::AngleAxisd(70.0 * M_PI / 180.0, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  GlobalPose p = forward_kinematics(sk, f);
  double low = 1e9;
  for (int j : {kLeftFoot, kRightFoot}) low = std::min(low, p.position[static_cast<std::size_t>(j)].y());
  f.root.y() = 0.04 - low;
  return forward_kinematics(sk, f);
}

GenerateResult generate_motions(const Scene& scene, const ModelSet& models, const GenerateOptions& o,
                                TimingContext* timing) {
  const SceneObject* target = scene.target();
  if (!target) throw Error(scene.file.path.string() + ": no object has \"target\": true", ErrorKind::Input);
  if (o.samples < 1) throw Error("--samples must be at least 1");
  if (o.steps < 1) throw Error("--steps must be at least 1");
  auto say = [&](const std::string& s) {
    if (o.progress) o.progress(s);
  };
  const int action = target->spec.action == Action::Lie ? kLie : kSit;
  GenerateResult result;

  // Plans: one per anchor candidate used. Sample 0 takes the best anchor; the others draw
  // among the best four (scene-file anchors: only that one).
  std::map<int, std::size_t> plan_of_anchor;
  std::vector<int> sample_anchor(static_cast<std::size_t>(o.samples), 0);
  {
    ScopedTimer timer(timing, "plan");
    PlanOptions po = o.plan;
    po.anchor_index = 0;
    po.threads = o.threads;
    result.plans.push_back(plan_scene(scene, po, nullptr));
    plan_of_anchor[0] = 0;
    const int candidates = static_cast<int>(std::min<std::size_t>(4, result.plans[0].anchors.size()));
    for (int s = 1; s < o.samples; ++s) {
      int a = std::min(candidates - 1, static_cast<int>(counter_uniform(o.seed, stream_id(s, 7, 0), 0) * candidates));
      if (!plan_of_anchor.count(a)) {
        try {
          po.anchor_index = a;
          result.plans.push_back(plan_scene(scene, po, nullptr));
          plan_of_anchor[a] = result.plans.size() - 1;
        } catch (const Error&) {
          a = 0;  // that candidate cannot be reached: fall back to the best
        }
      }
      sample_anchor[static_cast<std::size_t>(s)] = a;
    }
  }
  const OccupancyGrid& occupancy = result.plans[0].occupancy;
  SceneFeatures feats;
  {
    ScopedTimer timer(timing, "features");
    feats = scene_features(scene, occupancy, o.threads);
  }
  const Vec standing = pose_theta(default_standing_pose());
  const Vec start_theta = o.start_pose ? pose_theta(*o.start_pose) : standing;

  // ---- 1. goal pose --------------------------------------------------------------------------
  std::vector<Root> goal_roots;
  std::vector<Vec> goal_poses;
  {
    ScopedTimer timer(timing, "goal_pose");
    say("generate: goal pose (" + std::to_string(o.samples) + " samples)");
    Conditions c;
    std::vector<Vec> env, act, grid;
    std::vector<std::uint64_t> ids;
    for (int s = 0; s < o.samples; ++s) {
      const ScenePlan& p = result.plans[plan_of_anchor.at(sample_anchor[static_cast<std::size_t>(s)])];
      const Root g = root_from({p.anchor.position.x(), p.anchor.position.z()}, p.anchor.facing_deg);
      goal_roots.push_back(g);
      env.push_back(feats.env(g));
      Vec a(2);
      a << (action == kSit ? 1.0 : 0.0), (action == kLie ? 1.0 : 0.0);
      act.push_back(a);
      grid.push_back(feats.grid(g));
      ids.push_back(stream_id(s, 0, 0));
    }
    c.prefix = {rows_of(env, kEnvValues), rows_of(act, 2), rows_of(grid, kObjectGridValues)};
    const std::vector<int> codes = sample_codes(models.gpt, c, o.samples, kCodeSlots, o.temperature, o.seed, ids);
    const RowMatrix x = models.vq.normalization().denormalize(models.vq.decode(codes, o.samples));
    for (int s = 0; s < o.samples; ++s) {
      Vec th = x.row(s).head(kPoseDim).cast<double>().transpose();
      // Lift the pelvis so the feet do not sink below 2 cm.
      double low = 1e9;
      for (int j : {kLeftAnkle, kRightAnkle, kLeftFoot, kRightFoot}) low = std::min(low, th[12 * j + 1]);
      if (low < 0.02)
        for (int j = 0; j < kJoints; ++j) th[12 * j + 1] += 0.02 - low;
      // The anchor sets the pelvis height on the seat: the root frame is the floor below it.
      goal_poses.push_back(th);
    }
  }

  // ---- legs ------------------------------------------------------------------------------------
  std::vector<Leg> legs;
  for (int s = 0; s < o.samples; ++s) {
    const ScenePlan& p = result.plans[plan_of_anchor.at(sample_anchor[static_cast<std::size_t>(s)])];
    for (std::size_t li = 0; li < p.legs.size(); ++li) {
      Leg L;
      L.sample = s;
      L.index = static_cast<int>(li);
      L.phase = li == 0 ? 0 : 1;
      L.name = p.legs[li].name;
      L.action = action;
      L.guide = p.legs[li].milestones;
      if (L.guide.size() > static_cast<std::size_t>(kMaxMilestones)) {
        // Longer paths than the models know: spread 19 milestones along it.
        MilestoneOptions mo = o.plan.milestones;
        mo.spacing = p.legs[li].length / (kMaxMilestones - 2.5);
        L.guide = resample_milestones(p.legs[li].path, L.guide.front().facing_deg, L.guide.back().facing_deg, mo);
        if (L.guide.size() > static_cast<std::size_t>(kMaxMilestones)) L.guide.resize(kMaxMilestones);
      }
      if (L.phase == 0) {
        L.start = root_from(p.start, p.start_facing_deg);
        L.goal = goal_roots[static_cast<std::size_t>(s)];
        L.start_pose = start_theta;
        L.goal_pose = goal_poses[static_cast<std::size_t>(s)];
      } else {
        L.start = goal_roots[static_cast<std::size_t>(s)];
        L.goal = root_from(p.end, L.guide.back().facing_deg);
        L.start_pose = goal_poses[static_cast<std::size_t>(s)];
        L.goal_pose = standing;
      }
      if (L.phase == 1) {
        // The leaving sequences of the data start at the goal frame, mid-interaction: people
        // stay seated a few seconds before they get up. A leg of K from the path alone keeps
        // the character seated to the end on short paths, so the leg starts with
        // kInteractionHold milestones (2 s each) at the anchor.
        const std::size_t hold = std::min<std::size_t>(kInteractionHold, kMaxMilestones - L.guide.size());
        L.guide.insert(L.guide.begin(), hold, L.guide.front());
      }
      L.K = static_cast<int>(L.guide.size());
      legs.push_back(std::move(L));
    }
  }
  const int B = static_cast<int>(legs.size());

  // ---- 2. milestone points ----------------------------------------------------------------------
  {
    ScopedTimer timer(timing, "milestone_points");
    say("generate: milestone points (" + std::to_string(B) + " legs, " + std::to_string(o.steps) + " DDIM steps)");
    const StageNetwork& net = models.points;
    std::vector<Vec> c_len, c_sp, c_gp, c_is, c_ig, c_es, c_eg, c_ts, c_tg;
    for (Leg& L : legs) {
      c_sp.push_back(L.start_pose);
      c_gp.push_back(L.goal_pose);
      c_is.push_back(feats.grid(L.start));
      c_ig.push_back(feats.grid(L.goal));
      c_es.push_back(feats.env(L.start));
      c_eg.push_back(feats.env(L.goal));
      c_ts.push_back(transform_style(L.start, L.goal, L.action, L.phase));
      c_tg.push_back(transform_style(L.goal, L.start, L.action, L.phase));
      L.grid_start = c_is.back();
    }
    auto conditions = [&]() {
      c_len.clear();
      for (const Leg& L : legs) {
        Vec oh = Vec::Zero(kLengthClasses);
        oh[L.K] = 1.0;
        c_len.push_back(oh);
      }
      Conditions c;
      c.prefix = {
          rows_of(c_len, kLengthClasses),   rows_of(c_sp, kPoseDim),           rows_of(c_gp, kPoseDim),
          rows_of(c_is, kObjectGridValues), rows_of(c_ig, kObjectGridValues),  rows_of(c_es, kEnvValues),
          rows_of(c_eg, kEnvValues),        rows_of(c_ts, kTransformStyleDim), rows_of(c_tg, kTransformStyleDim)};
      return c;
    };
    if (!o.guided) {
      // K from the length head.
      const RowMatrix logits = net.length_logits(net.encode(conditions(), B, kMaxMilestones));
      for (int b = 0; b < B; ++b) {
        const auto row = logits.row(b);
        const float mx = row.maxCoeff();
        std::vector<double> p(kLengthClasses, 0.0);
        double sum = 0;
        for (int k = kMinMilestones; k < kLengthClasses; ++k)
          sum += p[static_cast<std::size_t>(k)] = std::exp(row(k) - mx);
        double u = counter_uniform(o.seed,
                                   stream_id(legs[static_cast<std::size_t>(b)].sample, 1,
                                             100 + legs[static_cast<std::size_t>(b)].index),
                                   0) *
                   sum;
        int K = kLengthClasses - 1;
        for (int k = kMinMilestones; k < kLengthClasses; ++k)
          if ((u -= p[static_cast<std::size_t>(k)]) <= 0) {
            K = k;
            break;
          }
        legs[static_cast<std::size_t>(b)].K = K;
      }
    }
    const EncodedConditions enc = net.encode(conditions(), B, kMaxMilestones);
    std::vector<std::uint8_t> pad(static_cast<std::size_t>(B * kMaxMilestones), 0);
    RowMatrix guide = RowMatrix::Zero(B * kMaxMilestones, kMilestoneDim), mask = guide;
    std::vector<std::uint64_t> ids;
    for (int b = 0; b < B; ++b) {
      const Leg& L = legs[static_cast<std::size_t>(b)];
      ids.push_back(stream_id(L.sample, 1, L.index));
      for (int k = L.K; k < kMaxMilestones; ++k) pad[static_cast<std::size_t>(b * kMaxMilestones + k)] = 1;
      if (!o.guided) continue;
      for (int k = 0; k < L.K; ++k) {
        const GuideMilestone& g = L.guide[static_cast<std::size_t>(k)];
        const GuideMilestone& prev = L.guide[static_cast<std::size_t>(std::max(0, k - 1))];
        const Root m = root_from(g.position, g.facing_deg), pm = root_from(prev.position, prev.facing_deg);
        // The reference guides the previous- and start-relative x, z; the goal-relative x, z
        // are guided too, because the milestone roots blend start- and goal-relative
        // predictions (weights rising along the sequence) and an unguided second half would
        // leave the path.
        const Eigen::Vector4d rp = relative_root(pm, m), rs = relative_root(L.start, m), rg = relative_root(L.goal, m);
        const Eigen::Index r = b * kMaxMilestones + k;
        guide(r, 0) = static_cast<float>(rp[0]);
        guide(r, 1) = static_cast<float>(rp[1]);
        guide(r, 4) = static_cast<float>(rs[0]);
        guide(r, 5) = static_cast<float>(rs[1]);
        guide(r, 8) = static_cast<float>(rg[0]);
        guide(r, 9) = static_cast<float>(rg[1]);
        for (int c : {0, 1, 4, 5, 8, 9}) mask(r, c) = 1.0f;
      }
    }
    const RowMatrix guide_n = net.normalization().normalize(guide);
    X0Hook hook = [&](RowMatrix& x0, int t) {
      if (o.guided && t >= o.t_stop) blend_towards(x0, guide_n, mask, o.guidance);
    };
    const RowMatrix x = net.normalization().denormalize(sample_stage(net, enc, B, kMaxMilestones, &pad, ids, o, hook));
    for (int b = 0; b < B; ++b) {
      Leg& L = legs[static_cast<std::size_t>(b)];
      for (int k = 0; k < L.K; ++k) {
        const auto row = x.row(b * kMaxMilestones + k).cast<double>();
        const Eigen::Vector4d rs = row.segment<4>(4).transpose(), rg = row.segment<4>(8).transpose();
        const double w = static_cast<double>(k) / (L.K - 1);
        Root m = blend_roots(compose(L.start, rs), compose(L.goal, rg), w);
        if (k == 0) m = L.start;
        if (k == L.K - 1) m = L.goal;
        L.milestones.push_back(m);
        L.milestone_states.push_back(row.tail(kStateDim).transpose());
      }
    }
  }

  // ---- 3. trajectory completion (every milestone pair in one batch) ------------------------------
  {
    ScopedTimer timer(timing, "trajectory");
    const StageNetwork& net = models.trajectory;
    std::vector<Vec> c0, c1, cg, ce0, ce1;
    std::vector<std::pair<int, int>> segs;  // (leg, k)
    std::vector<std::uint64_t> ids;
    for (int b = 0; b < B; ++b) {
      const Leg& L = legs[static_cast<std::size_t>(b)];
      for (int k = 0; k + 1 < L.K; ++k) {
        const Root &a = L.milestones[static_cast<std::size_t>(k)], &e = L.milestones[static_cast<std::size_t>(k + 1)];
        Vec r0(4), r1(4);
        r0 = relative_root(a, e);
        r1 = relative_root(e, a);
        c0.push_back(concat(L.milestone_states[static_cast<std::size_t>(k)], r0));
        c1.push_back(concat(L.milestone_states[static_cast<std::size_t>(k + 1)], r1));
        cg.push_back(feats.grid(a));
        ce0.push_back(feats.env(a));
        ce1.push_back(feats.env(e));
        segs.emplace_back(b, k);
        ids.push_back(stream_id(L.sample, 2, L.index * 32 + k));
      }
    }
    const int S = static_cast<int>(segs.size());
    say("generate: trajectory completion (" + std::to_string(S) + " segments)");
    Conditions c;
    c.prefix = {rows_of(c0, kStateDim + 4), rows_of(c1, kStateDim + 4), rows_of(cg, kObjectGridValues),
                rows_of(ce0, kEnvValues), rows_of(ce1, kEnvValues)};
    const int T = kSegment + 1;
    const EncodedConditions enc = net.encode(c, S, T);
    const RowMatrix x = net.normalization().denormalize(sample_stage(net, enc, S, T, nullptr, ids, o, nullptr));
    for (Leg& L : legs) {
      const std::size_t n = static_cast<std::size_t>(kSegment * (L.K - 1) + 1);
      L.roots.assign(n, Root{});
      L.actions.assign(n, ActionWeights{});
      L.contacts.assign(n, {});
    }
    std::vector<std::vector<double>> count(legs.size());
    for (std::size_t b = 0; b < legs.size(); ++b) count[b].assign(legs[b].roots.size(), 0.0);
    std::vector<std::vector<Eigen::Vector4d>> acc(legs.size());
    std::vector<std::vector<Vec>> acc_state(legs.size());
    for (std::size_t b = 0; b < legs.size(); ++b) {
      acc[b].assign(legs[b].roots.size(), Eigen::Vector4d::Zero());
      acc_state[b].assign(legs[b].roots.size(), Vec::Zero(kActions + kContacts));
    }
    for (int si = 0; si < S; ++si) {
      const auto [b, k] = segs[static_cast<std::size_t>(si)];
      Leg& L = legs[static_cast<std::size_t>(b)];
      const Root &a = L.milestones[static_cast<std::size_t>(k)], &e = L.milestones[static_cast<std::size_t>(k + 1)];
      for (int f = 0; f < T; ++f) {
        const auto row = x.row(si * T + f).cast<double>();
        const double w = static_cast<double>(f) / kSegment;
        const Root r =
            blend_roots(compose(a, row.segment<4>(4).transpose()), compose(e, row.segment<4>(8).transpose()), w);
        const std::size_t idx = static_cast<std::size_t>(k * kSegment + f);
        acc[static_cast<std::size_t>(b)][idx] +=
            Eigen::Vector4d(r.position.x(), r.position.y(), r.facing.x(), r.facing.y());
        Vec st(kActions + kContacts);
        st << row.segment<kActions>(12 + 9 * 6 + 4).transpose(), row.tail<kContacts>().transpose();
        acc_state[static_cast<std::size_t>(b)][idx] += st;
        count[static_cast<std::size_t>(b)][idx] += 1;
      }
    }
    for (std::size_t b = 0; b < legs.size(); ++b) {
      Leg& L = legs[b];
      const std::size_t n = L.roots.size();
      std::vector<Eigen::Vector4d> v(n);
      for (std::size_t i = 0; i < n; ++i) {
        v[i] = acc[b][i] / count[b][i];  // boundary frames averaged
        const Vec st = acc_state[b][i] / count[b][i];
        L.actions[i] = normalized_actions(st.head(kActions));
        for (int c2 = 0; c2 < kContacts; ++c2)
          L.contacts[i][static_cast<std::size_t>(c2)] = st[kActions + c2] > 0.5 ? 1.0 : 0.0;
      }
      gaussian_smooth<Eigen::Vector4d>(
          n, 2.6, 7, [&](std::size_t i) { return v[i]; }, [&](std::size_t i, const Eigen::Vector4d& s) { v[i] = s; });
      // Pin the ends to the milestones again (smoothing moved them), fading over 30 frames.
      const Eigen::Vector4d s0(L.start.position.x(), L.start.position.y(), L.start.facing.x(), L.start.facing.y());
      const Eigen::Vector4d s1(L.goal.position.x(), L.goal.position.y(), L.goal.facing.x(), L.goal.facing.y());
      const Eigen::Vector4d d0 = s0 - v.front(), d1 = s1 - v.back();
      for (std::size_t i = 0; i < n; ++i) {
        const double a0 = std::max(0.0, 1.0 - static_cast<double>(i) / 30.0);
        const double a1 = std::max(0.0, 1.0 - static_cast<double>(n - 1 - i) / 30.0);
        v[i] += a0 * d0 + a1 * d1;
        Root r;
        r.position = v[i].head<2>();
        r.facing = v[i].tail<2>().norm() > 1e-6 ? Eigen::Vector2d(v[i].tail<2>().normalized()) : L.start.facing;
        L.roots[i] = r;
      }
      gaussian_smooth<Vec>(
          n, 2.6, 7, [&](std::size_t i) { return Vec(Eigen::Map<const Vec>(L.actions[i].data(), kActions)); },
          [&](std::size_t i, const Vec& s) { L.actions[i] = normalized_actions(s); });
      // States and env from the smoothed trajectory (the 13-sample windows recomputed).
      for (std::size_t i = 0; i < n; ++i) {
        L.states.push_back(state_vector(trajectory_window(L.roots, L.actions, i), L.contacts[i]));
        L.env.push_back(feats.env(L.roots[i]));
      }
    }
  }

  // ---- 4. milestone poses ------------------------------------------------------------------------
  {
    ScopedTimer timer(timing, "milestone_poses");
    say("generate: milestone poses (" + std::to_string(B) + " legs)");
    const StageNetwork& net = models.poses;
    std::vector<Vec> sp, gp, gi, frame;
    std::vector<std::uint8_t> pad(static_cast<std::size_t>(B * kMaxMilestones), 0);
    RowMatrix fixed = RowMatrix::Zero(B * kMaxMilestones, kPoseDim), mask = fixed;
    std::vector<std::uint64_t> ids;
    for (int b = 0; b < B; ++b) {
      const Leg& L = legs[static_cast<std::size_t>(b)];
      sp.push_back(L.start_pose);
      gp.push_back(L.goal_pose);
      gi.push_back(L.grid_start);
      ids.push_back(stream_id(L.sample, 3, L.index));
      for (int k = 0; k < kMaxMilestones; ++k) {
        if (k < L.K) {
          const std::size_t f = static_cast<std::size_t>(k * kSegment);
          frame.push_back(concat(L.states[f], L.env[f]));
        } else {
          frame.push_back(Vec::Zero(kFrameCondDim));
          pad[static_cast<std::size_t>(b * kMaxMilestones + k)] = 1;
        }
      }
      fixed.row(b * kMaxMilestones) = L.start_pose.cast<float>().transpose();
      fixed.row(b * kMaxMilestones + L.K - 1) = L.goal_pose.cast<float>().transpose();
      mask.row(b * kMaxMilestones).setOnes();
      mask.row(b * kMaxMilestones + L.K - 1).setOnes();
    }
    Conditions c;
    c.prefix = {rows_of(sp, kPoseDim), rows_of(gp, kPoseDim), rows_of(gi, kObjectGridValues)};
    c.frame = rows_of(frame, kFrameCondDim);
    const EncodedConditions enc = net.encode(c, B, kMaxMilestones);
    const RowMatrix fixed_n = net.normalization().normalize(fixed);
    X0Hook hook = [&](RowMatrix& x0, int) { blend_towards(x0, fixed_n, mask, 0.0); };  // inpaint the ends
    const RowMatrix x = net.normalization().denormalize(sample_stage(net, enc, B, kMaxMilestones, &pad, ids, o, hook));
    for (int b = 0; b < B; ++b) {
      Leg& L = legs[static_cast<std::size_t>(b)];
      for (int k = 0; k < L.K; ++k)
        L.milestone_poses.push_back(x.row(b * kMaxMilestones + k).cast<double>().transpose());
      L.milestone_poses.front() = L.start_pose;
      L.milestone_poses.back() = L.goal_pose;
    }
  }

  // ---- 5. motion infilling -----------------------------------------------------------------------
  {
    ScopedTimer timer(timing, "infilling");
    const StageNetwork& net = models.infilling;
    std::vector<Vec> p0, p1, gi, frame;
    std::vector<std::pair<int, int>> wins;
    std::vector<std::uint64_t> ids;
    RowMatrix fixed, mask;
    for (int b = 0; b < B; ++b) {
      const Leg& L = legs[static_cast<std::size_t>(b)];
      const long n = static_cast<long>(L.roots.size());
      for (int k = 0; k + 1 < L.K; ++k) {
        wins.emplace_back(b, k);
        ids.push_back(stream_id(L.sample, 4, L.index * 32 + k));
        p0.push_back(L.milestone_poses[static_cast<std::size_t>(k)]);
        p1.push_back(L.milestone_poses[static_cast<std::size_t>(k + 1)]);
        gi.push_back(feats.grid(L.roots[static_cast<std::size_t>(k * kSegment)]));
        for (int i = 0; i < kInfillWindow; ++i) {
          const auto f =
              static_cast<std::size_t>(std::clamp(static_cast<long>(k * kSegment - kInfillContext + i), 0L, n - 1));
          frame.push_back(concat(L.states[f], L.env[f]));
        }
      }
    }
    const int W = static_cast<int>(wins.size());
    say("generate: motion infilling (" + std::to_string(W) + " windows of " + std::to_string(kInfillWindow) +
        " frames)");
    fixed = RowMatrix::Zero(W * kInfillWindow, kPoseDim);
    mask = fixed;
    for (int w = 0; w < W; ++w) {
      fixed.row(w * kInfillWindow + kInfillContext) = p0[static_cast<std::size_t>(w)].cast<float>().transpose();
      fixed.row(w * kInfillWindow + kInfillWindow - 1 - kInfillContext) =
          p1[static_cast<std::size_t>(w)].cast<float>().transpose();
      mask.row(w * kInfillWindow + kInfillContext).setOnes();
      mask.row(w * kInfillWindow + kInfillWindow - 1 - kInfillContext).setOnes();
    }
    Conditions c;
    c.prefix = {rows_of(p0, kPoseDim), rows_of(p1, kPoseDim), rows_of(gi, kObjectGridValues)};
    c.frame = rows_of(frame, kFrameCondDim);
    const EncodedConditions enc = net.encode(c, W, kInfillWindow);
    const RowMatrix fixed_n = net.normalization().normalize(fixed);
    X0Hook hook = [&](RowMatrix& x0, int) { blend_towards(x0, fixed_n, mask, 0.0); };
    const RowMatrix x =
        net.normalization().denormalize(sample_stage(net, enc, W, kInfillWindow, nullptr, ids, o, hook));
    // Blend overlapping windows: weights ramp over the 31 shared frames; frames covered once
    // keep their window's values.
    std::vector<std::vector<Vec>> acc(legs.size());
    std::vector<std::vector<double>> wsum(legs.size());
    for (std::size_t b = 0; b < legs.size(); ++b) {
      acc[b].assign(legs[b].roots.size(), Vec::Zero(kPoseDim));
      wsum[b].assign(legs[b].roots.size(), 0.0);
    }
    for (int w = 0; w < W; ++w) {
      const auto [b, k] = wins[static_cast<std::size_t>(w)];
      const long n = static_cast<long>(legs[static_cast<std::size_t>(b)].roots.size());
      for (int i = 0; i < kInfillWindow; ++i) {
        const long f = static_cast<long>(k * kSegment - kInfillContext + i);
        if (f < 0 || f >= n) continue;
        const double ramp = std::min({1.0, (i + 1.0) / 31.0, (kInfillWindow - i) / 31.0});
        acc[static_cast<std::size_t>(b)][static_cast<std::size_t>(f)] +=
            ramp * x.row(w * kInfillWindow + i).cast<double>().transpose();
        wsum[static_cast<std::size_t>(b)][static_cast<std::size_t>(f)] += ramp;
      }
    }
    for (std::size_t b = 0; b < legs.size(); ++b) {
      Leg& L = legs[b];
      const std::size_t n = L.roots.size();
      L.poses.resize(n);
      for (std::size_t f = 0; f < n; ++f) L.poses[f] = acc[b][f] / wsum[b][f];
      gaussian_smooth<Vec>(
          n, 2.6, 7, [&](std::size_t i) { return L.poses[i]; }, [&](std::size_t i, const Vec& s) { L.poses[i] = s; });
      // The first 11 frames blend from the leg's start pose; the last frames into its goal pose.
      for (std::size_t f = 0; f < std::min<std::size_t>(11, n); ++f) {
        const double w = static_cast<double>(f) / 11.0;
        L.poses[f] = (1 - w) * L.start_pose + w * L.poses[f];
        L.poses[n - 1 - f] = (1 - w) * L.goal_pose + w * L.poses[n - 1 - f];
      }
    }
  }

  // ---- clips -----------------------------------------------------------------------------------
  {
    ScopedTimer timer(timing, "assemble");
    for (int s = 0; s < o.samples; ++s) {
      GeneratedSample out;
      out.anchor = sample_anchor[static_cast<std::size_t>(s)];
      out.plan = static_cast<int>(plan_of_anchor.at(out.anchor));
      std::vector<GlobalPose> poses;
      for (const Leg& L : legs) {
        if (L.sample != s) continue;
        GeneratedLeg gl;
        gl.name = L.name;
        gl.milestones = L.milestones;
        const std::size_t skip = poses.empty() ? 0 : 1;  // legs share their boundary frame
        gl.first_frame = static_cast<int>(poses.size()) - static_cast<int>(skip);
        gl.frames = static_cast<int>(L.roots.size());
        for (int k = 0; k < L.K; ++k) {
          const int f = gl.first_frame + k * kSegment;
          if (out.milestone_frames.empty() || out.milestone_frames.back() != f) out.milestone_frames.push_back(f);
        }
        if (L.phase == 0) out.interaction_frame = gl.first_frame + gl.frames - 1;
        for (std::size_t f = skip; f < L.roots.size(); ++f) {
          const Root& r = L.roots[f];
          const Vec& th = L.poses[f];
          GlobalPose g;
          for (int j = 0; j < kJoints; ++j) {
            const auto ju = static_cast<std::size_t>(j);
            g.position[ju] = from_root_frame(r, th.segment<3>(12 * j));
            Eigen::Matrix<double, 6, 1> six;
            six << dir_from_root_frame(r, th.segment<3>(12 * j + 3)), dir_from_root_frame(r, th.segment<3>(12 * j + 6));
            g.rotation[ju] = rotation_from_6d(six);
          }
          poses.push_back(g);
          out.roots.push_back(r);
          out.actions.push_back(L.actions[f]);
          out.contacts.push_back(L.contacts[f]);
        }
        out.legs.push_back(std::move(gl));
      }
      // Bone offsets from the generated joints: offset_j = R_parent^T (p_j − p_parent),
      // averaged (constant for motion-capture data, so this recovers its skeleton).
      Skeleton sk = default_adult_skeleton();
      for (int j = 1; j < kJoints; ++j) {
        const auto ju = static_cast<std::size_t>(j), pu = static_cast<std::size_t>(kJointParents[ju]);
        Eigen::Vector3d m = Eigen::Vector3d::Zero();
        for (const auto& g : poses) m += g.rotation[pu].transpose() * (g.position[ju] - g.position[pu]);
        sk.offsets[ju] = m / static_cast<double>(poses.size());
      }
      out.clip.skeleton = sk;
      out.clip.fps = 30.0;
      for (const auto& g : poses) {
        PoseFrame f;
        f.root = g.position[kPelvis];
        for (int j = 0; j < kJoints; ++j) {
          const auto ju = static_cast<std::size_t>(j);
          f.local[ju] = j == 0 ? g.rotation[ju]
                               : Eigen::Matrix3d(g.rotation[static_cast<std::size_t>(kJointParents[ju])].transpose() *
                                                 g.rotation[ju]);
        }
        out.clip.frames.push_back(f);
      }
      result.samples.push_back(std::move(out));
    }
  }
  return result;
}

}  // namespace waymark
