// waymark check SCENE MOTION.bvh [-o DIR]: per-frame penetration of any motion into a scene.
#include <cstdlib>
#include <fstream>
#include <iomanip>
#include <nlohmann/json.hpp>
#include <sstream>

#include "collision/penetration.h"
#include "core/atomic_file.h"
#include "core/error.h"
#include "core/hash.h"
#include "motion/bvh.h"
#include "motion/dataset.h"
#include "motion/metrics.h"
#include "pipeline/cli/cli.h"
#include "pipeline/plan_output.h"
#include "pipeline/reports.h"
#include "scene/anchors.h"
#include "scene/scene.h"

namespace waymark::cli {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

struct CheckCliOptions {
  std::string scene, motion, out_dir, bvh_units = "auto", joint_map;
  int points = 2048;
  double height = 1.75, voxel = 0.05;
  bool json = false;
};

// A chain of interactions (tasks, a seated start): each frame's target is its task's object —
// from the sidecar of a generated motion (frame_task: "start" or the task's index), else the
// interaction object nearest to the frame's root. Empty for one-target scenes (one target).
std::vector<int> chain_frame_targets(const Scene& scene, const MotionClip& clip, const std::vector<std::string>& frame_task) {
  const SceneFile& f = scene.file;
  if (!f.task_list && !f.start_on) return {};
  std::vector<int> out;
  if (frame_task.size() == clip.frames.size()) {
    for (const std::string& t : frame_task) {
      if (t == "start" && f.start_on) {
        out.push_back(f.start_on->object);
        continue;
      }
      char* end = nullptr;
      const long k = std::strtol(t.c_str(), &end, 10);
      out.push_back(!t.empty() && *end == 0 && k >= 0 && k < static_cast<long>(f.tasks.size())
                        ? f.tasks[static_cast<std::size_t>(k)].object
                        : -1);
    }
    return out;
  }
  std::vector<int> objects;
  if (f.start_on) objects.push_back(f.start_on->object);
  for (const TaskSpec& t : f.tasks) objects.push_back(t.object);
  for (const Root& r : roots_of(forward_kinematics(clip))) {
    int best = -1;
    double best_d = 1e300;
    for (int o : objects) {
      const Aabb3& b = scene.objects[static_cast<std::size_t>(o)].box;
      const Eigen::Vector2d lo(b.min.x(), b.min.z()), hi(b.max.x(), b.max.z());
      const double d = (r.position.cwiseMax(lo).cwiseMin(hi) - r.position).norm();
      if (d < best_d) {
        best_d = d;
        best = o;
      }
    }
    out.push_back(best);
  }
  return out;
}

int run_check(const CheckCliOptions& o, const GlobalOptions& g, std::ostream& out, std::ostream& err) {
  TimingContext timing;
  SceneLoadOptions lo;
  lo.threads = g.threads;
  Scene scene = load_scene(o.scene, lo, &timing);
  if (scene.objects.empty()) throw Error(o.scene + ": the scene has no objects to check against");
  MotionClip clip;
  std::vector<ActionWeights> actions;
  std::vector<std::string> frame_task;  // a generated motion's sidecar: each frame's task
  {
    ScopedTimer t(&timing, "motion_load");
    const fs::path sidecar = fs::path(o.motion).replace_extension(".json");
    if (fs::exists(sidecar)) {
      Take take = read_take(o.motion, bvh_import_options(o.bvh_units, o.joint_map));
      clip = take.clip;
      actions = take.actions;
      std::ifstream in(sidecar);
      const json sj = json::parse(in, nullptr, false);
      if (sj.is_object() && sj.contains("frame_task") && sj["frame_task"].is_array())
        for (const auto& v : sj["frame_task"]) frame_task.push_back(v.is_string() ? v.get<std::string>() : "");
    } else {
      clip = read_bvh(o.motion, bvh_import_options(o.bvh_units, o.joint_map)).clip;
    }
  }
  if (clip.frames.empty()) throw Error(o.motion + ": the motion has no frames");
  SceneIndex index;
  {
    ScopedTimer t(&timing, "scene_index");
    index = build_scene_index(scene, o.voxel, g.threads);
  }
  BodyShape shape;
  shape.height = o.height;
  BodyProxy body;
  {
    ScopedTimer t(&timing, "body_proxy");
    body = build_body_proxy(clip.skeleton, shape, o.points);
  }
  PenetrationReport rep;
  {
    ScopedTimer t(&timing, "collision");
    PenetrationOptions po;
    po.threads = g.threads;
    po.target = scene.target_index();
    po.frame_target = chain_frame_targets(scene, clip, frame_task);
    // Long motions report their progress (one updating line on a terminal).
    const auto progress = progress_printer(g, err);
    if (progress && clip.frames.size() >= 2000)
      po.progress = [&](std::size_t done, std::size_t total) {
        progress("check: " + std::to_string(done) + "/" + std::to_string(total) + " frames");
      };
    rep = check_penetration(index, clip, body, actions, po);
    end_progress_line(err, static_cast<bool>(po.progress));
  }
  const PenetrationSummary& s = rep.summary;
  const json objects = objects_json(index, {&rep});
  json summary = penetration_summary_json(rep);
  // Did the motion reach the seat? With labels (a sidecar) and a target: success and PE / RE
  // by the one rule (motion/metrics.h) against the target's anchor — the scene file's, else
  // the finder's candidate nearest to where the motion interacts.
  std::optional<InteractionOutcome> outcome;
  if (!actions.empty() && scene.target() && !scene.file.task_list && !scene.file.start_on) {
    std::vector<Anchor> anchors;
    try {
      anchors = target_anchors(scene);
    } catch (const Error& e) {
      if (!g.quiet) err << "waymark: warning: no goal errors: " << e.what() << "\n";
    }
    const std::vector<Root> roots = roots_of(forward_kinematics(clip));
    const std::optional<std::size_t> at = interaction_frame(actions);
    if (!anchors.empty() && at && *at < roots.size()) {
      const Eigen::Vector2d p = roots[*at].position;
      std::size_t best = 0;
      for (std::size_t i = 1; i < anchors.size(); ++i)
        if ((Eigen::Vector2d(anchors[i].position.x(), anchors[i].position.z()) - p).norm() <
            (Eigen::Vector2d(anchors[best].position.x(), anchors[best].position.z()) - p).norm())
          best = i;
      const Anchor& a = anchors[best];
      outcome = interaction_outcome(roots, actions, AnchorGoal{Eigen::Vector2d(a.position.x(), a.position.z()), a.facing_deg},
                                    scene.file.end.has_value());
      summary["anchor_xz"] = {round_to(a.position.x(), 4), round_to(a.position.z(), 4)};
      summary["pe_cm"] = outcome->goal ? json(round_to(outcome->goal->pe_cm, 2)) : json(nullptr);
      summary["re_deg"] = outcome->goal ? json(round_to(outcome->goal->re_deg, 2)) : json(nullptr);
      summary["success"] = outcome->success;
    }
  }
  json report = {{"waymark_report", 1},
                 {"command", "check"},
                 {"inputs",
                  {{"scene", fs::path(o.scene).filename().string()},
                   {"scene_hash", fnv1a_hex(o.scene)},
                   {"motion", fs::path(o.motion).filename().string()},
                   {"motion_hash", fnv1a_hex(o.motion)}}},
                 {"options",
                  {{"surface_points", o.points},
                   {"body", shape.name},
                   {"height_m", o.height},
                   {"voxel_m", o.voxel},
                   {"body_volume_cm3", round_to(body.volume_m3 * 1e6, 1)}}},
                 {"objects", objects},
                 {"samples", json::array({summary})}};
  std::ostringstream csv;
  csv << kFramesCsvHeader;
  append_frames_csv(csv, 0, rep, index, clip.fps, frame_task.size() == clip.frames.size() ? &frame_task : nullptr);
  if (!o.out_dir.empty()) {
    ensure_output_dir(o.out_dir);
    AtomicOutputSet files;
    files.add(fs::path(o.out_dir) / "report.json", report.dump(2) + "\n");
    files.add(fs::path(o.out_dir) / "frames.csv", csv.str());
    files.commit();
  }
  if (o.json) {
    json with = summary;
    with["timings"] = timings_json(timing, 2, "_ms");
    out << with.dump() << "\n";
    return 0;
  }
  if (g.quiet) return 0;
  out << std::fixed << std::setprecision(2);
  out << "checked " << o.motion << " (" << s.frames << " frames) against " << o.scene << "\n"
      << "  penetrating frames " << s.pct_frames_above_0 << " % (>1 %: " << s.pct_frames_above_1
      << " %, >2 %: " << s.pct_frames_above_2 << " %, >5 %: " << s.pct_frames_above_5 << " %)\n"
      << "  mean ratio " << std::setprecision(4) << s.mean_ratio << ", max " << s.max_ratio << std::setprecision(2)
      << ", max depth " << s.max_depth_cm << " cm, max volume " << s.max_volume_cm3 << " cm³\n"
      << "  obstacle frames " << s.pct_frames_obstacle << " %"
      << (scene.file.task_list || scene.file.start_on
              ? std::string(" (every object but the target of each frame's task)")
          : scene.target() ? " (every object but the target \"" + scene.target()->spec.name + "\")"
                           : " (every object: the scene names no target)");
  if (scene.target())
    out << ", in the target deeper than 3 cm " << s.pct_frames_target_beyond_contact << " % (max "
        << s.max_target_depth_cm << " cm)";
  if (outcome && outcome->goal)
    out << "\n  " << (outcome->success ? "success" : "not successful") << ": PE " << outcome->goal->pe_cm << " cm, RE "
        << outcome->goal->re_deg << " deg (anchor at " << summary["anchor_xz"][0].get<double>() << ", "
        << summary["anchor_xz"][1].get<double>() << ")";
  out << "\n  foot sliding " << std::setprecision(3) << s.foot_sliding_cm << " cm/frame over " << s.walking_frames
      << " walking frames\n" << std::setprecision(2);
  for (std::size_t i = 0; i < index.objects.size(); ++i)
    out << "  " << index.objects[i].name << ": " << s.object_pct_frames[i] << " % of frames, "
        << inside_method_words(index.objects[i].method) << " (" << index.objects[i].why << ")\n";
  double total = 0;
  for (const auto& [name, secs] : timing.stages()) total += secs;
  out << "  time " << std::setprecision(1) << total * 1000 << " ms";
  for (const auto& [name, secs] : timing.stages()) out << ", " << name << " " << secs * 1000;
  out << "\n";
  if (!o.out_dir.empty()) out << "  wrote " << o.out_dir << "/report.json, frames.csv\n";
  return 0;
}

}  // namespace

void add_check(CLI::App& app, const GlobalOptions& g, const Io& io, std::vector<Command>& commands) {
  auto co = std::make_shared<CheckCliOptions>();
  CLI::App* check = app.add_subcommand("check", "Per-frame penetration of a motion into a scene");
  check->add_option("SCENE", co->scene, "Scene file (JSON)")->required();
  check->add_option("MOTION", co->motion, "Motion (BVH; a .json sidecar beside it adds action labels)")->required();
  check->add_option("-o,--out", co->out_dir, "Output folder for report.json and frames.csv");
  check->add_option("--points", co->points, "Body surface points")->capture_default_str()->check(CLI::Range(1, 1000000));
  check->add_option("--height", co->height, "Body height in metres (scales the capsule radii)")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  check->add_option("--voxel", co->voxel, "Voxel size of the scene index in metres")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  add_bvh_units_option(check, co->bvh_units, "the BVH");
  add_joint_map_option(check, co->joint_map, "the BVH");
  check->add_flag("--json", co->json, "Print the summary as JSON");
  commands.push_back({check, [co, &g, io] { return run_check(*co, g, io.out, io.err); }});
}

}  // namespace waymark::cli
