// `waymark generate` end to end with the shipped models in models/: the hierarchy's frame
// structure, that the motion reaches the target, no NaNs, byte-identical outputs for the same
// seed on any thread count, and clear errors for bad models or scenes.
#include "pipeline/generate.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <set>
#include <sstream>
#include <nlohmann/json.hpp>

#include "collision/body.h"
#include "collision/penetration.h"
#include "core/error.h"
#include "core/safetensors.h"
#include "diffusion/model.h"
#include "diffusion/rng.h"
#include "motion/bvh.h"
#include "motion/foot_contact.h"
#include "motion/metrics.h"
#include "motion/representation.h"
#include "motion/rotation.h"
#include "motion/stage_layout.h"
#include "pipeline/reports.h"
#include "pipeline/stages/stages.h"
#include "scene/features.h"
#include "scene/voxelize.h"
#include "test_util.h"

namespace waymark {
namespace {
namespace fs = std::filesystem;

using test::CliRun;
CliRun run(const std::string& args) { return test::run_waymark(args); }

fs::path models() { return test::source_dir() / "models"; }
std::string example(const std::string& name) {
  return (test::source_dir() / "examples" / name / "scene.json").string();
}
// `extra` may set its own --steps (default 10).
std::string gen_args(const std::string& scene, const fs::path& out, const std::string& extra = "") {
  const std::string steps = extra.find("--steps") == std::string::npos ? " --steps 10 " : " ";
  return "generate " + scene + " -o " + out.string() + " --models " + models().string() + steps + extra;
}

// The A* guidance works where it matters (issue 14): over fixed seeds in the bundled
// cluttered room, guided milestones (s = 0.25) lie near the guide path each sample followed
// (the A* path, or with --path-jitter that sample's wander of it; the sidecar's guide_path)
// and unguided ones (s = 1) do not, and guided samples collide with the furniture in fewer
// frames. Measured with the shipped models (seed 7, 8 samples; 2026-12-18): distance to the
// guide 0.13 m mean / 0.35 m max guided, 0.61 m / 1.99 m unguided; obstacle frames 2.4 % vs
// 10.3 %. A guidance that no longer reaches the milestones (s = 0 and s = 1 alike) fails.
double distance_to_path(double x, double z, const nlohmann::json& path) {
  double best = 1e300;
  for (std::size_t i = 0; i + 1 < path.size(); ++i) {
    const Eigen::Vector2d a(path[i][0].get<double>(), path[i][1].get<double>());
    const Eigen::Vector2d b(path[i + 1][0].get<double>(), path[i + 1][1].get<double>());
    const Eigen::Vector2d p(x, z), v = b - a;
    const double t = v.squaredNorm() > 0 ? std::clamp((p - a).dot(v) / v.squaredNorm(), 0.0, 1.0) : 0.0;
    best = std::min(best, (p - a - t * v).norm());
  }
  return best;
}
struct GuidanceFigures {
  double mean_m = 0, max_m = 0;  // interior milestones' distance to their guide path
  double obstacle_pct = 0;       // mean over samples
};
GuidanceFigures guidance_run(const fs::path& out, double s) {
  std::ostringstream extra;
  extra << "--samples 8 --seed 7 --guidance " << s;
  const CliRun r = run("-q " + gen_args(example("cluttered_room"), out, extra.str()));
  EXPECT_EQ(r.rc, 0) << r.out;
  GuidanceFigures f;
  int n = 0;
  for (int i = 0; i < 8; ++i) {
    char name[32];
    std::snprintf(name, sizeof name, "sample_%03d.json", i);
    const nlohmann::json m = nlohmann::json::parse(test::read_text(out / name));
    for (std::size_t l = 0; l < m["legs"].size(); ++l) {
      const auto& got = m["legs"][l]["milestones"];
      for (std::size_t k = 1; k + 1 < got.size(); ++k) {
        const double d = distance_to_path(got[k][0].get<double>(), got[k][1].get<double>(), m["legs"][l]["guide_path"]);
        f.mean_m += d;
        f.max_m = std::max(f.max_m, d);
        ++n;
      }
    }
  }
  EXPECT_GT(n, 50);
  f.mean_m /= std::max(n, 1);
  const nlohmann::json rep = nlohmann::json::parse(test::read_text(out / "report.json"));
  for (const auto& smp : rep["samples"]) f.obstacle_pct += smp["pct_frames_obstacle"].get<double>() / 8.0;
  return f;
}

// The infilling model's root smoothing (its `waymark_root_smoothing`, from `dataset build
// --root-smoothing`), which generation applies to its trajectory: absent is 0, a number is
// itself, anything else an error that names the file.
TEST(Stages, RootSmoothingOfReadsTheModelsMetadata) {
  StageNetwork net;
  EXPECT_EQ(root_smoothing_of(net, "m.safetensors"), 0.0);
  net.extra_metadata["waymark_root_smoothing"] = "8";
  EXPECT_EQ(root_smoothing_of(net, "m.safetensors"), 8.0);
  net.extra_metadata["waymark_root_smoothing"] = "7.5";
  EXPECT_EQ(root_smoothing_of(net, "m.safetensors"), 7.5);
  for (const char* bad : {"eight", "8 frames", "-1", "99", ""}) {
    net.extra_metadata["waymark_root_smoothing"] = bad;
    try {
      (void)root_smoothing_of(net, "m.safetensors");
      ADD_FAILURE() << bad;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("m.safetensors: __metadata__.waymark_root_smoothing"), std::string::npos)
          << e.what();
    }
  }
}

TEST(Generate, GuidanceKeepsMilestonesNearTheGuideAndCutsObstacleFrames) {
  test::TempDir dir;
  const GuidanceFigures guided = guidance_run(dir / "guided", 0.25), free = guidance_run(dir / "free", 1.0);
  std::printf("  milestones to their guide path: guided %.3f m mean (%.3f max), unguided %.3f (%.3f); obstacle "
              "frames %.2f %% vs %.2f %%\n",
              guided.mean_m, guided.max_m, free.mean_m, free.max_m, guided.obstacle_pct, free.obstacle_pct);
  EXPECT_LT(guided.mean_m, 0.25);
  EXPECT_LT(guided.max_m, 0.75);
  EXPECT_GT(free.mean_m, 0.4);
  EXPECT_LT(guided.mean_m, 0.5 * free.mean_m);
  EXPECT_LT(guided.obstacle_pct, free.obstacle_pct);
}

// Two quiet runs of the cluttered room into dir/NAME with their flags; their report.json.
using NamedFlags = std::pair<std::string, std::string>;
std::pair<nlohmann::json, nlohmann::json> room_twice(const test::TempDir& dir, const NamedFlags& a, const NamedFlags& b) {
  std::array<nlohmann::json, 2> reports;
  int i = 0;
  for (const NamedFlags* r : {&a, &b}) {
    const CliRun c = run("-q " + gen_args(example("cluttered_room"), dir / r->first, r->second));
    EXPECT_EQ(c.rc, 0) << c.out;
    if (c.rc == 0) reports[static_cast<std::size_t>(i)] = nlohmann::json::parse(test::read_text(dir / r->first / "report.json"));
    ++i;
  }
  return {reports[0], reports[1]};
}

// Contact cleanup is on by default and `--raw` writes the network's motion: while walking the
// same root and upper body and other legs; while seated the pelvis is on the anchor; the
// cleaned feet slide less and hit less furniture (fixed seeds).
TEST(Generate, FootCleanupIsOnByDefaultAndRawTurnsItOff) {
  test::TempDir dir;
  const auto [a, b] = room_twice(dir, {"clean", "--samples 2 --seed 4"}, {"raw", "--samples 2 --seed 4 --raw"});
  EXPECT_EQ(a["options"]["foot_lock"], true);
  EXPECT_EQ(b["options"]["foot_lock"], false);
  double clean = 0, raw = 0;
  for (int s = 0; s < 2; ++s) {
    clean += a["samples"][s]["foot_sliding_cm"].get<double>();
    raw += b["samples"][s]["foot_sliding_cm"].get<double>();
  }
  std::printf("  foot sliding: cleaned %.3f, raw %.3f cm/frame\n", clean / 2, raw / 2);
  EXPECT_LT(clean, 0.95 * raw);
  double obstacle_clean = 0, obstacle_raw = 0;
  for (int s = 0; s < 2; ++s) {
    obstacle_clean += a["samples"][s]["pct_frames_obstacle"].get<double>();
    obstacle_raw += b["samples"][s]["pct_frames_obstacle"].get<double>();
  }
  std::printf("  obstacle frames: cleaned %.2f %%, raw %.2f %%\n", obstacle_clean / 2, obstacle_raw / 2);
  EXPECT_LT(obstacle_clean, obstacle_raw);
  const MotionClip c = read_bvh((dir / "clean/sample_000.bvh").string()).clip;
  const MotionClip r = read_bvh((dir / "raw/sample_000.bvh").string()).clip;
  const nlohmann::json side = nlohmann::json::parse(test::read_text(dir / "clean/sample_000.json"));
  const auto& w = side["labels"]["values"];
  ASSERT_EQ(c.frames.size(), r.frames.size());
  int legs_differ = 0, walking = 0;
  // The pelvis's move onto the anchor is smoothed over time (kAnchorMoveSigma, cut at 3 σ):
  // frames that far from any seated frame are walking frames the move does not reach.
  const long reach = static_cast<long>(3 * kAnchorMoveSigma);
  std::vector<long> seated;
  for (std::size_t t = 0; t < c.frames.size(); ++t)
    if (w[kSit][t].get<double>() + w[kLie][t].get<double>() >= 0.5) seated.push_back(static_cast<long>(t));
  auto near_seat = [&](std::size_t t) {
    for (long f : seated)
      if (std::abs(f - static_cast<long>(t)) <= reach) return true;
    return false;
  };
  for (std::size_t t = 0; t < c.frames.size(); ++t) {
    EXPECT_LT((c.frames[t].local[kSpine3] - r.frames[t].local[kSpine3]).norm(), 1e-4);
    legs_differ += (c.frames[t].local[kLeftKnee] - r.frames[t].local[kLeftKnee]).norm() > 1e-3;
    if (!near_seat(t)) {
      // Walking, the root stays where it was but for a lower pelvis where a leg is short.
      ++walking;
      const Eigen::Vector3d d = c.frames[t].root - r.frames[t].root;
      EXPECT_LT(std::hypot(d.x(), d.z()), 1e-4) << t;
      EXPECT_LE(d.y(), 1e-4) << t;
      EXPECT_GE(d.y(), -0.06 - 1e-4) << t;
    }
  }
  EXPECT_GT(walking, static_cast<int>(c.frames.size() / 3));
  EXPECT_GT(legs_differ, static_cast<int>(c.frames.size() / 10));
  // Seated, the pelvis is on the anchor: PE by the one rule is (about) zero.
  EXPECT_LT(a["samples"][0]["pe_cm"].get<double>(), 2.0);
}

// An infilling model trained on smoothed roots (ModelSet::root_smoothing, from its
// `waymark_root_smoothing`) gets a trajectory smoothed as much: the roots' frame-to-frame
// change of velocity falls, the legs' ends (start, anchor, end) stay where they were.
TEST(Generate, TrajectoryIsSmoothedAsTheInfillingModelsRootsWere) {
  ModelSet set = ModelSet::load(models());
  const Scene scene = load_scene(example("armchair"));
  GenerateOptions o;
  o.samples = 2;
  o.seed = 2;
  o.threads = 2;
  o.foot_lock = false;
  set.root_smoothing = 0;
  const GenerateResult plain = generate_motions(scene, set, o);
  set.root_smoothing = 8;
  const GenerateResult smooth = generate_motions(scene, set, o);
  ASSERT_EQ(plain.samples.size(), smooth.samples.size());
  for (std::size_t s = 0; s < plain.samples.size(); ++s) {
    const std::vector<Root>&a = plain.samples[s].roots, &b = smooth.samples[s].roots;
    ASSERT_EQ(a.size(), b.size());
    double ea = 0, eb = 0;
    for (std::size_t t = 2; t < a.size(); ++t) {
      ea += (a[t].position - 2 * a[t - 1].position + a[t - 2].position).squaredNorm();
      eb += (b[t].position - 2 * b[t - 1].position + b[t - 2].position).squaredNorm();
    }
    std::printf("  sample %zu: root acceleration energy %.3g plain, %.3g smoothed (cm²/frame⁴ summed)\n", s, 1e4 * ea,
                1e4 * eb);
    EXPECT_LT(eb, 0.5 * ea) << s;
    for (const GeneratedLeg& l : smooth.samples[s].legs)
      for (const int f : {l.first_frame, l.first_frame + l.frames - 1})
        EXPECT_LT((a[static_cast<std::size_t>(f)].position - b[static_cast<std::size_t>(f)].position).norm(), 1e-6)
            << s << " frame " << f;
  }
}

// The trajectory stage reads the caller's env and object grids where a leg has them
// (Leg::milestone_env, Leg::window_grids: bench/infill_real, on a features file's takes): the
// same values as the scene's give the same trajectory, and without an occupancy grid the stage
// leaves the per-frame env to the caller; other values give another trajectory.
TEST(Stages, TrajectoryStageReadsTheCallersEnvAndGrids) {
  const ModelSet set = ModelSet::load(models());
  // An empty 6 × 6 m room: every env value that the scene gives is the sensor's free space.
  const Aabb3 room{Eigen::Vector3d(-3, 0, -3), Eigen::Vector3d(3, 2, 3)};
  const OccupancyGrid empty = voxelize({}, grid_around(room, 0.1, 0.0, 2.0), 1);
  SceneFeatures with_scene;
  with_scene.occupancy = &empty;
  const SceneFeatures no_scene;
  // A walk of 2 m along x in 4 s: three milestones 60 frames apart.
  std::vector<Root> walk(2 * kSegment + 1);
  std::vector<ActionWeights> actions(walk.size());
  for (std::size_t f = 0; f < walk.size(); ++f) {
    walk[f].position = {-1.0 + 2.0 * static_cast<double>(f) / (2.0 * kSegment), 0.0};
    walk[f].facing = {1.0, 0.0};
    actions[f] = {};
    actions[f][kWalk] = 1.0;
  }
  auto leg = [&](double env_value, double grid_value) {
    Leg L;
    L.K = 3;
    L.anchor = {5.0, 5.0};
    for (int k = 0; k < 3; ++k) {
      const auto f = static_cast<std::size_t>(k * kSegment);
      L.milestones.push_back(walk[f]);
      L.milestone_states.push_back(state_vector(trajectory_window(walk, actions, f), {}));
      if (env_value >= 0) L.milestone_env.push_back(Vec::Constant(kEnvValues, env_value));
    }
    L.window_grids.assign(2, Vec::Constant(kObjectGridValues, grid_value));
    L.start = walk.front();
    L.goal = walk.back();
    return std::vector<Leg>{L};
  };
  GenerateOptions o;
  o.seed = 3;
  o.threads = 1;
  const Vec free_env = cylinder_sensor(empty, {walk[0].position, walk[0].facing, 0.0});
  ASSERT_EQ(free_env.size(), kEnvValues);
  ASSERT_LT((free_env - Vec::Constant(kEnvValues, free_env[0])).cwiseAbs().maxCoeff(), 1e-12);  // uniform
  std::vector<Leg> a = leg(-1, 0.0), b = leg(free_env[0], 0.0), c = leg(free_env[0] + 1.0, 0.0),
                   d = leg(free_env[0], 1.0);
  complete_trajectories(set.trajectory, a, StageContext{o, with_scene, nullptr});
  for (std::vector<Leg>* l : {&b, &c, &d}) complete_trajectories(set.trajectory, *l, StageContext{o, no_scene, nullptr});
  ASSERT_EQ(a[0].roots.size(), walk.size());
  EXPECT_EQ(a[0].env.size(), walk.size());
  EXPECT_TRUE(b[0].env.empty());  // no scene: the caller fills env
  auto apart = [&](const std::vector<Leg>& x) {
    double m = 0;
    for (std::size_t f = 0; f < walk.size(); ++f) m = std::max(m, (x[0].roots[f].position - a[0].roots[f].position).norm());
    return m;
  };
  EXPECT_LT(apart(b), 1e-9);
  EXPECT_GT(apart(c), 1e-4);  // another env
  EXPECT_GT(apart(d), 1e-4);  // another grid
}

// Seated feet only where they help (GenerateOptions::SeatedFeet::Auto, the default): per
// interaction, the motion is the one without the feet placed (Never), or the one with them
// placed under the knees (Always), or — where those still hit an obstacle — with one foot or
// both tucked 10 cm back nearer the seat (kSeatedKneeTucked in pipeline/generate.cpp); the
// chosen one hits the obstacles in no more of the task's frames than the others, and a
// placement is made only where that is strictly fewer than without one. In the bundled
// cluttered room and with a crate 75 cm in front of a dining chair (the benchmark's office,
// its other furniture left out) tucked feet hit less than both; with nothing but the seat in
// the scene (the armchair) the network's seated legs are kept. Measured with the shipped
// models (seed 1, 4 samples; obstacle frames as chosen / under the knees / the network's
// legs), 2026-12-23: the room, both feet tucked in samples 0 and 3 (20 / 24 / 23, 14 / 19 /
// 27), the right in 1 (40 / 58 / 57), the left in 2 (1 / 5 / 5) — before the tuck (2026-12-19)
// the network's legs were kept in three of the four; the chair and crate, both in 0 (27 / 32 /
// 221), the left in 1 (0 / 1 / 216), the right in 2 (40 / 41 / 127), under the knees in 3
// (0 / 0 / 180).
TEST(Generate, SeatedFeetArePlacedOnlyWhereTheyHitLessOfTheScene) {
  const ModelSet set = ModelSet::load(models());
  auto three = [&](const Scene& scene) {
    std::array<GenerateResult, 3> r;
    const GenerateOptions::SeatedFeet modes[3] = {GenerateOptions::SeatedFeet::Auto, GenerateOptions::SeatedFeet::Always,
                                                  GenerateOptions::SeatedFeet::Never};
    for (int m = 0; m < 3; ++m) {
      GenerateOptions o;
      o.samples = 4;
      o.seed = 1;
      o.threads = 2;
      o.seated_feet = modes[m];
      r[static_cast<std::size_t>(m)] = generate_motions(scene, set, o);
    }
    return r;
  };
  auto same_frames = [](const MotionClip& a, const MotionClip& b) {
    if (a.frames.size() != b.frames.size()) return false;
    for (std::size_t t = 0; t < a.frames.size(); ++t) {
      if (a.frames[t].root != b.frames[t].root) return false;
      for (std::size_t j = 0; j < a.frames[t].local.size(); ++j)
        if (a.frames[t].local[j] != b.frames[t].local[j]) return false;
    }
    return true;
  };
  const std::array<double, 2> under_knees = SeatedFeetOptions{}.knee_ahead;
  // Checks the three modes' samples in `scene`; returns how many were tucked (placed nearer
  // the seat) and hit strictly less than both other motions over the whole scene.
  auto check = [&](const Scene& scene) {
    const auto [aut, always, never] = three(scene);
    const SceneIndex index = build_scene_index(scene, 0.05, 2);
    const BodyProxy body = build_body_proxy(aut.samples[0].clip.skeleton);
    int tucked_better = 0;
    for (std::size_t s = 0; s < aut.samples.size(); ++s) {
      const GeneratedSample& a = aut.samples[s];
      EXPECT_EQ(a.tasks.size(), 1u);
      if (a.tasks.size() != 1) continue;
      const bool on = a.tasks[0].seated_feet;
      const std::array<double, 2> k = a.tasks[0].seated_knee_ahead;
      const bool tucked = on && k != under_knees;
      EXPECT_TRUE(always.samples[s].tasks[0].seated_feet);
      EXPECT_EQ(always.samples[s].tasks[0].seated_knee_ahead, under_knees);
      EXPECT_FALSE(never.samples[s].tasks[0].seated_feet);
      if (tucked) {
        for (int side = 0; side < 2; ++side) {
          // Each foot under its knee or tucked 10 cm short of the thigh's reach.
          const double ks = k[static_cast<std::size_t>(side)];
          EXPECT_TRUE(ks == under_knees[0] || std::abs(ks + 0.10) < 1e-12) << s << " " << ks;
        }
        EXPECT_FALSE(same_frames(a.clip, always.samples[s].clip)) << s;
        EXPECT_FALSE(same_frames(a.clip, never.samples[s].clip)) << s;
      } else {
        EXPECT_TRUE(same_frames(a.clip, (on ? always : never).samples[s].clip)) << s;
      }
      auto hits = [&](const GeneratedSample& g) {
        PenetrationOptions po;
        po.depth = po.volume = po.contacts = false;
        po.threads = 2;
        po.frame_target = frame_targets(g, aut.plans[static_cast<std::size_t>(g.plan)]);
        const PenetrationReport rep = check_penetration(index, g.clip, body, {}, po);
        return std::count_if(rep.frames.begin(), rep.frames.end(), [](const FramePenetration& f) { return f.obstacle_ratio > 0; });
      };
      const long mine = hits(a), with = hits(always.samples[s]), without = hits(never.samples[s]);
      std::printf("  sample %zu: obstacle frames %ld as chosen, under the knees %ld, network's legs %ld -> %s %.2f %.2f\n",
                  s, mine, with, without, on ? "placed" : "kept", on ? k[0] : 0.0, on ? k[1] : 0.0);
      // The judge counts only the objects within reach of the seat (SeatedFeetJudge): there a
      // placement must hit strictly less; over the whole scene it hits no more (a tie happens:
      // 18 vs 18 frames in sample 3 with the sampler of 2026-12-19).
      EXPECT_LE(mine, with) << s;
      EXPECT_LE(mine, without) << s;
      tucked_better += tucked && mine < with && mine < without;
    }
    return tucked_better;
  };
  {
    EXPECT_GT(check(load_scene(example("cluttered_room"))), 0);
  }
  {
    test::TempDir dir;
    const std::string meshes = (test::source_dir() / "examples/meshes").string();
    test::write_text(dir / "s.json", R"({"waymark_scene": 1, "objects": [
      {"name": "chair", "mesh": ")" + meshes + R"(/chair.obj", "position": [0.9, 0, 1.0], "target": true, "action": "sit"},
      {"name": "crate", "mesh": ")" + meshes + R"(/box_small.obj", "position": [1.2, 0, 2.0]}],
      "start": {"position": [0.1, 4.2], "facing_deg": 180}, "end": {"position": [2.7, 3.4]}})");
    EXPECT_GT(check(load_scene(dir / "s.json")), 0);  // the crate is hit less with the feet tucked
  }
  {
    const Scene armchair = load_scene(example("armchair"));
    ASSERT_EQ(armchair.objects.size(), 1u);
    const auto [aut, always, never] = three(armchair);
    bool differs = false;
    for (std::size_t s = 0; s < aut.samples.size(); ++s) {
      EXPECT_FALSE(aut.samples[s].tasks[0].seated_feet);
      EXPECT_TRUE(same_frames(aut.samples[s].clip, never.samples[s].clip)) << s;
      differs = differs || !same_frames(always.samples[s].clip, never.samples[s].clip);
    }
    EXPECT_TRUE(differs);  // the placement does move seated legs
  }
}

// Path guidance (beyond the paper, on by default): the planned path also guides trajectory
// completion and walking roots are pushed out of the obstacles' inflation. Against the paper's
// milestones-only guidance (fixed seeds, cluttered room) the roots keep closer to the path
// and the body hits the furniture in under half as many frames. Measured with the shipped
// models (seed 3, 8 samples; 2026-12-18): obstacle frames 6.3 % vs 16.2 %, roots 0.17 m vs 0.21 m
// from the path.
TEST(Generate, PathGuidanceKeepsRootsNearThePathAndHalvesObstacleFrames) {
  test::TempDir dir;
  const auto [a, b] = room_twice(dir, {"path", "--samples 4 --seed 3"}, {"paper", "--samples 4 --seed 3 --milestones-only"});
  EXPECT_EQ(a["options"]["path_guidance"], true);
  EXPECT_EQ(b["options"]["path_guidance"], false);
  auto figures = [&](const char* name, const nlohmann::json& rep) {
    double obstacle = 0, dist = 0;
    int n = 0;
    for (int i = 0; i < 4; ++i) {
      obstacle += rep["samples"][i]["pct_frames_obstacle"].get<double>() / 4;
      char file[32];
      std::snprintf(file, sizeof file, "sample_%03d.json", i);
      const nlohmann::json m = nlohmann::json::parse(test::read_text(dir / name / file));
      for (std::size_t l = 0; l < m["legs"].size(); ++l) {
        const int first = m["legs"][l]["first_frame"].get<int>(), frames = m["legs"][l]["frames"].get<int>();
        for (int t = first; t < first + frames; t += 5) {
          const auto& r = m["root"][static_cast<std::size_t>(t)];
          dist += distance_to_path(r[0].get<double>(), r[1].get<double>(), m["legs"][l]["guide_path"]);
          ++n;
        }
      }
    }
    return std::make_pair(obstacle, dist / std::max(n, 1));
  };
  const auto [obstacle_path, dist_path] = figures("path", a);
  const auto [obstacle_paper, dist_paper] = figures("paper", b);
  std::printf("  obstacle frames %.2f %% (milestones only %.2f %%); roots to the path %.3f m (%.3f m)\n", obstacle_path,
              obstacle_paper, dist_path, dist_paper);
  EXPECT_LT(obstacle_path, 0.5 * obstacle_paper);
  EXPECT_LT(dist_path, dist_paper);
}

// A sample's own guide (GenerateOptions::path_jitter): a smooth sideways wander from the A*
// path, its ends in place, never into the inflated map — next to a wall it keeps to the free
// side — the same for the same seed and stream, different across streams.
TEST(Generate, AWanderingGuidePathStaysInFreeSpaceAndKeepsItsEnds) {
  InflatedMap map;
  map.map.geom.origin = Eigen::Vector2d(-1.013, -1.017);  // points off the cell corners
  map.map.geom.cell = 0.05;
  map.map.geom.width = 120;  // x -1 .. 5
  map.map.geom.height = 60;  // z -1 .. 2
  map.map.blocked.assign(map.map.geom.size(), 0);
  // Inflation of a wall: blocked for z >= 0.2 over x 1.5 .. 2.5.
  for (int row = 0; row < map.map.geom.height; ++row)
    for (int col = 0; col < map.map.geom.width; ++col) {
      const Eigen::Vector2d c = map.map.geom.centre(col, row);
      if (c.y() >= 0.2 && c.x() >= 1.5 && c.x() <= 2.5) map.map.blocked[map.map.geom.index(col, row)] = 1;
    }
  const std::vector<Eigen::Vector2d> path = {{0, 0}, {4, 0}};
  double sum_peak = 0;
  int toward_wall = 0;
  for (std::uint64_t stream = 0; stream < 40; ++stream) {
    const std::vector<Eigen::Vector2d> w = wander_path(path, map, 0.3, 9, stream);
    ASSERT_GE(w.size(), 3u);
    EXPECT_EQ(w.front(), path.front());
    EXPECT_EQ(w.back(), path.back());
    EXPECT_EQ(w, wander_path(path, map, 0.3, 9, stream));
    double peak = 0;
    for (const auto& p : w) {
      const Eigen::Vector2i c = map.map.geom.cell_of(p);
      EXPECT_FALSE(map.map.is_blocked(c.x(), c.y())) << p.transpose();
      EXPECT_NEAR(p.x(), std::clamp(p.x(), 0.0, 4.0), 1e-9);
      peak = std::max(peak, std::abs(p.y()));
      // Beside the wall the wander toward it stops short of its inflation (less the margin).
      if (p.x() > 1.6 && p.x() < 2.4) {
        EXPECT_LE(p.y(), 0.2 - kWanderMargin + 1e-9);
      }
      if (p.x() > 1.6 && p.x() < 2.4 && p.y() > 0.1) ++toward_wall;
    }
    // Flat at the ends: within 10 cm of either end the path is within 1 cm of the A* line.
    for (const auto& p : w)
      if (p.x() < 0.1 || p.x() > 3.9) {
        EXPECT_LT(std::abs(p.y()), 0.01) << p.transpose();
      }
    sum_peak += peak;
  }
  std::printf("  mean peak wander %.3f m over 40 streams\n", sum_peak / 40);
  EXPECT_GT(sum_peak / 40, 0.1);
  EXPECT_LT(sum_peak / 40, 0.5);
  EXPECT_GT(toward_wall, 0);  // some wander toward the wall, as far as it may
  EXPECT_EQ(wander_path(path, map, 0.0, 9, 1), path);  // no jitter: the A* path
  EXPECT_EQ(wander_path({{0, 0}, {0.5, 0}}, map, 0.3, 9, 1), (std::vector<Eigen::Vector2d>{{0, 0}, {0.5, 0}}));
}

// In free space the wander is the whole bump of its draw, however short the leg: a 2.5 m leg
// with jitter 1 m wanders up to its amplitude (a fixed cap on the slope held such bumps to
// ⅝ m at the middle, so a wider jitter hardly widened the samples' spread).
TEST(Generate, AWanderInFreeSpaceIsTheWholeBump) {
  InflatedMap map;
  map.map.geom.origin = Eigen::Vector2d(-3.013, -3.017);
  map.map.geom.cell = 0.05;
  map.map.geom.width = 180;
  map.map.geom.height = 120;  // z -3 .. 3: room for a bump of 1.6 m either side
  map.map.blocked.assign(map.map.geom.size(), 0);
  const std::vector<Eigen::Vector2d> path = {{0, 0}, {2.5, 0}};
  int whole = 0, large = 0;
  for (std::uint64_t stream = 0; stream < 40; ++stream) {
    const double amplitude = 1.0 * counter_normal(9, stream, 0),
                 skew = std::clamp(counter_normal(9, stream, 1), -1.5, 1.5);
    double want = 0;
    for (int i = 0; i <= 100; ++i) {
      const double u = i / 100.0;
      want = std::max(want, std::abs(amplitude) * std::pow(std::sin(M_PI * u), 2) * (1.0 + 0.5 * skew * (2.0 * u - 1.0)));
    }
    if (want + kWanderMargin > 2.9) continue;
    const std::vector<Eigen::Vector2d> w = wander_path(path, map, 1.0, 9, stream);
    double peak = 0;
    for (const auto& p : w) peak = std::max(peak, std::abs(p.y()));
    EXPECT_NEAR(peak, want, 0.02 + 0.02 * want) << "stream " << stream << ", amplitude " << amplitude;
    whole += std::abs(peak - want) <= 0.02 + 0.02 * want;
    large += want > 0.8;
  }
  EXPECT_GE(whole, 35);
  EXPECT_GE(large, 5);  // the draws include bumps wider than the old cap
}

// A room 8 × 6 m with a crate on each side of a 4 m path, 0.25 m clear of it: every large
// bump is held back to almost nothing, so the wander goes round the far side of the crate
// on its side (a detour). With the crates reaching the room's walls there is no far side;
// with a wall 0.66 m beyond each crate the far side is a gap the body fits through with
// under 0.12 m to spare: in both the path stays between the crates.
enum class FarSide { Open, None, Narrow };
InflatedMap crates_beside_a_path(FarSide far) {
  WalkableMap w;
  w.geom.origin = Eigen::Vector2d(-2.0, -3.0);
  w.geom.cell = 0.05;
  w.geom.width = 160;
  w.geom.height = 120;
  w.blocked.assign(w.geom.size(), 0);
  for (int row = 0; row < w.geom.height; ++row)
    for (int col = 0; col < w.geom.width; ++col) {
      const Eigen::Vector2d c = w.geom.centre(col, row);
      const double side = std::abs(c.y());
      const bool crate = c.x() > 1.4 && c.x() < 2.6 && side > 0.5 && (far == FarSide::None || side < 1.2);
      const bool wall = far == FarSide::Narrow && side > 1.2 + 0.66;
      w.blocked[w.geom.index(col, row)] = crate || wall;
    }
  return inflate(w, 0.25);
}

TEST(Generate, AWanderHeldBackByAnObstacleGoesRoundItsFarSide) {
  const InflatedMap map = crates_beside_a_path(FarSide::Open), walls = crates_beside_a_path(FarSide::None),
                    narrow = crates_beside_a_path(FarSide::Narrow);
  const std::vector<Eigen::Vector2d> path = {{0, 0}, {4, 0}};
  auto free_at = [](const InflatedMap& m, const Eigen::Vector2d& q) {
    const Eigen::Vector2i c = m.map.geom.cell_of(q);
    return m.map.geom.contains(q) && !m.map.is_blocked(c.x(), c.y());
  };
  auto between_the_crates = [](const std::vector<Eigen::Vector2d>& w, std::uint64_t stream) {
    for (const auto& p : w) {
      if (p.x() > 1.4 && p.x() < 2.6) {
        EXPECT_LT(std::abs(p.y()), 0.5) << "stream " << stream;
      }
    }
  };
  int detours = 0, tried = 0;
  for (std::uint64_t stream = 0; stream < 30; ++stream) {
    if (std::abs(counter_normal(4, stream, 0)) < 0.6) continue;  // a small bump may pass between the crates
    ++tried;
    const std::vector<Eigen::Vector2d> w = wander_path(path, map, 1.0, 4, stream);
    ASSERT_GE(w.size(), 2u);
    EXPECT_EQ(w.front(), path.front());
    EXPECT_EQ(w.back(), path.back());
    double far = 0;
    for (const auto& p : w) {
      EXPECT_TRUE(free_at(map, p)) << "stream " << stream << " at " << p.transpose();
      if (p.x() > 1.4 && p.x() < 2.6) far = std::max(far, std::abs(p.y()));
    }
    EXPECT_LE(path_length(w), 1.8 * 4.0 + 1e-9);
    // Round the far side: past the crate (1.2 m) and its body radius.
    detours += far > 1.2 + 0.25;
    between_the_crates(wander_path(path, walls, 1.0, 4, stream), stream);
    between_the_crates(wander_path(path, narrow, 1.0, 4, stream), stream);
  }
  EXPECT_GE(tried, 10);
  EXPECT_GE(detours, tried - 1);
}

// Best of N: --keep K writes the K best of the samples drawn, ranked (successful first, then
// obstacle frames + 5 × foot sliding), each the very motion the plain run drew.
TEST(Generate, KeepWritesTheBestSamplesOfTheBatchRanked) {
  test::TempDir dir;
  const auto [all, best] =
      room_twice(dir, {"all", "--samples 4 --steps 4 --seed 5"}, {"best", "--samples 4 --steps 4 --seed 5 --keep 2"});
  ASSERT_EQ(best["samples"].size(), 2u);
  EXPECT_EQ(best["options"]["keep"], 2);
  EXPECT_TRUE(all["options"]["keep"].is_null());
  EXPECT_FALSE(fs::exists(dir / "best/sample_002.bvh"));
  auto key = [](const nlohmann::json& s) {
    return std::make_pair(!s["success"].get<bool>(),
                          s["pct_frames_obstacle"].get<double>() + 5.0 * s["foot_sliding_cm"].get<double>());
  };
  std::vector<std::pair<bool, double>> keys;
  for (const auto& s : all["samples"]) keys.push_back(key(s));
  std::vector<std::pair<bool, double>> sorted = keys;
  std::sort(sorted.begin(), sorted.end());
  for (std::size_t k = 0; k < 2; ++k) {
    const nlohmann::json& s = best["samples"][k];
    const int drawn = s["drawn"].get<int>();
    EXPECT_EQ(s["sample"], k);
    EXPECT_NEAR(key(s).second, sorted[k].second, 1e-2) << k;  // the k-th best of the batch
    char a[32], b[32];
    std::snprintf(a, sizeof a, "sample_%03zu.bvh", k);
    std::snprintf(b, sizeof b, "sample_%03d.bvh", drawn);
    EXPECT_EQ(test::read_text(dir / "best" / a), test::read_text(dir / "all" / b)) << k;
  }
}

TEST(Generate, ArmchairSamplesHaveTheMilestoneFrameStructureAndReachTheSeat) {
  test::TempDir dir;
  const CliRun r = run(gen_args(example("armchair"), dir / "out", "--samples 2 --seed 3"));
  ASSERT_EQ(r.rc, 0) << r.out;
  const nlohmann::json report = nlohmann::json::parse(test::read_text(dir / "out/report.json"));
  ASSERT_EQ(report["samples"].size(), 2u);
  for (const char* f : {"sample_000.bvh", "sample_000.json", "sample_001.bvh", "sample_001.json", "report.json",
                        "frames.csv", "plan.svg"})
    EXPECT_TRUE(fs::exists(dir / "out" / f)) << f;
  for (int s = 0; s < 2; ++s) {
    const nlohmann::json& sj = report["samples"][static_cast<std::size_t>(s)];
    const nlohmann::json motion =
        nlohmann::json::parse(test::read_text(dir / "out" / ("sample_00" + std::to_string(s) + ".json")));
    // Each leg is 60 (K − 1) + 1 frames; legs share their boundary frame.
    std::size_t total = 0;
    ASSERT_EQ(motion["legs"].size(), 2u);  // the scene has an end point: approach and leave
    for (const auto& leg : motion["legs"]) {
      const std::size_t K = leg["milestones"].size();
      EXPECT_GE(K, 3u);
      EXPECT_LE(K, 19u);
      EXPECT_EQ(leg["frames"].get<std::size_t>(), 60 * (K - 1) + 1);
      total += leg["frames"].get<std::size_t>();
    }
    total -= 1;
    EXPECT_EQ(motion["frames"].get<std::size_t>(), total);
    EXPECT_EQ(sj["frames"].get<std::size_t>(), total);
    EXPECT_EQ(motion["milestone_frames"].front().get<int>(), 0);
    EXPECT_EQ(motion["milestone_frames"].back().get<std::size_t>(), total - 1);
    // The BVH reads back with that many frames and only finite values.
    const BvhImport b = read_bvh(dir / "out" / ("sample_00" + std::to_string(s) + ".bvh"));
    ASSERT_EQ(b.clip.frames.size(), total);
    for (const auto& f : b.clip.frames) {
      ASSERT_TRUE(f.root.allFinite());
      for (const auto& m : f.local) ASSERT_TRUE(m.allFinite());
    }
    // The body reaches the seat: at the goal-pose frame the written motion's root is on the
    // anchor (the hierarchy pins it there), and by the one success rule of motion/metrics.h
    // (root within 30 cm of the anchor at the middle of the interaction, interaction weight
    // up and down again) the sample succeeds.
    const GlobalPose at = forward_kinematics(
        b.clip.skeleton, b.clip.frames[motion["interaction_frame"].get<std::size_t>()]);
    const Root seat_root = root_of(at);
    const auto& goal = motion["interaction_goal"]["position"];
    EXPECT_LT((seat_root.position - Eigen::Vector2d(goal[0].get<double>(), goal[2].get<double>())).norm(), 0.25)
        << sj.dump();
    EXPECT_TRUE(sj["success"].get<bool>()) << sj.dump();
    EXPECT_LT(sj["pe_cm"].get<double>(), kSuccessRadiusCm) << sj.dump();
    EXPECT_LT(sj["re_deg"].get<double>(), 30.0) << sj.dump();
  }
  // K comes from the A* path: the approach leg has the plan's guide milestones, the leaving
  // leg those plus the 2 of the interaction hold.
  ASSERT_EQ(run("plan " + example("armchair") + " -o " + (dir / "plan").string()).rc, 0);
  const nlohmann::json plan = nlohmann::json::parse(test::read_text(dir / "plan/plan.json"));
  const nlohmann::json m0 = nlohmann::json::parse(test::read_text(dir / "out/sample_000.json"));
  EXPECT_EQ(m0["legs"][0]["milestones"].size(), plan["legs"][0]["milestones"].size());
  EXPECT_EQ(m0["legs"][1]["milestones"].size(), plan["legs"][1]["milestones"].size() + 2);
  const std::string csv = test::read_text(dir / "out/frames.csv");
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'),
            static_cast<long>(1 + report["samples"][0]["frames"].get<std::size_t>() +
                              report["samples"][1]["frames"].get<std::size_t>()));
  const std::string svg = test::read_text(dir / "out/plan.svg");
  EXPECT_NE(svg.find("<title>sample 1</title>"), std::string::npos);
  EXPECT_NE(svg.find(">sample 1</text>"), std::string::npos);  // the legend names every sample

  // --start-pose: the first frame is that pose (here frame 40 of sample 1), placed at the start
  // (--raw: the contact cleanup may plant a foot of it that was mid-step).
  const CliRun r2 = run(gen_args(example("armchair"), dir / "out2",
                                 "--raw --start-pose " + (dir / "out/sample_001.bvh").string() + ":40"));
  ASSERT_EQ(r2.rc, 0) << r2.out;
  const MotionClip src = read_bvh(dir / "out/sample_001.bvh").clip, got = read_bvh(dir / "out2/sample_000.bvh").clip;
  const GlobalPose a = forward_kinematics(src.skeleton, src.frames[40]),
                   b = forward_kinematics(got.skeleton, got.frames[0]);
  // Bone lengths come from each sample's own joints, so compare what the pose is: the pelvis
  // height and every joint's rotation in its root frame.
  EXPECT_NEAR(a.position[kPelvis].y(), b.position[kPelvis].y(), 0.005);
  const Eigen::Matrix3d ya = yaw_matrix(root_of(a).facing_deg()), yb = yaw_matrix(root_of(b).facing_deg());
  for (int j = 0; j < kJoints; ++j) {
    const auto ju = static_cast<std::size_t>(j);
    EXPECT_LT((ya.transpose() * a.rotation[ju] - yb.transpose() * b.rotation[ju]).norm(), 0.05) << j;
  }
  EXPECT_NE(run(gen_args(example("armchair"), dir / "out3",
                         "--start-pose " + (dir / "out/sample_001.bvh").string() + ":99999"))
                .rc,
            0);
}

// --spacing sets the guide milestones' spacing as `plan --spacing` does: the approach leg
// takes the plan's milestones at that spacing (more of them at the default 1.0 m than at the
// paper's 1.5 m), and a spacing the planner cannot use is refused.
TEST(Generate, SpacingSetsTheGuideMilestonesAsPlanDoes) {
  test::TempDir dir;
  ASSERT_EQ(run("-q plan " + example("cluttered_room") + " -o " + (dir / "p15").string() + " --spacing 1.5").rc, 0);
  ASSERT_EQ(run("-q plan " + example("cluttered_room") + " -o " + (dir / "p10").string()).rc, 0);
  const nlohmann::json p15 = nlohmann::json::parse(test::read_text(dir / "p15/plan.json"));
  const nlohmann::json p10 = nlohmann::json::parse(test::read_text(dir / "p10/plan.json"));
  ASSERT_GT(p10["legs"][0]["milestones"].size(), p15["legs"][0]["milestones"].size());
  for (const auto& [name, plan] : {std::pair{"g15", &p15}, std::pair{"g10", &p10}}) {
    const std::string extra = std::string("--samples 1 --steps 2 --path-jitter 0") +
                              (std::string(name) == "g15" ? " --spacing 1.5" : "");
    const CliRun r = run("-q " + gen_args(example("cluttered_room"), dir / name, extra));
    ASSERT_EQ(r.rc, 0) << r.out;
    const nlohmann::json m = nlohmann::json::parse(test::read_text(dir / name / "sample_000.json"));
    EXPECT_EQ(m["legs"][0]["milestones"].size(), (*plan)["legs"][0]["milestones"].size()) << name;
  }
  const CliRun bad = run("-q " + gen_args(example("cluttered_room"), dir / "bad", "--spacing 0.1"));
  EXPECT_NE(bad.rc, 0);
  EXPECT_NE(bad.out.find("--spacing"), std::string::npos) << bad.out;
  EXPECT_FALSE(fs::exists(dir / "bad"));
}

// A chain (issue 15): the bundled chain room starts seated on the chair, lies on the bed,
// sits on the sofa and walks to the end. Every task is reached in every sample; the joins
// between tasks move like the rest of the motion (no root faster than people walk: SAMP's
// roots never exceed 1.2 m/s; these 3 samples: ≤ 1.8 m/s, a brisk walk) and hit obstacles no more than
// the walking frames do; each task's object is the target only during its own frames.
TEST(Generate, AChainStartsSeatedReachesEveryTaskAndJoinsItsLegsSmoothly) {
  test::TempDir dir;
  const CliRun r = run(gen_args(example("chain_room"), dir / "out", "--samples 3 --seed 1"));
  ASSERT_EQ(r.rc, 0) << r.out;
  const nlohmann::json report = nlohmann::json::parse(test::read_text(dir / "out/report.json"));
  const std::string csv = test::read_text(dir / "out/frames.csv");
  std::vector<std::vector<std::string>> rows;
  {
    std::istringstream in(csv);
    std::string line;
    std::getline(in, line);
    EXPECT_NE(line.find(",walking,task"), std::string::npos) << line;
    while (std::getline(in, line)) {
      std::vector<std::string> cells;
      std::stringstream ls(line);
      std::string c;
      while (std::getline(ls, c, ',')) cells.push_back(c);
      if (line.back() == ',') cells.push_back("");
      rows.push_back(cells);
    }
  }
  double join_hits = 0, join_frames = 0, walk_hits = 0, walk_frames = 0;
  for (int s = 0; s < 3; ++s) {
    SCOPED_TRACE(s);
    const nlohmann::json& sj = report["samples"][static_cast<std::size_t>(s)];
    const std::string name = "sample_00" + std::to_string(s);
    const nlohmann::json motion = nlohmann::json::parse(test::read_text(dir / "out" / (name + ".json")));
    EXPECT_TRUE(sj["success"].get<bool>()) << sj["tasks"].dump();
    ASSERT_EQ(sj["tasks"].size(), 3u);
    const std::vector<std::pair<std::string, std::string>> want = {{"start", "chair"}, {"0", "bed"}, {"1", "sofa"}};
    for (std::size_t t = 0; t < 3; ++t) {
      const nlohmann::json& task = sj["tasks"][t];
      EXPECT_EQ(task["task"], want[t].first);
      EXPECT_EQ(task["object"], want[t].second);
      EXPECT_TRUE(task["success"].get<bool>()) << task.dump();
      EXPECT_LT(task["pe_cm"].get<double>(), kSuccessRadiusCm) << task.dump();
    }
    EXPECT_EQ(sj["tasks"][1]["action"], "lie");
    // The legs: leave the chair, approach the bed, leave it, approach the sofa, leave it.
    ASSERT_EQ(sj["legs"].size(), 5u);
    const BvhImport b = read_bvh(dir / "out" / (name + ".bvh"));
    const std::vector<GlobalPose> poses = forward_kinematics(b.clip);
    const std::vector<Root> roots = roots_of(poses);
    ASSERT_EQ(roots.size(), motion["frame_task"].size());
    // Seated at the start: the first frame sits, its pelvis on the chair's anchor.
    const auto& labels = motion["labels"];
    const std::size_t sit = static_cast<std::size_t>(
        std::find(labels["names"].begin(), labels["names"].end(), "sit") - labels["names"].begin());
    EXPECT_GT(labels["values"][sit][0].get<double>(), 0.7);
    const auto& a0 = sj["tasks"][0]["anchor"]["position"];
    EXPECT_LT((poses[0].position[kPelvis] - Eigen::Vector3d(a0[0], a0[1], a0[2])).norm(), 0.1);
    // No root faster than a brisk walk, joins included.
    double fastest = 0;
    for (std::size_t f = 1; f < roots.size(); ++f)
      fastest = std::max(fastest, (roots[f].position - roots[f - 1].position).norm() * b.clip.fps);
    EXPECT_LT(fastest, 2.0);
    // Joins: the frames around the start of each approach after a task (the transitions'
    // midpoints) against the walking frames elsewhere.
    std::vector<int> joins;
    for (const auto& leg : sj["legs"])
      if (leg["name"] == "approach" && leg["first_frame"].get<int>() > 0) joins.push_back(leg["first_frame"]);
    EXPECT_EQ(joins.size(), 2u);
    // No jump in the pose at a join: the largest joint move from one frame to the next there
    // is no larger than on the other walking frames.
    double join_move = 0, walk_move = 0;
    for (std::size_t f = 1; f < poses.size(); ++f) {
      double m = 0;
      for (int j = 0; j < kJoints; ++j)
        m = std::max(m, (poses[f].position[static_cast<std::size_t>(j)] - poses[f - 1].position[static_cast<std::size_t>(j)]).norm());
      bool at_join = false;
      for (int j : joins) at_join = at_join || std::abs(static_cast<int>(f) - j) <= 5;
      const double w = labels["values"][sit][f].get<double>() + labels["values"][sit + 1][f].get<double>();  // sit + lie
      if (at_join)
        join_move = std::max(join_move, m);
      else if (w < 0.1)
        walk_move = std::max(walk_move, m);
    }
    std::printf("  sample %d: largest joint move per frame %.3f m at the joins, %.3f m on other frames neither seated nor lying\n", s,
                join_move, walk_move);
    EXPECT_LE(join_move, walk_move);
    std::size_t first_row = 0;
    while (first_row < rows.size() && rows[first_row][0] != std::to_string(s)) ++first_row;
    for (std::size_t f = 0; f < roots.size(); ++f) {
      const std::vector<std::string>& row = rows[first_row + f];
      ASSERT_EQ(row.size(), 15u);
      EXPECT_EQ(row[14], motion["frame_task"][f].get<std::string>());
      const bool hit = std::stod(row[11]) > 0;  // obstacle_ratio: every object but this frame's target
      bool near_join = false;
      for (int j : joins) near_join = near_join || std::abs(static_cast<int>(f) - j) <= 15;
      if (near_join) {
        join_hits += hit;
        ++join_frames;
      } else if (row[13] == "1") {
        walk_hits += hit;
        ++walk_frames;
      }
      // Lying on the bed, the bed is the target: inside it counts as target depth, not as an obstacle.
      if (motion["frame_task"][f] == "0" && row[7] == "bed") {
        EXPECT_EQ(std::stod(row[11]), 0.0) << f;
      }
    }
  }
  ASSERT_GT(walk_frames, 0);
  EXPECT_LE(join_hits / join_frames, walk_hits / walk_frames + 0.01)
      << join_hits << "/" << join_frames << " join frames, " << walk_hits << "/" << walk_frames << " walking frames";
  // The view shows the task timeline; check reads the tasks back from the sidecar.
  ASSERT_EQ(run("view " + (dir / "out").string()).rc, 0);
  EXPECT_NE(test::read_text(dir / "out/view.html").find("\"object\":\"sofa\""), std::string::npos);
  const CliRun c = run("check " + example("chain_room") + " " + (dir / "out/sample_000.bvh").string() + " --json");
  ASSERT_EQ(c.rc, 0) << c.out;
  EXPECT_NEAR(nlohmann::json::parse(c.out)["pct_frames_obstacle"].get<double>(),
              report["samples"][0]["pct_frames_obstacle"].get<double>(), 0.5);
}

TEST(Generate, SameSeedGivesByteIdenticalOutputsOnOneAndTwoThreads) {
  test::TempDir dir;
  ASSERT_EQ(run("--threads 1 " + gen_args(example("bed"), dir / "a", "--seed 7")).rc, 0);
  ASSERT_EQ(run("--threads 2 " + gen_args(example("bed"), dir / "b", "--seed 7")).rc, 0);
  ASSERT_EQ(run("--threads 2 " + gen_args(example("bed"), dir / "c", "--seed 8")).rc, 0);
  for (const char* f : {"sample_000.bvh", "sample_000.json", "frames.csv", "plan.svg"})
    EXPECT_EQ(test::read_text(dir / "a" / f), test::read_text(dir / "b" / f)) << f;
  EXPECT_NE(test::read_text(dir / "a/sample_000.bvh"), test::read_text(dir / "c/sample_000.bvh"));
  // report.json differs only in its timings.
  auto strip = [](nlohmann::json j) {
    j.erase("timings_ms");
    return j.dump();
  };
  EXPECT_EQ(strip(nlohmann::json::parse(test::read_text(dir / "a/report.json"))),
            strip(nlohmann::json::parse(test::read_text(dir / "b/report.json"))));
}

// The scene's floor height is honoured end to end: the same room raised by 0.3 m with
// "floor": 0.3 gives the same motion 0.3 m higher and the same report. (Not bit for bit:
// the raised meshes' coordinates round differently in the voxel grids, which moves the
// features by float rounding; measured: joints within 0.5 cm, penetrating frames within
// 0.5 points. Before the floor was honoured the raised motion stood 0.3 m too low.)
TEST(Generate, ARaisedFloorGivesTheSameMotionHigherAndTheSameReport) {
  test::TempDir dir;
  const std::string chair = (test::source_dir() / "examples/meshes/armchair.obj").string();
  test::write_text(dir / "crate.obj", test::box_obj(-0.3, 0, -0.3, 0.3, 0.6, 0.3));
  auto scene = [&](double floor) {
    const std::string y = std::to_string(floor);
    return R"({"waymark_scene": 1, "floor": )" + y + R"(, "objects": [
        {"name": "armchair", "mesh": ")" + chair + R"(", "position": [0, )" + y + R"(, 0], "target": true},
        {"name": "crate", "mesh": "crate.obj", "position": [1.2, )" + y + R"(, 2.0]}],
        "start": {"position": [0.5, 3.5], "facing_deg": 180}, "end": {"position": [2.5, 1.5]}})";
  };
  test::write_text(dir / "low.json", scene(0.0));
  test::write_text(dir / "high.json", scene(0.3));
  // The network's motion (--raw) is the same 0.3 m higher to within rounding (median 2.4 mm,
  // worst 9.7 mm: the voxels of the raised scene differ slightly); the contact cleanup decides
  // by thresholds (ankle height, speed), so a millimetre can move a plant by a frame and the
  // leg's IK with it: some frames differ more (measured: 17 of 481 with GCC -O3, 28 with clang
  // -O1 under ASan; 39, then 108 since the action labels the plan knows changed this seed's
  // motion; 149 with the infilling model of 2026-12-18, whose gait the plant thresholds cut
  // more often: the plants shift by a frame, the report's sliding 0.268 against 0.262), the
  // rest must not, and the report's figures agree (below). At the paper's milestone spacing
  // (1.5 m), where these were measured: at the default 1.0 m this seed's legs have more
  // milestones and the raw motion's rounding grows to 2.5 cm at worst. With ankle labels from
  // the stride (the default) a millimetre can move a strike, and so a label, by a frame too:
  // that raw motion differs by more than 2 cm on 7 of 481 frames (worst 3.0 cm); with the
  // trajectory stage's labels only rounding is left.
  const std::vector<std::string> runs = {"--raw --ankle-labels trajectory", "--raw", ""};
  for (std::size_t r = 0; r < runs.size(); ++r) {
    const std::string& flags = runs[r];
    const std::string tag = r == 0 ? "-raw-trajectory" : r == 1 ? "--raw" : "";
    const fs::path lo = dir / ("low" + tag), hi = dir / ("high" + tag);
    ASSERT_EQ(run(gen_args((dir / "low.json").string(), lo, std::string("--seed 4 -q --steps 4 --spacing 1.5 ") + flags)).rc, 0);
    ASSERT_EQ(run(gen_args((dir / "high.json").string(), hi, std::string("--seed 4 -q --steps 4 --spacing 1.5 ") + flags)).rc, 0);
    const MotionClip a = read_bvh(lo / "sample_000.bvh").clip, b = read_bvh(hi / "sample_000.bvh").clip;
    ASSERT_EQ(a.frames.size(), b.frames.size());
    const std::vector<GlobalPose> pa = forward_kinematics(a), pb = forward_kinematics(b);
    double worst = 0;
    std::size_t off = 0;
    for (std::size_t t = 0; t < pa.size(); ++t) {
      double frame_worst = 0;
      for (int j = 0; j < kJoints; ++j) {
        const auto ju = static_cast<std::size_t>(j);
        frame_worst = std::max(frame_worst, (pb[t].position[ju] - pa[t].position[ju] - Eigen::Vector3d(0, 0.3, 0)).norm());
      }
      worst = std::max(worst, frame_worst);
      off += frame_worst > 0.02;
    }
    if (r == 0)
      EXPECT_LT(worst, 0.02) << "joints of the raised motion vs the low one + 0.3 m";
    else if (r == 1)
      EXPECT_LE(off, pa.size() / 30) << "frames whose joints differ by more than 2 cm (worst " << worst << " m)";
    else
      EXPECT_LE(off, pa.size() / 3) << "frames whose joints differ by more than 2 cm (worst " << worst << " m)";
  }
  const MotionClip low = read_bvh(dir / "low/sample_000.bvh").clip, high = read_bvh(dir / "high/sample_000.bvh").clip;
  const std::vector<GlobalPose> pl = forward_kinematics(low), ph = forward_kinematics(high);
  EXPECT_LT(std::abs(ph[0].position[kPelvis].y() - pl[0].position[kPelvis].y() - 0.3), 1e-4);
  const auto a = nlohmann::json::parse(test::read_text(dir / "low/report.json"))["samples"][0];
  const auto b = nlohmann::json::parse(test::read_text(dir / "high/report.json"))["samples"][0];
  EXPECT_EQ(a["success"], b["success"]);
  EXPECT_NEAR(a["pe_cm"].get<double>(), b["pe_cm"].get<double>(), 1.0);
  EXPECT_NEAR(a["pct_frames_penetrating"].get<double>(), b["pct_frames_penetrating"].get<double>(), 1.5);
  EXPECT_NEAR(a["max_depth_cm"].get<double>(), b["max_depth_cm"].get<double>(), 1.0);
  EXPECT_NEAR(a["foot_sliding_cm"].get<double>(), b["foot_sliding_cm"].get<double>(), 0.05);
  // Contacts are measured from the floor: the raised feet touch it as often as the low ones.
  const std::string ca = test::read_text(dir / "low/frames.csv"), cb = test::read_text(dir / "high/frames.csv");
  auto ankle_contacts = [](const std::string& csv) {
    int n = 0;
    std::istringstream in(csv);
    std::string line;
    std::getline(in, line);  // header
    while (std::getline(in, line)) {
      std::vector<std::string> cols;
      std::stringstream ss(line);
      for (std::string c; std::getline(ss, c, ',');) cols.push_back(c);
      const std::string& c = cols.at(9);  // contacts: pelvis, wrists, ankles
      n += (c.at(3) == '1') + (c.at(4) == '1');
    }
    return n;
  };
  const int na = ankle_contacts(ca), nb = ankle_contacts(cb);
  EXPECT_GT(na, 100);
  EXPECT_NEAR(na, nb, 0.05 * na);
}

// Room meshes carry their own floor: a shell (a floor slab whose top is 5 mm above the floor
// height, and four walls) as one object of the scene is not penetrated by walking on its
// floor; feet below the floor are their own figure. (Before, the slab counted as an
// obstacle: most frames of a generated motion "penetrated the room".)
TEST(Generate, ARoomShellsFloorSlabIsNotAnObstacle) {
  test::TempDir dir;
  // Boxes into one OBJ (indices offset by 8 per box).
  auto boxes = [](const std::vector<std::array<double, 6>>& bs) {
    std::string out;
    int offset = 0;
    for (const auto& b : bs) {
      std::istringstream in(test::box_obj(b[0], b[1], b[2], b[3], b[4], b[5]));
      for (std::string line; std::getline(in, line);) {
        if (line[0] == 'f') {
          std::istringstream f(line.substr(2));
          int a, c, d;
          f >> a >> c >> d;
          line = "f " + std::to_string(a + offset) + " " + std::to_string(c + offset) + " " + std::to_string(d + offset);
        }
        out += line + "\n";
      }
      offset += 8;
    }
    return out;
  };
  test::write_text(dir / "room.obj", boxes({{-2.5, -0.1, -1.5, 3.5, 0.005, 4.5},
                                            {-2.7, -0.1, -1.7, -2.5, 2.5, 4.7},
                                            {3.5, -0.1, -1.7, 3.7, 2.5, 4.7},
                                            {-2.5, -0.1, -1.7, 3.5, 2.5, -1.5},
                                            {-2.5, -0.1, 4.5, 3.5, 2.5, 4.7}}));
  const std::string chair = (test::source_dir() / "examples/meshes/armchair.obj").string();
  test::write_text(dir / "s.json", R"({"waymark_scene": 1, "objects": [
      {"name": "armchair", "mesh": ")" + chair + R"(", "target": true},
      {"name": "room", "mesh": "room.obj"}],
      "start": {"position": [0.5, 3.5], "facing_deg": 180}, "end": {"position": [2.5, 1.5]}})");
  const CliRun r = run(gen_args((dir / "s.json").string(), dir / "out", "--seed 4 -q --steps 4 --points 512"));
  ASSERT_EQ(r.rc, 0) << r.out;
  const auto report = nlohmann::json::parse(test::read_text(dir / "out/report.json"));
  ASSERT_EQ(report["objects"][1]["name"], "room");
  EXPECT_EQ(report["objects"][1]["pct_frames"].get<double>(), 0.0) << report["objects"].dump();
  const auto& smp = report["samples"][0];
  EXPECT_TRUE(smp.contains("pct_frames_below_floor"));
  EXPECT_TRUE(smp.contains("max_below_floor_cm"));
}

// Build once, query many: the planning map (voxels, walkable map, inflation, anchors) is
// built once per generate and shared by the routes toward every anchor candidate the samples
// draw, and the timing context sees each part.
TEST(Generate, SamplesShareOnePlanningMapAndEveryPlanningStageIsTimed) {
  const Scene scene = load_scene(example("cluttered_room"));
  GenerateOptions o;
  o.samples = 12;
  TimingContext timing;
  const SamplePlans sp = plan_samples(scene, o, &timing);
  ASSERT_GT(sp.plans.size(), 1u);  // 12 samples draw among the best 4 candidates
  for (const ScenePlan& p : sp.plans) EXPECT_EQ(p.map.get(), sp.plans[0].map.get());
  std::vector<std::string> names;
  for (const auto& [name, secs] : timing.stages()) names.push_back(name);
  for (const char* stage : {"voxelize", "walkable_map", "anchors", "plan"})
    EXPECT_NE(std::find(names.begin(), names.end(), stage), names.end()) << stage;
  // Each plan equals planning that candidate on its own.
  for (std::size_t s = 0; s < sp.sample_plan.size(); ++s) {
    PlanOptions po = o.plan;
    po.task_anchors = sp.sample_anchors[s];
    const ScenePlan alone = plan_scene(scene, po);
    const ScenePlan& shared = sp.plans[sp.sample_plan[s]];
    ASSERT_EQ(alone.legs.size(), shared.legs.size());
    for (std::size_t l = 0; l < alone.legs.size(); ++l) EXPECT_EQ(alone.legs[l].path, shared.legs[l].path);
  }
}

// A guide path over 1.15 × the plan's path (a detour, or a wide wander) gets more milestones,
// as far apart as the plan's, so the motion keeps its pace and follows the route; a shorter
// one keeps the plan's count. In stool_corner, 10 samples at seed 1 take detours.
TEST(Generate, ALongGuidePathGetsMoreMilestonesAsFarApartAsThePlans) {
  const Scene scene = load_scene((test::source_dir() / "bench/scenes/stool_corner.json").string());
  GenerateOptions o;
  o.samples = 10;
  o.seed = 1;
  const SamplePlans sp = plan_samples(scene, o, nullptr);
  const Vec pose = Vec::Zero(kPoseDim);
  std::vector<InteractionPoses> poses(static_cast<std::size_t>(o.samples));
  for (std::size_t s = 0; s < poses.size(); ++s) poses[s].assign(sp.plans[sp.sample_plan[s]].tasks.size(), pose);
  const std::vector<Leg> legs = make_legs(sp, poses, std::nullopt, pose, o);
  int longer = 0, shorter = 0;
  for (const Leg& L : legs) {
    const ScenePlan& p = sp.plans[sp.sample_plan[static_cast<std::size_t>(L.sample)]];
    const Leg* plan_leg = nullptr;  // the same leg of the first sample of that plan (no wander)
    for (const Leg& M : legs)
      if (sp.sample_plan[static_cast<std::size_t>(M.sample)] == sp.sample_plan[static_cast<std::size_t>(L.sample)] &&
          M.sample < L.sample && M.index == L.index && M.path == p.legs[static_cast<std::size_t>(L.index)].path) {
        plan_leg = &M;
        break;
      }
    if (!plan_leg || L.path == plan_leg->path) continue;
    const double stretch = path_length(L.path) / path_length(plan_leg->path);
    const int walking = L.K - L.hold, plan_walking = plan_leg->K - plan_leg->hold;
    auto widest = [](const Leg& leg) {
      double w = 0;
      for (std::size_t k = static_cast<std::size_t>(leg.hold) + 1; k < leg.guide.size(); ++k)
        w = std::max(w, (leg.guide[k].position - leg.guide[k - 1].position).norm());
      return w;
    };
    if (stretch > 1.15) {
      ++longer;
      EXPECT_GT(walking, plan_walking) << "sample " << L.sample << " leg " << L.index << " stretch " << stretch;
      EXPECT_LE(L.K, kMaxMilestones);
      if (L.K < kMaxMilestones) {
        EXPECT_LT(widest(L), 1.3 * widest(*plan_leg)) << "sample " << L.sample;
      }
    } else {
      ++shorter;
      EXPECT_EQ(walking, plan_walking) << "sample " << L.sample << " leg " << L.index;
    }
  }
  EXPECT_GE(longer, 2);
  EXPECT_GE(shorter, 1);
}

TEST(Generate, WithoutGuidanceTheLengthHeadChoosesK) {
  test::TempDir dir;
  const CliRun r = run(gen_args(example("armchair"), dir / "out", "--no-guidance --seed 1"));
  ASSERT_EQ(r.rc, 0) << r.out;
  const nlohmann::json motion = nlohmann::json::parse(test::read_text(dir / "out/sample_000.json"));
  for (const auto& leg : motion["legs"]) {
    EXPECT_GE(leg["milestones"].size(), 3u);
    EXPECT_LE(leg["milestones"].size(), 19u);
  }
  const nlohmann::json report = nlohmann::json::parse(test::read_text(dir / "out/report.json"));
  EXPECT_TRUE(report["options"]["guidance"].is_null());
}

TEST(Generate, BadModelsAndScenesAreClearErrorsThatLeaveNoOutput) {
  test::TempDir dir;
  // A models folder missing a stage.
  fs::create_directories(dir / "m");
  for (const auto& e : fs::directory_iterator(models()))
    if (e.path().extension() == ".safetensors" && e.path().stem() != "trajectory")
      fs::copy_file(e.path(), dir / "m" / e.path().filename());
  CliRun r =
      run("generate " + example("armchair") + " -o " + (dir / "o1").string() + " --models " + (dir / "m").string());
  EXPECT_EQ(r.rc, 3) << r.out;
  EXPECT_NE(r.out.find("trajectory.safetensors: missing model file"), std::string::npos) << r.out;
  // The wrong stage under a stage's name.
  fs::copy_file(models() / "infilling.safetensors", dir / "m/trajectory.safetensors");
  r = run("generate " + example("armchair") + " -o " + (dir / "o2").string() + " --models " + (dir / "m").string());
  EXPECT_EQ(r.rc, 3) << r.out;
  EXPECT_NE(r.out.find("trajectory.safetensors: not a trajectory model"), std::string::npos) << r.out;
  // A truncated model file.
  const std::string bytes = test::read_text(models() / "trajectory.safetensors");
  test::write_text(dir / "m/trajectory.safetensors", bytes.substr(0, bytes.size() / 2));
  r = run("generate " + example("armchair") + " -o " + (dir / "o3").string() + " --models " + (dir / "m").string());
  EXPECT_EQ(r.rc, 3) << r.out;
  EXPECT_NE(r.out.find("trajectory.safetensors"), std::string::npos) << r.out;
  // A scene without a target object.
  test::write_text(dir / "scene.json", R"({"waymark_scene": 1, "objects": [{"name": "box", "mesh": ")" +
                                           (test::source_dir() / "examples/meshes/box_small.obj").string() +
                                           R"(", "position": [0, 0, 0]}], "start": {"position": [2, 2]}})");
  r = run(gen_args((dir / "scene.json").string(), dir / "o4"));
  EXPECT_NE(r.rc, 0) << r.out;
  EXPECT_NE(r.out.find("target"), std::string::npos) << r.out;
  for (const char* o : {"o1", "o2", "o3", "o4"})
    if (fs::exists(dir / o)) {
      EXPECT_TRUE(fs::is_empty(dir / o)) << o;
    }
}

// Labels the plan knows (issue 14, success): nobody sits far from the seat. The held-out take
// reebokstep022 (a low step, 3 m from the start) came out labelled seated from the standing
// start to the end in every sample, and the pelvis move onto the anchor then carried the
// whole walk onto the step (success 0 of 10 in the benchmark). The milestone actions are
// inpainted at the leg ends, and frames far from the object are relabelled walking.
TEST(Generate, NoFrameFarFromItsObjectIsSeatedAndTheWalkStaysOnTheTrajectory) {
  const fs::path take = fs::path(WAYMARK_SHARED_DIR) / "data/samp/motions/reebokstep022.bvh";
  if (!fs::exists(take)) GTEST_SKIP() << "needs ../shared/data/samp";
  test::TempDir dir;
  ASSERT_EQ(run("dataset scene " + take.string() + " -o " + (dir / "s/scene.json").string()).rc, 0);
  const CliRun r = run("-q " + gen_args((dir / "s/scene.json").string(), dir / "out",
                                        "--samples 3 --seed 1 --start-pose " + take.string() + ":0"));
  ASSERT_EQ(r.rc, 0) << r.out;
  const nlohmann::json report = nlohmann::json::parse(test::read_text(dir / "out/report.json"));
  for (int s = 0; s < 3; ++s) {
    const std::string name = "sample_00" + std::to_string(s);
    EXPECT_TRUE(report["samples"][static_cast<std::size_t>(s)]["success"].get<bool>()) << name;
    const nlohmann::json m = nlohmann::json::parse(test::read_text(dir / "out" / (name + ".json")));
    const auto& names = m["labels"]["names"];
    const auto& values = m["labels"]["values"];
    const std::size_t sit = static_cast<std::size_t>(std::find(names.begin(), names.end(), "sit") - names.begin());
    const std::size_t lie = static_cast<std::size_t>(std::find(names.begin(), names.end(), "lie") - names.begin());
    const auto& anchor = m["tasks"][0]["anchor"]["position"];
    const Eigen::Vector2d a(anchor[0].get<double>(), anchor[2].get<double>());
    const MotionClip clip = read_bvh(dir / "out" / (name + ".bvh")).clip;
    const std::vector<GlobalPose> g = forward_kinematics(clip);
    int far = 0;
    for (std::size_t f = 0; f < m["root"].size(); ++f) {
      const Eigen::Vector2d root(m["root"][f][0].get<double>(), m["root"][f][1].get<double>());
      if ((root - a).norm() < kInteractionFade + 0.25) continue;  // + the labels' smoothing
      ++far;
      EXPECT_LT(values[sit][f].get<double>() + values[lie][f].get<double>(), 0.05) << name << " frame " << f;
      // The written pelvis follows the trajectory there (no move onto the anchor).
      const Eigen::Vector3d& p = g[f].position[kPelvis];
      EXPECT_LT((Eigen::Vector2d(p.x(), p.z()) - root).norm(), 0.5) << name << " frame " << f;
    }
    EXPECT_GT(far, 100) << name;  // the walks to and from the step
  }
}

// FBX out (issue 16) and the files as a user's tool reads them: `--format all` writes BVH, glTF
// and FBX of each sample; where Blender is installed (Debian's `blender`), its own importers
// (headless, scripts/blender-import.py) put every bone head where Waymark's forward kinematics
// puts the joint, at the first, a middle and the last frame.
TEST(Generate, FormatAllWritesBvhGltfAndFbxThatBlenderImportsAsWaymarkWroteThem) {
  test::TempDir dir;
  const CliRun r = run("-q " + gen_args(example("armchair"), dir / "out", "--samples 1 --format all --fbx-units m"));
  ASSERT_EQ(r.rc, 0) << r.out;
  for (const char* f : {"sample_000.bvh", "sample_000.glb", "sample_000.fbx"}) EXPECT_TRUE(fs::exists(dir / "out" / f)) << f;
  const CliRun lists = run("-q " + gen_args(example("armchair"), dir / "out2", "--samples 1 --format bvh,fbx"));
  ASSERT_EQ(lists.rc, 0) << lists.out;
  EXPECT_TRUE(fs::exists(dir / "out2/sample_000.fbx"));
  EXPECT_FALSE(fs::exists(dir / "out2/sample_000.glb"));
  const CliRun bad = run(gen_args(example("armchair"), dir / "out3", "--format bvh,obj"));
  EXPECT_EQ(bad.rc, 2) << bad.out;
  EXPECT_NE(bad.out.find("unknown motion format \"obj\""), std::string::npos) << bad.out;
  if (test::run_shell("command -v blender").rc != 0) GTEST_SKIP() << "Blender is not installed (Debian: apt install blender)";
  const MotionClip clip = read_bvh(dir / "out/sample_000.bvh").clip;
  const std::vector<GlobalPose> g = forward_kinematics(clip);
  const std::size_t last = clip.frames.size() - 1, mid = last / 2;
  const std::string frames = "0," + std::to_string(mid) + "," + std::to_string(last);
  for (const char* f : {"sample_000.bvh", "sample_000.glb", "sample_000.fbx"}) {
    SCOPED_TRACE(f);
    const fs::path json_out = dir / (std::string(f) + ".blender.json");
    const CliRun b = test::run_shell("blender -b --factory-startup --python " +
                                     (test::source_dir() / "scripts/blender-import.py").string() + " -- " +
                                     (dir / "out" / f).string() + " " + json_out.string() + " " + frames);
    ASSERT_EQ(b.rc, 0) << b.out;
    const nlohmann::json j = nlohmann::json::parse(test::read_text(json_out));
    EXPECT_EQ(j["bones"].size(), static_cast<std::size_t>(kJoints));
    for (std::size_t fr : {std::size_t{0}, mid, last})
      for (int k = 0; k < kJoints; ++k) {
        const auto& h = j["frames"][std::to_string(fr)][kJointNames[static_cast<std::size_t>(k)]];
        ASSERT_TRUE(h.is_array()) << kJointNames[static_cast<std::size_t>(k)];
        const Eigen::Vector3d got(h[0].get<double>(), h[1].get<double>(), h[2].get<double>());
        EXPECT_LT((got - g[fr].position[static_cast<std::size_t>(k)]).norm(), 1e-4)
            << kJointNames[static_cast<std::size_t>(k)] << " frame " << fr;
      }
  }
}

// The user's character (issue 16): --skeleton writes each sample on the bundled Unreal-style
// mannequin (64 joints: an extra root with IK chains, twist and finger bones, arms in an A-pose,
// Z up, centimetres) — its names, hierarchy and units — and every figure of the report is of
// that written motion: `check` of the written BVH gives the same collision figures.
TEST(Generate, SkeletonWritesTheMotionOnTheCharacterAndReportsThatMotion) {
  test::TempDir dir;
  const std::string character = (test::source_dir() / "examples/characters/mannequin.bvh").string();
  const CliRun r = run("-q " + gen_args(example("armchair"), dir / "out", "--samples 2 --format all --skeleton " + character));
  ASSERT_EQ(r.rc, 0) << r.out;
  const BvhFile written = read_bvh_file(dir / "out/sample_000.bvh");
  const BvhFile original = read_bvh_file(character);
  ASSERT_EQ(written.joints.size(), original.joints.size());
  for (std::size_t j = 0; j < written.joints.size(); ++j) {
    EXPECT_EQ(written.joints[j].name, original.joints[j].name);
    EXPECT_EQ(written.joints[j].parent, original.joints[j].parent);
    if (j > 0) {
      EXPECT_LT((written.joints[j].offset - original.joints[j].offset).norm(), 1e-3) << written.joints[j].name;
    }
  }
  const BvhImport im = bvh_to_clip(written, "sample_000.bvh");
  EXPECT_EQ(im.naming, "structure");
  EXPECT_DOUBLE_EQ(im.unit_scale, 0.01);
  const nlohmann::json rep = nlohmann::json::parse(test::read_text(dir / "out/report.json"));
  EXPECT_EQ(rep["options"]["skeleton"], character);
  for (int s = 0; s < 2; ++s) {
    const nlohmann::json& sj = rep["samples"][static_cast<std::size_t>(s)];
    EXPECT_TRUE(sj["success"].get<bool>()) << sj.dump();
    EXPECT_LT(sj["max_below_floor_cm"].get<double>(), 5.0) << sj.dump();  // the feet stay on the floor
    EXPECT_LT(sj["foot_sliding_cm"].get<double>(), 1.0) << sj.dump();     // planted again on the character
  }
  const CliRun c = run("-q check " + example("armchair") + " " + (dir / "out/sample_001.bvh").string() + " -o " +
                       (dir / "check").string());
  ASSERT_EQ(c.rc, 0) << c.out;
  const nlohmann::json cr = nlohmann::json::parse(test::read_text(dir / "check/report.json"));
  for (const char* k : {"pct_frames_penetrating", "pct_frames_obstacle", "max_depth_cm", "max_below_floor_cm"})
    EXPECT_NEAR(cr["samples"][0][k].get<double>(), rep["samples"][1][k].get<double>(), 0.05) << k;
  // A character from FBX or glTF (through assimp): the FBX and GLB just written on the
  // mannequin are characters too, with the same joints (and the file's root node above).
  for (const char* f : {"sample_000.fbx", "sample_000.glb"}) {
    const CliRun again = run("-q " + gen_args(example("armchair"), dir / ("again_" + std::string(f)),
                                              "--samples 1 --skeleton " + (dir / "out" / f).string()));
    ASSERT_EQ(again.rc, 0) << f << "\n" << again.out;
    const BvhFile w = read_bvh_file(dir / ("again_" + std::string(f)) / "sample_000.bvh");
    std::set<std::string> names;
    for (const auto& j : w.joints) names.insert(j.name);
    for (const auto& j : original.joints) EXPECT_TRUE(names.count(j.name)) << f << ": " << j.name;
  }
  // A character that is not a humanoid: a clear error before anything is written.
  test::write_text(dir / "pole.bvh",
                   "HIERARCHY\nROOT a\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation "
                   "Yrotation\n End Site\n {\n  OFFSET 0 100 0\n }\n}\nMOTION\nFrames: 1\nFrame Time: 0.0333\n0 0 0 0 0 0\n");
  const CliRun bad = run(gen_args(example("armchair"), dir / "bad", "--skeleton " + (dir / "pole.bvh").string()));
  EXPECT_EQ(bad.rc, 3) << bad.out;
  EXPECT_NE(bad.out.find("pole.bvh: no pelvis found"), std::string::npos) << bad.out;
  EXPECT_FALSE(fs::exists(dir / "bad/sample_000.bvh"));
}

TEST(Generate, DatasetSceneRebuildsATakesSituation) {
  const fs::path take = fs::path(WAYMARK_SHARED_DIR) / "data/samp/motions/sofa020.bvh";
  if (!fs::exists(take)) GTEST_SKIP() << "needs ../shared/data/samp";
  test::TempDir dir;
  CliRun r = run("dataset scene " + take.string() + " -o " + (dir / "s/scene.json").string());
  ASSERT_EQ(r.rc, 0) << r.out;
  const nlohmann::json j = nlohmann::json::parse(test::read_text(dir / "s/scene.json"));
  ASSERT_EQ(j["objects"].size(), 1u);
  EXPECT_EQ(j["objects"][0]["name"], "sofa");
  EXPECT_TRUE(j["objects"][0]["target"].get<bool>());
  EXPECT_EQ(j["objects"][0]["action"], "sit");
  EXPECT_TRUE(j["objects"][0].contains("anchor"));
  // The scene is usable as is: it plans (start and end are where the person was).
  r = run("plan " + (dir / "s/scene.json").string() + " -o " + (dir / "p").string());
  EXPECT_EQ(r.rc, 0) << r.out;
  // A take without its sidecar is a clear error.
  test::write_text(dir / "lonely.bvh", test::read_text(take));
  r = run("dataset scene " + (dir / "lonely.bvh").string() + " -o " + (dir / "x.json").string());
  EXPECT_EQ(r.rc, 3) << r.out;
  EXPECT_FALSE(fs::exists(dir / "x.json"));
}

}  // namespace
}  // namespace waymark

namespace waymark {
namespace {

// --infill-steps changes only the motion-infilling stage: the same milestones and trajectory
// roots (the earlier stages keep --steps), a different body motion, and the report says which
// step counts made it.
TEST(Generate, InfillStepsChangeOnlyTheInfilledMotion) {
  test::TempDir dir;
  const CliRun a = run("-q " + gen_args(example("cluttered_room"), dir / "a", "--steps 2 --seed 3"));
  const CliRun b = run("-q " + gen_args(example("cluttered_room"), dir / "b", "--steps 2 --infill-steps 4 --seed 3"));
  ASSERT_EQ(a.rc, 0) << a.out;
  ASSERT_EQ(b.rc, 0) << b.out;
  const nlohmann::json ra = nlohmann::json::parse(test::read_text(dir / "a/report.json"));
  const nlohmann::json rb = nlohmann::json::parse(test::read_text(dir / "b/report.json"));
  EXPECT_EQ(ra["options"]["ddim_steps"], 2);
  EXPECT_EQ(ra["options"]["infill_steps"], 2);
  EXPECT_EQ(rb["options"]["ddim_steps"], 2);
  EXPECT_EQ(rb["options"]["infill_steps"], 4);
  const nlohmann::json sa = nlohmann::json::parse(test::read_text(dir / "a/sample_000.json"));
  const nlohmann::json sb = nlohmann::json::parse(test::read_text(dir / "b/sample_000.json"));
  ASSERT_EQ(sa["legs"].size(), sb["legs"].size());
  for (std::size_t l = 0; l < sa["legs"].size(); ++l) EXPECT_EQ(sa["legs"][l]["milestones"], sb["legs"][l]["milestones"]);
  EXPECT_EQ(sa["root"], sb["root"]);
  EXPECT_NE(test::read_text(dir / "a/sample_000.bvh"), test::read_text(dir / "b/sample_000.bvh"));
  const CliRun bad = run("-q " + gen_args(example("cluttered_room"), dir / "c", "--infill-steps -1"));
  EXPECT_NE(bad.rc, 0);
  EXPECT_NE(bad.out.find("--infill-steps"), std::string::npos) << bad.out;
  EXPECT_FALSE(fs::exists(dir / "c"));
}

// An infilling model of several hypotheses (diffusion/model.h): each window draws one with the
// file's weights. Built from the shipped model's first hypothesis (its only one, or the first of
// its K): a file of that one alone, and files of 3 — the first that one, 1 and 2 the same
// shifted — so that weights (1, 0, 0) must give the single one's motion byte for byte, and equal
// weights another motion, the same on every run.
TEST(Generate, AnInfillingModelOfSeveralHypothesesDrawsOneWithItsWeights) {
  test::TempDir dir;
  auto models_with = [&](const std::string& name, int K, const std::vector<double>& weights) {
    const fs::path m = dir / name;
    fs::create_directories(m);
    for (const auto& e : fs::directory_iterator(models()))
      if (e.path().extension() == ".safetensors" && e.path().filename() != "infilling.safetensors")
        fs::copy_file(e.path(), m / e.path().filename());
    SafetensorsFile f = read_safetensors(models() / "infilling.safetensors");
    Architecture a = parse_architecture(f.metadata.at("waymark_model"), "infilling");
    const std::vector<float> w = f.at("head.out.weight", "infilling").to_float();
    const std::vector<float> b = f.at("head.out.bias", "infilling").to_float();
    const auto D = static_cast<std::int64_t>(a.output_dim), d = static_cast<std::int64_t>(w.size() / b.size());
    a.hypotheses = K;
    a.hypothesis_weights = weights;
    f.metadata["waymark_model"] = architecture_json(a);
    std::vector<float> wk, bk;
    for (int k = 0; k < K; ++k) {
      wk.insert(wk.end(), w.begin(), w.begin() + D * d);  // the first hypothesis' rows
      for (std::int64_t i = 0; i < D; ++i) bk.push_back(b[static_cast<std::size_t>(i)] + 0.2f * static_cast<float>(k));
    }
    f.tensors["head.out.weight"] = make_f32(wk, {K * D, d});
    f.tensors["head.out.bias"] = make_f32(bk, {K * D});
    std::ofstream(m / "infilling.safetensors", std::ios::binary) << serialize_safetensors(f);
  };
  models_with("one", 1, {});
  models_with("first", 3, {1, 0, 0});
  models_with("equal", 3, {1.0 / 3, 1.0 / 3, 1.0 / 3});
  auto gen = [&](const std::string& m, const std::string& out) {
    const CliRun r = run("-q generate " + example("armchair") + " -o " + (dir / out).string() + " --models " +
                         (dir / m).string() + " --steps 2 --samples 2 --seed 5");
    EXPECT_EQ(r.rc, 0) << r.out;
    return test::read_text(dir / out / "sample_000.bvh") + test::read_text(dir / out / "sample_001.bvh");
  };
  const std::string one = gen("one", "o"), first = gen("first", "f"), equal = gen("equal", "e"),
                    again = gen("equal", "e2");
  ASSERT_FALSE(one.empty());
  EXPECT_TRUE(first == one);  // (EXPECT_TRUE: not the two BVH texts on failure)
  EXPECT_FALSE(equal == one);
  EXPECT_TRUE(equal == again);
}

// --fit-rotations legs (GenerateOptions::fit_rotations): the written pelvis and legs turn to
// the network's joint positions; the path, the spine, neck and arms (their world rotations)
// stay as predicted; none is the default.
TEST(Generate, FitRotationsTurnsOnlyThePelvisAndLegs) {
  test::TempDir dir;
  const CliRun a = run("-q " + gen_args(example("cluttered_room"), dir / "a", "--steps 2 --seed 3 --raw"));
  const CliRun b = run("-q " + gen_args(example("cluttered_room"), dir / "b", "--steps 2 --seed 3 --raw --fit-rotations legs"));
  ASSERT_EQ(a.rc, 0) << a.out;
  ASSERT_EQ(b.rc, 0) << b.out;
  EXPECT_EQ(nlohmann::json::parse(test::read_text(dir / "a/report.json"))["options"]["fit_rotations"], "none");
  EXPECT_EQ(nlohmann::json::parse(test::read_text(dir / "b/report.json"))["options"]["fit_rotations"], "legs");
  EXPECT_EQ(nlohmann::json::parse(test::read_text(dir / "a/sample_000.json"))["root"],
            nlohmann::json::parse(test::read_text(dir / "b/sample_000.json"))["root"]);
  const std::vector<GlobalPose> pa = forward_kinematics(read_bvh((dir / "a/sample_000.bvh").string()).clip);
  const std::vector<GlobalPose> pb = forward_kinematics(read_bvh((dir / "b/sample_000.bvh").string()).clip);
  ASSERT_EQ(pa.size(), pb.size());
  int knees_differ = 0;
  for (std::size_t t = 0; t < pa.size(); ++t) {
    EXPECT_LT((pa[t].position[kPelvis] - pb[t].position[kPelvis]).norm(), 1e-4);
    for (int j : {kSpine1, kSpine3, kNeck, kHead, kLeftShoulder, kRightElbow, kLeftWrist})
      EXPECT_LT((pa[t].rotation[static_cast<std::size_t>(j)] - pb[t].rotation[static_cast<std::size_t>(j)]).norm(), 1e-3) << t;
    knees_differ += (pa[t].rotation[kLeftKnee] - pb[t].rotation[kLeftKnee]).norm() > 1e-3;
  }
  EXPECT_GT(knees_differ, static_cast<int>(pa.size() / 2));
  const CliRun bad = run("-q " + gen_args(example("cluttered_room"), dir / "c", "--fit-rotations knees"));
  EXPECT_NE(bad.rc, 0);
  EXPECT_NE(bad.out.find("--fit-rotations"), std::string::npos) << bad.out;
  EXPECT_FALSE(fs::exists(dir / "c"));
}

// --ankle-labels stride (GenerateOptions::ankle_labels, the default): motion infilling runs
// twice, the second pass reading ankle labels from the first pass's stride; against the
// trajectory stage's labels the path stays the same and the poses change; the labels
// alternate on much of the motion, and the run is deterministic.
TEST(Generate, StrideAnkleLabelsRunInfillingTwiceOnTheSamePath) {
  test::TempDir dir;
  const CliRun a = run(gen_args(example("cluttered_room"), dir / "a", "--steps 2 --seed 3 --raw --ankle-labels trajectory"));
  const CliRun b = run(gen_args(example("cluttered_room"), dir / "b", "--steps 2 --seed 3 --raw"));
  const CliRun c = run("-q " + gen_args(example("cluttered_room"), dir / "c", "--steps 2 --seed 3 --raw --ankle-labels stride"));
  ASSERT_EQ(a.rc, 0) << a.out;
  ASSERT_EQ(b.rc, 0) << b.out;
  ASSERT_EQ(c.rc, 0) << c.out;
  EXPECT_EQ(nlohmann::json::parse(test::read_text(dir / "a/report.json"))["options"]["ankle_labels"], "trajectory");
  EXPECT_EQ(nlohmann::json::parse(test::read_text(dir / "b/report.json"))["options"]["ankle_labels"], "stride");
  EXPECT_NE(b.out.find("two passes"), std::string::npos) << b.out;
  EXPECT_EQ(a.out.find("two passes"), std::string::npos) << a.out;
  const std::string key = "one foot down on ";
  const auto at = b.out.find(key);
  ASSERT_NE(at, std::string::npos) << b.out;
  EXPECT_GT(std::stoi(b.out.substr(at + key.size())), 20) << b.out;
  EXPECT_EQ(nlohmann::json::parse(test::read_text(dir / "a/sample_000.json"))["root"],
            nlohmann::json::parse(test::read_text(dir / "b/sample_000.json"))["root"]);
  EXPECT_NE(test::read_text(dir / "a/sample_000.bvh"), test::read_text(dir / "b/sample_000.bvh"));
  EXPECT_EQ(test::read_text(dir / "b/sample_000.bvh"), test::read_text(dir / "c/sample_000.bvh"));
  // The first pass takes --stride-pass-steps (default 2, at most the infilling steps; 0: as
  // many): 4 infilling steps with a first pass of 2 differ from a first pass of 4, and 0 is 4.
  const std::string four = "--steps 4 --seed 3 --raw";
  ASSERT_EQ(run("-q " + gen_args(example("cluttered_room"), dir / "e", four)).rc, 0);
  ASSERT_EQ(run("-q " + gen_args(example("cluttered_room"), dir / "f", four + " --stride-pass-steps 0")).rc, 0);
  ASSERT_EQ(run("-q " + gen_args(example("cluttered_room"), dir / "g", four + " --stride-pass-steps 4")).rc, 0);
  auto opts = [&](const char* d) { return nlohmann::json::parse(test::read_text(dir / d / "report.json"))["options"]; };
  EXPECT_EQ(opts("e")["stride_pass_steps"], 2);
  EXPECT_EQ(opts("f")["stride_pass_steps"], 4);
  EXPECT_EQ(opts("b")["stride_pass_steps"], 2);
  EXPECT_TRUE(opts("a")["stride_pass_steps"].is_null());
  EXPECT_NE(test::read_text(dir / "e/sample_000.bvh"), test::read_text(dir / "f/sample_000.bvh"));
  EXPECT_EQ(test::read_text(dir / "f/sample_000.bvh"), test::read_text(dir / "g/sample_000.bvh"));
  // Bad values are refused by name, with no output.
  for (const auto& [out, flags, option] : std::vector<std::array<std::string, 3>>{
           {"d", "--ankle-labels feet", "--ankle-labels"}, {"h", "--stride-pass-steps -1", "--stride-pass-steps"}}) {
    const CliRun bad = run("-q " + gen_args(example("cluttered_room"), dir / out, flags));
    EXPECT_NE(bad.rc, 0) << flags;
    EXPECT_NE(bad.out.find(option), std::string::npos) << bad.out;
    EXPECT_FALSE(fs::exists(dir / out)) << flags;
  }
}

}  // namespace
}  // namespace waymark
