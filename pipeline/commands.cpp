#include "pipeline/commands.h"

#include <unistd.h>

#include <CLI/CLI.hpp>
#include <chrono>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <iomanip>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "collision/penetration.h"
#include "core/atomic_file.h"
#include "core/error.h"
#include "core/hash.h"
#include "motion/bvh.h"
#include "motion/dataset.h"
#include "motion/gltf.h"
#include "pipeline/dataset_builder.h"
#include "pipeline/evaluation.h"
#include "pipeline/generate.h"
#include "pipeline/plan_output.h"
#include "pipeline/view.h"
#include "planning/movingai.h"
#include "planning/route.h"
#include "scene/anchors.h"
#include "scene/scene.h"
#include "training/train_command.h"

namespace waymark {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

struct GlobalOptions {
  int threads = 0;
  bool quiet = false;
};

const char* inside_test_name(const MeshChecks& c) {
  return c.solid() ? "exact parity (closed, consistently oriented, no self-intersections)"
                   : "nearest-face normal sign (mesh is open or broken)";
}

// ---- inspect ----------------------------------------------------------------------------
struct InspectOptions {
  std::string scene;
  bool json = false;
};

int run_inspect(const InspectOptions& o, const GlobalOptions& g, std::ostream& out) {
  TimingContext timing;
  SceneLoadOptions lo;
  lo.threads = g.threads;
  Scene scene = load_scene(o.scene, lo, &timing);
  std::vector<Anchor> anchors;
  std::string anchor_error;
  if (scene.target()) {
    try {
      anchors = target_anchors(scene);
    } catch (const Error& e) {
      anchor_error = e.what();
    }
  }
  if (o.json) {
    json j;
    j["scene"] = o.scene;
    j["objects"] = json::array();
    for (const auto& obj : scene.objects) {
      const auto& c = obj.checks;
      j["objects"].push_back(
          {{"name", obj.spec.name},
           {"mesh", obj.spec.mesh.string()},
           {"triangles", c.triangles},
           {"vertices", c.vertices},
           {"bounds",
            {{"min", {round_to(obj.box.min.x(), 4), round_to(obj.box.min.y(), 4), round_to(obj.box.min.z(), 4)}},
             {"max", {round_to(obj.box.max.x(), 4), round_to(obj.box.max.y(), 4), round_to(obj.box.max.z(), 4)}}}},
           {"checks",
            {{"closed", c.closed},
             {"manifold", c.manifold},
             {"consistently_oriented", c.consistently_oriented},
             {"outward_oriented", c.outward_oriented},
             {"self_intersecting", c.self_intersecting},
             {"degenerate_faces", c.degenerate_faces},
             {"boundary_edges", c.boundary_edges},
             {"components", c.components},
             {"volume_m3", round_to(c.volume_m3, 6)}}},
           {"inside_test", c.solid() ? "parity" : "nearest_normal"},
           {"target", obj.spec.target},
           {"action", obj.spec.target ? json(action_name(obj.spec.action)) : json(nullptr)}});
    }
    json an = json::array();
    for (const auto& a : anchors)
      an.push_back(
          {{"position", {round_to(a.position.x(), 4), round_to(a.position.y(), 4), round_to(a.position.z(), 4)}},
           {"facing_deg", round_to(a.facing_deg, 2)},
           {"source", a.source}});
    j["anchors"] = an;
    if (!anchor_error.empty()) j["anchor_error"] = anchor_error;
    j["triangles"] = scene.triangle_count();
    out << j.dump(2) << "\n";
    return 0;
  }
  out << "scene " << o.scene << ": " << scene.objects.size() << " objects, " << scene.triangle_count()
      << " triangles\n";
  out << std::fixed << std::setprecision(3);
  for (const auto& obj : scene.objects) {
    out << "\n  " << obj.spec.name
        << (obj.spec.target ? std::string("  [target: ") + action_name(obj.spec.action) + "]" : "")
        << "\n    mesh        " << obj.spec.mesh.string() << "\n    triangles   " << obj.checks.triangles << " ("
        << obj.checks.vertices << " vertices, " << obj.checks.components << " components)"
        << "\n    bounds      [" << obj.box.min.x() << ", " << obj.box.min.y() << ", " << obj.box.min.z() << "] – ["
        << obj.box.max.x() << ", " << obj.box.max.y() << ", " << obj.box.max.z() << "] m"
        << "\n    checks      " << obj.checks.summary();
    if (obj.checks.volume_m3 > 0) out << ", volume " << obj.checks.volume_m3 << " m³";
    out << "\n    inside test " << inside_test_name(obj.checks) << "\n";
  }
  if (scene.target()) {
    out << "\n  anchors of \"" << scene.target()->spec.name << "\":\n";
    if (!anchor_error.empty()) out << "    none: " << anchor_error << "\n";
    for (std::size_t i = 0; i < anchors.size(); ++i) {
      const auto& a = anchors[i];
      out << "    [" << i << "] pelvis (" << a.position.x() << ", " << a.position.y() << ", " << a.position.z()
          << ") facing " << std::setprecision(1) << a.facing_deg << "°" << std::setprecision(3) << "  (" << a.source
          << ", surface " << a.surface_height << " m)\n";
    }
  }
  return 0;
}

// ---- plan -------------------------------------------------------------------------------
struct PlanCliOptions {
  std::string scene, out_dir, movingai_map, movingai_scen;
  double voxel = 0.05, radius = 0.25, spacing = 1.5;
  int anchor = 0;
  bool json = false;
};

int run_movingai(const PlanCliOptions& o, std::ostream& out) {
  MovingAiMap map = read_movingai_map(o.movingai_map);
  std::vector<MovingAiScenario> scen = read_movingai_scenarios(o.movingai_scen);
  AStar astar;
  const GridView view = map.view();
  for (std::size_t i = 0; i < scen.size(); ++i) {
    const auto& s = scen[i];
    if (s.map_width != map.width || s.map_height != map.height)
      throw Error(o.movingai_scen + ": scenario " + std::to_string(i) + " is for a " + std::to_string(s.map_width) +
                  "x" + std::to_string(s.map_height) + " map, but " + o.movingai_map + " is " +
                  std::to_string(map.width) + "x" + std::to_string(map.height));
    if (!view.inside(s.start_x, s.start_y) || !view.inside(s.goal_x, s.goal_y))
      throw Error(o.movingai_scen + ": scenario " + std::to_string(i) + " has a start or goal outside the map");
    auto t0 = std::chrono::steady_clock::now();
    AStarResult r = astar.search(view, {s.start_x, s.start_y}, {s.goal_x, s.goal_y});
    auto t1 = std::chrono::steady_clock::now();
    json line = {{"id", i},
                 {"length", r.found ? json(r.length) : json(nullptr)},
                 {"optimal", s.optimal},
                 {"expanded", r.expanded},
                 {"micros", std::chrono::duration_cast<std::chrono::microseconds>(t1 - t0).count()}};
    out << line.dump() << "\n";
  }
  return 0;
}

int run_plan(const PlanCliOptions& o, const GlobalOptions& g, std::ostream& out, std::ostream& err) {
  if (!o.movingai_map.empty() || !o.movingai_scen.empty()) {
    if (o.movingai_map.empty() || o.movingai_scen.empty())
      throw Error("--movingai and --scen go together", ErrorKind::Input);
    return run_movingai(o, out);
  }
  if (o.scene.empty()) throw Error("plan: give a SCENE file (or --movingai MAP --scen SCEN)");
  if (o.out_dir.empty()) throw Error("plan: give an output folder with -o DIR");
  TimingContext timing;
  SceneLoadOptions lo;
  lo.threads = g.threads;
  Scene scene = load_scene(o.scene, lo, &timing);
  PlanOptions po;
  po.voxel = o.voxel;
  po.body_radius = o.radius;
  po.anchor_index = o.anchor;
  po.milestones.spacing = o.spacing;
  po.threads = g.threads;
  ScenePlan plan = plan_scene(scene, po, &timing);
  // plan.json holds no timings, so the same inputs give byte-identical files.
  json j = plan_to_json(scene, plan, po, nullptr);
  std::string svg = plan_to_svg(scene, plan);
  ensure_output_dir(o.out_dir);
  AtomicOutputSet files;
  files.add(fs::path(o.out_dir) / "plan.json", j.dump(2) + "\n");
  files.add(fs::path(o.out_dir) / "plan.svg", svg);
  files.commit();
  if (!g.quiet)
    for (const auto& w : plan.warnings) err << "waymark: warning: " << w << "\n";
  if (o.json) {
    json with_timing = plan_to_json(scene, plan, po, &timing);
    out << with_timing.dump() << "\n";
  } else if (!g.quiet) {
    out << std::fixed << std::setprecision(2);
    out << "planned " << o.scene << " -> " << o.out_dir << "/plan.json, plan.svg\n";
    out << "  target \"" << scene.target()->spec.name << "\" (" << action_name(scene.target()->spec.action)
        << "), anchor (" << plan.anchor.position.x() << ", " << plan.anchor.position.z() << ") facing "
        << plan.anchor.facing_deg << "°, " << plan.anchors.size() << " candidate(s)\n";
    for (const auto& leg : plan.legs)
      out << "  leg " << leg.name << ": " << leg.length << " m, " << leg.milestones.size() << " guide milestones, "
          << leg.expanded << " cells expanded\n";
    double total = 0;
    for (const auto& [name, secs] : timing.stages()) total += secs;
    out << "  time " << std::setprecision(1) << total * 1000 << " ms (";
    bool first = true;
    for (const auto& [name, secs] : timing.stages()) {
      out << (first ? "" : ", ") << name << " " << secs * 1000;
      first = false;
    }
    out << ")\n";
  }
  return 0;
}

// Progress on stderr: one updating line on a terminal, plain lines otherwise, nothing with
// --quiet. Every command follows this; --json output goes to stdout, so progress never mixes
// with it.
std::function<void(const std::string&)> progress_printer(const GlobalOptions& g, std::ostream& err) {
  if (g.quiet) return {};
  const bool tty = ::isatty(STDERR_FILENO) != 0;
  return [&err, tty](const std::string& line) {
    if (tty)
      err << "\r\033[K" << line << std::flush;
    else
      err << line << "\n";
  };
}

// ---- dataset build -------------------------------------------------------------------
struct DatasetCliOptions {
  std::string data_dir, out_dir, bvh_units = "auto";
  bool json = false;
};

// `dataset scene`: the situation of a mocap take as a scene file — its object (the target,
// placed as in the take, the take's interaction goal as the anchor), the start at the first
// valid frame's root and the end at the last one's. Paths are written relative to the scene.
struct DatasetSceneOptions {
  std::string take, out, bvh_units = "auto";
  bool json = false;
};

int run_dataset_scene(const DatasetSceneOptions& o, const GlobalOptions& g, std::ostream& out) {
  const Take take = read_take(o.take, parse_length_unit(o.bvh_units));
  if (!take.object || take.object->mesh.empty())
    throw Error(take.sidecar.string() + ": the take has no object mesh to build a scene from");
  const auto [first, last] = take.valid.empty() ? std::make_pair(0, static_cast<int>(take.clip.frames.size()))
                                                : std::make_pair(take.valid.front().first, take.valid.back().second);
  const std::vector<GlobalPose> poses = forward_kinematics(take.clip);
  const Root r0 = root_of(poses[static_cast<std::size_t>(first)]);
  const Root r1 = root_of(poses[static_cast<std::size_t>(last - 1)]);
  bool lie = false;
  for (const auto& a : take.actions) lie = lie || a[kLie] > 0.5;
  const TakeObject& ob = *take.object;
  const fs::path scene_dir = fs::absolute(fs::path(o.out)).parent_path();
  json obj = {{"name", ob.name.empty() ? std::string("object") : ob.name},
              {"mesh", fs::relative(fs::absolute(ob.mesh), scene_dir).generic_string()},
              {"position", {ob.position.x(), ob.position.y(), ob.position.z()}},
              {"rotation_wxyz", {ob.rotation.w(), ob.rotation.x(), ob.rotation.y(), ob.rotation.z()}},
              {"scale", {ob.scale.x(), ob.scale.y(), ob.scale.z()}},
              {"target", true},
              {"action", lie ? "lie" : "sit"}};
  if (take.goal)
    obj["anchor"] = {{"position", {take.goal->position.x(), take.goal->position.y(), take.goal->position.z()}},
                     {"facing_deg", take.goal->facing_deg}};
  json scene = {{"waymark_scene", 1},
                {"objects", json::array({obj})},
                {"start",
                 {{"position", {round_to(r0.position.x(), 4), round_to(r0.position.y(), 4)}},
                  {"facing_deg", round_to(r0.facing_deg(), 2)}}}};
  // Takes that end seated or lying have no end point: the motion ends in the interaction.
  const auto& a_last = take.actions.empty() ? ActionWeights{} : take.actions[static_cast<std::size_t>(last - 1)];
  const bool ends_interacting = a_last[kSit] + a_last[kLie] > 0.5;
  if (!ends_interacting) scene["end"] = {{"position", {round_to(r1.position.x(), 4), round_to(r1.position.y(), 4)}}};
  ensure_output_dir(scene_dir);
  write_file_atomically(o.out, scene.dump(2) + "\n");
  if (o.json)
    out << json({{"scene", o.out},
                 {"take", take.name},
                 {"object", obj["name"]},
                 {"action", lie ? "lie" : "sit"},
                 {"has_end", !ends_interacting}})
               .dump()
        << "\n";
  else if (!g.quiet)
    out << "wrote " << o.out << " (" << take.name << ": " << obj["name"].get<std::string>() << ", "
        << (lie ? "lie" : "sit") << (ends_interacting ? ", ends in the interaction: no end point" : "") << ")\n";
  return 0;
}

int run_dataset_build(const DatasetCliOptions& o, const GlobalOptions& g, std::ostream& out, std::ostream& err) {
  DatasetBuildOptions opt;
  opt.threads = g.threads;
  opt.progress = progress_printer(g, err);
  opt.bvh_units = o.bvh_units;
  const auto t0 = std::chrono::steady_clock::now();
  DatasetBuildSummary s = build_dataset(o.data_dir, o.out_dir, opt);
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (opt.progress && ::isatty(STDERR_FILENO)) err << "\n";
  if (o.json) {
    json j = {{"takes", s.takes},
              {"frames", s.frames},
              {"data_hash", s.data_hash},
              {"files", s.files},
              {"seconds", round_to(secs, 2)}};
    for (const auto& [k, v] : s.samples) j["samples"][k] = v;
    j["skipped"] = json::array();
    for (const auto& [k, v] : s.skipped) j["skipped"].push_back({{"take", k}, {"reason", v}});
    out << j.dump() << "\n";
    return 0;
  }
  if (g.quiet) return 0;
  out << "built " << o.out_dir << " from " << s.takes << " takes (" << s.frames << " frames) in " << std::fixed
      << std::setprecision(1) << secs << " s, data hash " << s.data_hash << "\n";
  for (const auto& [k, v] : s.samples) out << "  " << std::left << std::setw(18) << k << v << " samples\n";
  for (const auto& [k, v] : s.skipped) out << "  skipped " << k << ": " << v << "\n";
  return 0;
}

// ---- eval ------------------------------------------------------------------------------
struct EvalCliOptions {
  std::string reference, generated, bvh_units = "auto";
  int fd_stride = 5;
  bool json = false;
};

json metrics_json(const MotionSetMetrics& m) {
  return {{"takes", m.takes},
          {"frames", m.frames},
          {"foot_sliding_cm", round_to(m.foot_sliding_cm, 4)},
          {"sliding_frames", m.sliding_frames},
          {"pe_cm", round_to(m.pe_cm, 3)},
          {"re_deg", round_to(m.re_deg, 3)},
          {"goal_takes", m.goal_takes},
          {"success_rate", round_to(m.success_rate, 4)},
          {"fd", round_to(m.fd, 4)},
          {"apd_motion", round_to(m.apd_motion, 4)},
          {"apd_trajectory_cm", round_to(m.apd_trajectory, 3)},
          {"apd_pose", round_to(m.apd_pose, 4)},
          {"apd_groups", m.apd_groups}};
}

int run_eval(const EvalCliOptions& o, const GlobalOptions& g, std::ostream& out, std::ostream& err) {
  EvalOptions opt;
  opt.fd_stride = o.fd_stride;
  opt.bvh_units = o.bvh_units;
  opt.threads = g.threads;
  opt.progress = progress_printer(g, err);
  EvalReport r = evaluate(o.reference, o.generated, opt);
  if (opt.progress && ::isatty(STDERR_FILENO)) err << "\r\033[K" << std::flush;
  if (!g.quiet)
    for (const auto& [k, v] : r.skipped) err << "waymark: warning: skipped " << k << ": " << v << "\n";
  if (o.json) {
    json j = {{"reference", metrics_json(r.reference)},
              {"generated", metrics_json(r.generated)},
              {"fd_reference_halves", round_to(r.fd_reference_halves, 4)}};
    out << j.dump() << "\n";
    return 0;
  }
  auto row = [&](const char* name, double a, double b, int prec, const char* unit) {
    out << "  " << std::left << std::setw(22) << name << std::right << std::setw(12) << std::fixed
        << std::setprecision(prec) << a << std::setw(12) << b << "  " << unit << "\n";
  };
  out << "  " << std::left << std::setw(22) << "metric" << std::right << std::setw(12) << "reference" << std::setw(12)
      << "generated"
      << "\n";
  row("takes", static_cast<double>(r.reference.takes), static_cast<double>(r.generated.takes), 0, "");
  row("frames", static_cast<double>(r.reference.frames), static_cast<double>(r.generated.frames), 0, "");
  row("foot sliding", r.reference.foot_sliding_cm, r.generated.foot_sliding_cm, 3, "cm/frame (walk, idle)");
  row("PE", r.reference.pe_cm, r.generated.pe_cm, 2, "cm");
  row("RE", r.reference.re_deg, r.generated.re_deg, 2, "deg");
  row("success", 100 * r.reference.success_rate, 100 * r.generated.success_rate, 1, "%");
  row("FD", r.reference.fd, r.generated.fd, 3, "(vs reference)");
  row("APD motion", r.reference.apd_motion, r.generated.apd_motion, 3, "");
  row("APD trajectory", r.reference.apd_trajectory, r.generated.apd_trajectory, 2, "cm");
  row("APD pose", r.reference.apd_pose, r.generated.apd_pose, 3, "");
  out << "  FD between the even and odd takes of the reference: " << std::setprecision(3) << r.fd_reference_halves
      << "\n";
  return 0;
}

// ---- reports shared by check and generate ----------------------------------------------------
const char* const kFramesCsvHeader =
    "sample,frame,time_s,action,penetration_ratio,max_depth_cm,volume_cm3,objects_hit,foot_slide_cm,contacts\n";

json objects_json(const SceneIndex& index, const std::vector<const PenetrationReport*>& reps) {
  json objects = json::array();
  for (std::size_t i = 0; i < index.objects.size(); ++i) {
    const auto& ob = index.objects[i];
    json pct = json::array();
    for (const auto* r : reps) pct.push_back(round_to(r->summary.object_pct_frames[i], 3));
    objects.push_back({{"name", ob.name},
                       {"inside_test", ob.method == InsideMethod::FirstHitRays ? "embree_first_hit_3_rays"
                                                                               : "nearest_face_pseudo_normal"},
                       {"why", ob.why},
                       {"pct_frames", reps.size() == 1 ? pct[0] : pct}});
  }
  return objects;
}

// Summary metrics of one motion; foot sliding over walk and idle frames when actions are known.
json penetration_summary_json(const PenetrationReport& rep, bool have_actions) {
  const PenetrationSummary& s = rep.summary;
  double slide = 0;
  std::size_t slide_n = 0;
  for (std::size_t t = 1; t < rep.frames.size(); ++t) {
    const int a = rep.frames[t].action;
    if (have_actions && a != kWalk && a != kIdle) continue;
    slide += rep.frames[t].foot_slide_cm;
    ++slide_n;
  }
  return {{"frames", s.frames},
          {"pct_frames_penetrating", round_to(s.pct_frames_above_0, 3)},
          {"pct_frames_above_1pct", round_to(s.pct_frames_above_1, 3)},
          {"pct_frames_above_2pct", round_to(s.pct_frames_above_2, 3)},
          {"pct_frames_above_5pct", round_to(s.pct_frames_above_5, 3)},
          {"mean_ratio", round_to(s.mean_ratio, 6)},
          {"max_ratio", round_to(s.max_ratio, 6)},
          {"max_depth_cm", round_to(s.max_depth_cm, 3)},
          {"max_volume_cm3", round_to(s.max_volume_cm3, 2)},
          {"foot_sliding_cm", round_to(slide_n ? slide / static_cast<double>(slide_n) : 0.0, 4)},
          {"foot_sliding_frames", have_actions ? "walk and idle" : "all"}};
}

void append_frames_csv(std::ostream& csv, int sample, const PenetrationReport& rep, const SceneIndex& index,
                       double fps) {
  char buf[512];
  for (std::size_t t = 0; t < rep.frames.size(); ++t) {
    const auto& f = rep.frames[t];
    std::string hit;
    for (std::size_t i = 0; i < index.objects.size(); ++i)
      if (f.object_ratio[i] > 0) hit += (hit.empty() ? "" : ";") + index.objects[i].name;
    std::string contacts;
    for (double c : f.contacts) contacts += c > 0.5 ? '1' : '0';
    std::snprintf(buf, sizeof buf, "%d,%zu,%.4f,%s,%.6f,%.3f,%.2f,%s,%.4f,%s\n", sample, t, t / fps,
                  f.action >= 0 ? kActionNames[static_cast<std::size_t>(f.action)] : "", f.ratio, f.max_depth_cm,
                  f.volume_cm3, hit.c_str(), f.foot_slide_cm, contacts.c_str());
    csv << buf;
  }
}

// ---- check ---------------------------------------------------------------------------
struct CheckCliOptions {
  std::string scene, motion, out_dir, bvh_units = "auto";
  int points = 2048;
  double height = 1.75, voxel = 0.05;
  bool json = false;
};

int run_check(const CheckCliOptions& o, const GlobalOptions& g, std::ostream& out, std::ostream& err) {
  TimingContext timing;
  SceneLoadOptions lo;
  lo.threads = g.threads;
  Scene scene = load_scene(o.scene, lo, &timing);
  if (scene.objects.empty()) throw Error(o.scene + ": the scene has no objects to check against");
  MotionClip clip;
  std::vector<ActionWeights> actions;
  {
    ScopedTimer t(&timing, "motion_load");
    const fs::path sidecar = fs::path(o.motion).replace_extension(".json");
    if (fs::exists(sidecar)) {
      Take take = read_take(o.motion, parse_length_unit(o.bvh_units));
      clip = take.clip;
      actions = take.actions;
    } else {
      BvhImportOptions bo;
      bo.units = parse_length_unit(o.bvh_units);
      clip = read_bvh(o.motion, bo).clip;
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
    // Long motions report their progress (one updating line on a terminal).
    const auto progress = progress_printer(g, err);
    if (progress && clip.frames.size() >= 2000)
      po.progress = [&](std::size_t done, std::size_t total) {
        progress("check: " + std::to_string(done) + "/" + std::to_string(total) + " frames");
      };
    rep = check_penetration(index, clip, body, actions, po);
    if (po.progress && ::isatty(STDERR_FILENO)) err << "\r\033[K" << std::flush;
  }
  const PenetrationSummary& s = rep.summary;
  const json objects = objects_json(index, {&rep});
  const json summary = penetration_summary_json(rep, !actions.empty());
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
  append_frames_csv(csv, 0, rep, index, clip.fps);
  if (!o.out_dir.empty()) {
    ensure_output_dir(o.out_dir);
    AtomicOutputSet files;
    files.add(fs::path(o.out_dir) / "report.json", report.dump(2) + "\n");
    files.add(fs::path(o.out_dir) / "frames.csv", csv.str());
    files.commit();
  }
  if (o.json) {
    json with = summary;
    json t = json::object();
    for (const auto& [name, secs] : timing.stages()) t[name + "_ms"] = round_to(secs * 1000, 2);
    with["timings"] = t;
    out << with.dump() << "\n";
    return 0;
  }
  if (g.quiet) return 0;
  out << std::fixed << std::setprecision(2);
  out << "checked " << o.motion << " (" << s.frames << " frames) against " << o.scene << "\n"
      << "  penetrating frames " << s.pct_frames_above_0 << " % (>1 %: " << s.pct_frames_above_1
      << " %, >2 %: " << s.pct_frames_above_2 << " %, >5 %: " << s.pct_frames_above_5 << " %)\n"
      << "  mean ratio " << std::setprecision(4) << s.mean_ratio << ", max " << s.max_ratio << std::setprecision(2)
      << ", max depth " << s.max_depth_cm << " cm, max volume " << s.max_volume_cm3 << " cm³\n";
  for (std::size_t i = 0; i < index.objects.size(); ++i)
    out << "  " << index.objects[i].name << ": " << s.object_pct_frames[i] << " % of frames, "
        << (index.objects[i].method == InsideMethod::FirstHitRays ? "Embree first-hit rays" : "nearest-face normal")
        << " (" << index.objects[i].why << ")\n";
  double total = 0;
  for (const auto& [name, secs] : timing.stages()) total += secs;
  out << "  time " << std::setprecision(1) << total * 1000 << " ms";
  for (const auto& [name, secs] : timing.stages()) out << ", " << name << " " << secs * 1000;
  out << "\n";
  if (!o.out_dir.empty()) out << "  wrote " << o.out_dir << "/report.json, frames.csv\n";
  return 0;
}

// ---- train ------------------------------------------------------------------------------
int run_train(TrainCommand c, bool as_json, const GlobalOptions& g, int argc, char** argv, std::ostream& out,
              std::ostream& err) {
  c.threads = g.threads;
  for (int i = 0; i < argc; ++i) c.command_line += (i ? " " : "") + std::string(i == 0 ? "waymark" : argv[i]);
  const auto progress = progress_printer(g, err);
  const bool tty = ::isatty(STDERR_FILENO) != 0;
  const TrainSummary s = run_train_command(c, [&](const std::string& l) {
    if (!progress) return;
    // Step lines update one line on a terminal; other lines stay.
    progress(l);
    if (tty && l.find(": step ") == std::string::npos) err << "\n";
  });
  if (progress && tty) err << "\r\033[K" << std::flush;
  if (as_json)
    out << json({{"model", s.model.string()},
                 {"card", s.card.string()},
                 {"stage", c.stage},
                 {"steps", s.steps},
                 {"resumed_at", s.first_step},
                 {"final_loss", round_to(s.final_loss, 6)},
                 {"validation_loss", s.validation_loss >= 0 ? json(round_to(s.validation_loss, 6)) : json()},
                 {"seconds", round_to(s.seconds, 1)}})
               .dump()
        << "\n";
  return 0;
}

// ---- generate ------------------------------------------------------------------------------
struct GenerateCliOptions {
  std::string scene, out_dir, models, start_pose, bvh_units = "cm", format = "bvh";
  int samples = 1, steps = 10, t_stop = 100, points = 2048;
  double eta = 1.0, guidance = 0.5, temperature = 1.0, voxel = 0.05, radius = 0.25;
  bool no_guidance = false, json = false;
  std::uint64_t seed = 0;
  std::string manifest, shard;  // batch mode
};

// $WAYMARK_MODELS, ./models, the installed models beside the binary
// (PREFIX/share/waymark/models for PREFIX/bin/waymark), then the source tree's.
std::filesystem::path default_models_dir() {
  if (const char* env = std::getenv("WAYMARK_MODELS")) return env;
  if (fs::is_directory("models")) return "models";
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    const fs::path installed = exe.parent_path().parent_path() / "share/waymark/models";
    if (fs::is_directory(installed, ec)) return installed;
  }
  return fs::path(WAYMARK_DEFAULT_MODELS);
}

GlobalPose start_pose_from(const std::string& spec) {
  std::string file = spec;
  int frame = 0;
  const auto colon = spec.rfind(':');
  if (colon != std::string::npos && colon + 1 < spec.size() &&
      spec.find_first_not_of("0123456789", colon + 1) == std::string::npos) {
    file = spec.substr(0, colon);
    frame = std::stoi(spec.substr(colon + 1));
  }
  const MotionClip clip = read_bvh(file).clip;
  if (frame < 0 || static_cast<std::size_t>(frame) >= clip.frames.size())
    throw Error(file + ": --start-pose frame " + std::to_string(frame) + " is outside the motion (0.." +
                std::to_string(static_cast<long>(clip.frames.size()) - 1) + ")");
  return forward_kinematics(clip.skeleton, clip.frames[static_cast<std::size_t>(frame)]);
}

int run_generate(const GenerateCliOptions& o, const GlobalOptions& g, std::ostream& out, std::ostream& err) {
  TimingContext timing;
  const auto t0 = std::chrono::steady_clock::now();
  const fs::path models_dir = o.models.empty() ? default_models_dir() : fs::path(o.models);
  const bool tty = isatty(STDERR_FILENO) != 0;
  const auto printer = progress_printer(g, err);
  auto progress = [&](const std::string& line) {
    if (printer) printer(line);
  };
  // Everything that can fail on input is checked before any work: models, scene, start pose.
  ensure_output_dir(o.out_dir);
  ModelSet models;
  {
    ScopedTimer t(&timing, "load_models");
    models = ModelSet::load(models_dir);
  }
  SceneLoadOptions lo;
  lo.threads = g.threads;
  Scene scene = load_scene(o.scene, lo, &timing);
  GenerateOptions go;
  go.samples = o.samples;
  go.steps = o.steps;
  go.eta = o.eta;
  go.guided = !o.no_guidance;
  go.guidance = o.guidance;
  go.t_stop = o.t_stop;
  go.temperature = o.temperature;
  go.seed = o.seed;
  go.threads = g.threads;
  go.plan.voxel = o.voxel;
  go.plan.body_radius = o.radius;
  go.plan.threads = g.threads;
  go.progress = progress;
  if (!o.start_pose.empty()) go.start_pose = start_pose_from(o.start_pose);
  set_engine_threads(g.threads);
  GenerateResult res = generate_motions(scene, models, go, &timing);

  progress("generate: collision check of " + std::to_string(res.samples.size()) + " samples");
  SceneIndex index;
  {
    ScopedTimer t(&timing, "scene_index");
    index = build_scene_index(scene, o.voxel, g.threads);
  }
  const LengthUnit units = parse_length_unit(o.bvh_units);
  AtomicOutputSet files;
  std::ostringstream csv;
  csv << kFramesCsvHeader;
  json samples = json::array();
  std::vector<PenetrationReport> reps;
  SvgSamples svg;
  const ScenePlan& plan0 = res.plans[0];
  for (std::size_t si = 0; si < res.samples.size(); ++si) {
    const GeneratedSample& smp = res.samples[si];
    if (res.samples.size() > 1)
      progress("generate: collision check of sample " + std::to_string(si + 1) + "/" +
               std::to_string(res.samples.size()));
    BodyProxy body;
    {
      ScopedTimer t(&timing, "body_proxy");
      body = build_body_proxy(smp.clip.skeleton, BodyShape{}, o.points);
    }
    {
      ScopedTimer t(&timing, "collision");
      reps.push_back(check_penetration(index, smp.clip, body, smp.actions, g.threads));
    }
    const PenetrationReport& rep = reps.back();
    append_frames_csv(csv, static_cast<int>(si), rep, index, smp.clip.fps);
    // Goal errors at the interaction frame: pelvis vs anchor, root facing vs anchor facing.
    const ScenePlan* plan = &res.plans[static_cast<std::size_t>(smp.plan)];
    const GlobalPose at =
        forward_kinematics(smp.clip.skeleton, smp.clip.frames[static_cast<std::size_t>(smp.interaction_frame)]);
    const double pe = (at.position[kPelvis] - plan->anchor.position).norm();
    // The body's own facing (hips and shoulders of the written pose), not the planned root.
    const Root r = root_of(at);
    const double re = std::abs(std::remainder(r.facing_deg() - plan->anchor.facing_deg, 360.0));
    double peak = 0, last = 0;
    for (std::size_t f = 0; f < smp.actions.size(); ++f) {
      const double w = smp.actions[f][kSit] + smp.actions[f][kLie];
      peak = std::max(peak, w);
      last = w;
    }
    const bool has_end = plan0.has_end;
    const bool success = pe < 0.3 && peak > 0.7 && (!has_end || last < 0.3);
    json sj = penetration_summary_json(rep, true);
    sj["sample"] = si;
    sj["anchor"] = smp.anchor;
    sj["pe_m"] = round_to(pe, 4);
    sj["re_deg"] = round_to(re, 2);
    sj["interaction_peak"] = round_to(peak, 3);
    sj["interaction_last"] = round_to(last, 3);
    sj["success"] = success;
    json legs = json::array();
    for (const auto& l : smp.legs)
      legs.push_back({{"name", l.name}, {"first_frame", l.first_frame}, {"frames", l.frames}});
    sj["legs"] = legs;
    samples.push_back(sj);

    // sample_NNN.json: a dataset-style sidecar (readable by check and eval) plus the roots,
    // contacts and stage boundaries.
    json roots = json::array(), contacts = json::array(), names = json::array(), values = json::array();
    for (std::size_t f = 0; f < smp.roots.size(); ++f) {
      roots.push_back({round_to(smp.roots[f].position.x(), 4), round_to(smp.roots[f].position.y(), 4),
                       round_to(smp.roots[f].facing_deg(), 2)});
      json c = json::array();
      for (double v : smp.contacts[f]) c.push_back(static_cast<int>(v));
      contacts.push_back(c);
    }
    for (int a = 0; a < kActions; ++a) {
      names.push_back(kActionNames[static_cast<std::size_t>(a)]);
      json v = json::array();
      for (const auto& w : smp.actions) v.push_back(round_to(w[static_cast<std::size_t>(a)], 4));
      values.push_back(v);
    }
    json legs_out = json::array();
    std::vector<Eigen::Vector2d> traj, ms;
    for (const auto& r2 : smp.roots) traj.push_back(r2.position);
    for (const auto& l : smp.legs) {
      json m = json::array();
      for (const auto& mr : l.milestones) {
        m.push_back({round_to(mr.position.x(), 4), round_to(mr.position.y(), 4), round_to(mr.facing_deg(), 2)});
        ms.push_back(mr.position);
      }
      legs_out.push_back({{"name", l.name}, {"first_frame", l.first_frame}, {"frames", l.frames}, {"milestones", m}});
    }
    // The plan this sample followed: its A* path and guide milestones per leg.
    json plan_legs = json::array();
    for (const auto& pl : plan->legs) {
      json path = json::array(), guide = json::array();
      for (const auto& p : pl.path) path.push_back({round_to(p.x(), 3), round_to(p.y(), 3)});
      for (const auto& gm : pl.milestones)
        guide.push_back({round_to(gm.position.x(), 3), round_to(gm.position.y(), 3), round_to(gm.facing_deg, 2)});
      plan_legs.push_back({{"name", pl.name}, {"path", path}, {"guide_milestones", guide}});
    }
    json plan_j = {{"start", {round_to(plan->start.x(), 4), round_to(plan->start.y(), 4)}},
                   {"end", plan->has_end ? json({round_to(plan->end.x(), 4), round_to(plan->end.y(), 4)}) : json()},
                   {"legs", plan_legs}};
    svg.trajectories.push_back(traj);
    svg.milestones.push_back(ms);
    json motion = {{"waymark_motion", 1},
                   {"fps", 30},
                   {"frames", smp.clip.frames.size()},
                   {"valid_ranges", json::array({json::array({1, smp.clip.frames.size()})})},
                   {"labels", {{"names", names}, {"values", values}}},
                   {"object", {{"name", scene.target()->spec.name}, {"mesh", nullptr}}},
                   {"interaction_goal",
                    {{"position",
                      {round_to(plan->anchor.position.x(), 4), round_to(plan->anchor.position.y(), 4),
                       round_to(plan->anchor.position.z(), 4)}},
                     {"facing_deg", round_to(plan->anchor.facing_deg, 2)}}},
                   {"seed", o.seed},
                   {"sample", si},
                   {"anchor", smp.anchor},
                   {"interaction_frame", smp.interaction_frame},
                   {"milestone_frames", smp.milestone_frames},
                   {"legs", legs_out},
                   {"plan", plan_j},
                   {"root", roots},
                   {"contacts", contacts}};
    char name[32];
    std::snprintf(name, sizeof name, "sample_%03zu", si);
    if (o.format != "gltf") files.add(fs::path(o.out_dir) / (std::string(name) + ".bvh"), write_bvh(smp.clip, units));
    if (o.format != "bvh") files.add(fs::path(o.out_dir) / (std::string(name) + ".glb"), write_glb(smp.clip, name));
    files.add(fs::path(o.out_dir) / (std::string(name) + ".json"), motion.dump(1) + "\n");
  }
  std::vector<const PenetrationReport*> rp;
  for (const auto& r : reps) rp.push_back(&r);
  json model_hashes = json::object();
  for (const auto& [stage, hash] : models.files) model_hashes[stage] = hash;
  json timings = json::object();
  for (const auto& [name, secs] : timing.stages()) timings[name] = round_to(secs * 1000, 1);
  const double total = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  timings["total"] = round_to(total * 1000, 1);
  json report = {{"waymark_report", 1},
                 {"command", "generate"},
                 {"inputs",
                  {{"scene", fs::path(o.scene).filename().string()},
                   // Relative to the output folder, for `waymark view`.
                   {"scene_path", fs::relative(fs::absolute(o.scene), fs::absolute(o.out_dir)).generic_string()},
                   {"scene_hash", fnv1a_hex(o.scene)},
                   {"models", model_hashes}}},
                 {"options",
                  {{"samples", o.samples},
                   {"ddim_steps", o.steps},
                   {"eta", o.eta},
                   {"guidance", o.no_guidance ? json(nullptr) : json(o.guidance)},
                   {"t_stop", o.t_stop},
                   {"temperature", o.temperature},
                   {"seed", o.seed},
                   {"surface_points", o.points},
                   {"voxel_m", o.voxel},
                   {"body_radius_m", o.radius},
                   {"bvh_units", o.bvh_units},
                   {"format", o.format}}},
                 {"objects", objects_json(index, rp)},
                 {"samples", samples},
                 {"timings_ms", timings}};
  files.add(fs::path(o.out_dir) / "report.json", report.dump(2) + "\n");
  files.add(fs::path(o.out_dir) / "frames.csv", csv.str());
  files.add(fs::path(o.out_dir) / "plan.svg", plan_to_svg(scene, plan0, &svg));
  files.commit();
  if (tty && printer) err << "\r\033[K" << std::flush;
  if (o.json) {
    out << json({{"out", o.out_dir}, {"samples", samples}, {"timings_ms", timings}}).dump() << "\n";
    return 0;
  }
  if (g.quiet) return 0;
  out << std::fixed << std::setprecision(2);
  out << "generated " << res.samples.size() << " sample" << (res.samples.size() == 1 ? "" : "s") << " for " << o.scene
      << " in " << total << " s -> " << o.out_dir << "\n";
  for (const auto& sj : samples)
    out << "  sample " << sj["sample"].get<int>() << ": " << sj["frames"].get<std::size_t>() << " frames, "
        << (sj["success"].get<bool>() ? "success" : "not successful") << ", PE " << sj["pe_m"].get<double>()
        << " m, RE " << sj["re_deg"].get<double>() << " deg, penetrating frames "
        << sj["pct_frames_penetrating"].get<double>() << " %, foot sliding " << sj["foot_sliding_cm"].get<double>()
        << " cm/frame\n";
  out << "  time:";
  for (const auto& [name, secs] : timing.stages())
    out << " " << name << " " << std::setprecision(0) << secs * 1000 << " ms";
  out << "\n";
  return 0;
}

// ---- view -------------------------------------------------------------------------------
struct ViewCliOptions {
  std::string out_dir, scene, page;
  bool json = false;
};

int run_view(const ViewCliOptions& o, const GlobalOptions& g, std::ostream& out) {
  ViewOptions vo;
  vo.out_dir = o.out_dir;
  vo.scene = o.scene;
  const std::string html = build_view_html(vo);
  const fs::path page = o.page.empty() ? fs::path(o.out_dir) / "view.html" : fs::path(o.page);
  ensure_output_dir(fs::absolute(page).parent_path());
  write_file_atomically(page, html);
  if (o.json) {
    out << json({{"page", page.string()}, {"bytes", html.size()}}).dump() << "\n";
  } else if (!g.quiet) {
    out << "wrote " << page.string() << " (" << (html.size() + 512) / 1024
        << " KiB, self-contained: open it in a web browser)\n";
  }
  return 0;
}

// ---- generate --manifest (batch) ----------------------------------------------------------
struct ManifestEntry {
  std::size_t index = 0;  // among the manifest's scenes, from 0
  int line = 0;
  fs::path scene;
  std::string name;  // output folder under -o
};

// One scene per line ("SCENE [NAME]"); blank lines and lines starting with # are skipped;
// relative paths are relative to the manifest's folder. NAME defaults to the scene's index
// (4 digits) and its folder's name, e.g. 0003-armchair.
std::vector<ManifestEntry> read_manifest(const fs::path& path) {
  std::ifstream in(path);
  if (!in) throw Error(path.string() + ": cannot read the manifest");
  std::vector<ManifestEntry> out;
  std::set<std::string> names;
  std::string line;
  for (int n = 1; std::getline(in, line); ++n) {
    std::istringstream ss(line);
    std::string scene, name, extra;
    if (!(ss >> scene) || scene[0] == '#') continue;
    ss >> name;
    if (ss >> extra) throw Error(path.string() + ":" + std::to_string(n) + ": expected 'SCENE [NAME]', got more");
    ManifestEntry e;
    e.index = out.size();
    e.line = n;
    e.scene = fs::path(scene).is_absolute() ? fs::path(scene) : path.parent_path() / scene;
    if (name.empty()) {
      char buf[16];
      std::snprintf(buf, sizeof buf, "%04zu-", e.index);
      std::string base = fs::absolute(e.scene).parent_path().filename().string();
      if (base.empty()) base = e.scene.stem().string();
      name = buf + base;
    }
    if (name.find('/') != std::string::npos || name == "." || name == "..")
      throw Error(path.string() + ":" + std::to_string(n) + ": NAME '" + name + "' must be a plain folder name");
    if (!names.insert(name).second)
      throw Error(path.string() + ":" + std::to_string(n) + ": output name '" + name + "' is used twice");
    e.name = name;
    out.push_back(e);
  }
  if (out.empty()) throw Error(path.string() + ": the manifest lists no scenes");
  return out;
}

// "I/N" with 0 <= I < N.
std::pair<std::size_t, std::size_t> parse_shard(const std::string& s) {
  const auto slash = s.find('/');
  std::size_t i = 0, n = 0;
  try {
    if (slash == std::string::npos) throw std::invalid_argument("");
    std::size_t used = 0;
    i = std::stoul(s.substr(0, slash), &used);
    if (used != slash) throw std::invalid_argument("");
    n = std::stoul(s.substr(slash + 1), &used);
    if (used != s.size() - slash - 1) throw std::invalid_argument("");
  } catch (const std::logic_error&) {
    throw Error("--shard '" + s + "': expected I/N, e.g. 0/4 (the first of four shards)");
  }
  if (n == 0 || i >= n) throw Error("--shard '" + s + "': needs 0 <= I < N");
  return {i, n};
}

// Runs `generate` for this shard's scenes of the manifest, each into OUT/NAME. A scene that
// fails is reported and the others still run; the exit status is that of the first failure.
// OUT/shard-I-of-N.json lists every scene of the shard with its status.
int run_generate_batch(const GenerateCliOptions& o, const GlobalOptions& g, std::ostream& out, std::ostream& err) {
  if (!o.scene.empty()) throw Error("generate: give either SCENE or --manifest, not both");
  const std::vector<ManifestEntry> all = read_manifest(o.manifest);
  const auto [shard, shards] = o.shard.empty() ? std::make_pair(std::size_t{0}, std::size_t{1}) : parse_shard(o.shard);
  std::vector<ManifestEntry> mine;
  for (const auto& e : all)
    if (e.index % shards == shard) mine.push_back(e);
  ensure_output_dir(o.out_dir);
  const auto progress = progress_printer(g, err);
  json listing = json::array();
  int status = 0;
  std::size_t failed = 0;
  for (std::size_t k = 0; k < mine.size(); ++k) {
    const ManifestEntry& e = mine[k];
    if (progress) {
      progress("batch: scene " + std::to_string(k + 1) + "/" + std::to_string(mine.size()) + " " + e.scene.string());
      if (::isatty(STDERR_FILENO)) err << "\n";
    }
    GenerateCliOptions one = o;
    one.manifest.clear();
    one.scene = e.scene.string();
    one.out_dir = (fs::path(o.out_dir) / e.name).string();
    json item = {{"index", e.index}, {"scene", e.scene.string()}, {"out", one.out_dir}};
    try {
      run_generate(one, g, out, err);
      item["status"] = "ok";
    } catch (const Error& ex) {
      const std::string what = o.manifest + ":" + std::to_string(e.line) + ": " + ex.what();
      err << "waymark: error: " << what << "\n";
      item["status"] = "failed";
      item["error"] = what;
      std::error_code ec;
      fs::remove(one.out_dir, ec);  // only if empty: nothing of a failed scene is left
      item["exit_code"] = static_cast<int>(ex.kind());
      if (status == 0) status = static_cast<int>(ex.kind());
      ++failed;
    }
    listing.push_back(item);
  }
  char name[64];
  std::snprintf(name, sizeof name, "shard-%zu-of-%zu.json", shard, shards);
  write_file_atomically(
      fs::path(o.out_dir) / name,
      json({{"manifest", o.manifest}, {"shard", shard}, {"shards", shards}, {"scenes", listing}}).dump(2) + "\n");
  if (!g.quiet && !o.json)
    out << "batch: " << mine.size() - failed << " of " << mine.size() << " scenes of shard " << shard << "/" << shards
        << " done (" << all.size() << " in the manifest) -> " << o.out_dir << "/" << name << "\n";
  return status;
}

}  // namespace

int run_cli(int argc, char** argv, std::ostream& out, std::ostream& err) {
  CLI::App app{"Waymark: long human motions in cluttered 3D scenes, and their penetration of the scene"};
  app.require_subcommand(1);
  app.fallthrough();  // global options (--threads, --quiet) may also follow the subcommand
  app.set_version_flag("--version", "waymark 0.1.0");
  GlobalOptions g;
  app.add_option("--threads", g.threads, "Worker threads (default: all cores; results do not depend on it)")
      ->check(CLI::NonNegativeNumber);
  app.add_flag("-q,--quiet", g.quiet, "No progress and no summaries (errors and --json results still print)");

  InspectOptions io;
  CLI::App* inspect = app.add_subcommand("inspect", "Show a scene's objects, mesh checks and anchors");
  inspect->add_option("SCENE", io.scene, "Scene file (JSON)")->required();
  inspect->add_flag("--json", io.json, "Machine-readable output");

  PlanCliOptions po;
  CLI::App* plan = app.add_subcommand("plan", "Plan the walking path and guide milestones of a scene");
  plan->add_option("SCENE", po.scene, "Scene file (JSON)");
  plan->add_option("-o,--out", po.out_dir, "Output folder for plan.json and plan.svg");
  plan->add_option("--voxel", po.voxel, "Voxel / map cell size in metres")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  plan->add_option("--radius", po.radius, "Body radius for inflation in metres")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  plan->add_option("--spacing", po.spacing, "Guide milestone spacing in metres")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  plan->add_option("--anchor", po.anchor, "Which anchor candidate to approach (0 = best)")->capture_default_str();
  plan->add_flag("--json", po.json, "Print plan.json to stdout as one line");
  plan->add_option("--movingai", po.movingai_map, "Moving AI .map file (benchmark mode)");
  plan->add_option("--scen", po.movingai_scen, "Moving AI .map.scen file (benchmark mode)");

  DatasetCliOptions dso;
  CLI::App* dataset = app.add_subcommand("dataset", "Motion datasets");
  dataset->require_subcommand(1);
  CLI::App* dbuild = dataset->add_subcommand("build", "Write the training arrays of every model stage");
  dbuild->add_option("DATA_DIR", dso.data_dir, "Dataset folder (BVH + JSON takes, as formats.md)")->required();
  dbuild->add_option("-o,--out", dso.out_dir, "Output folder for the feature files")->required();
  dbuild->add_flag("--json", dso.json, "Machine-readable summary");
  DatasetSceneOptions dsc;
  CLI::App* dscene = dataset->add_subcommand("scene", "Write the scene of a take (its object, start and end)");
  dscene->add_option("TAKE", dsc.take, "The take's BVH (its .json sidecar beside it)")->required();
  dscene->add_option("-o,--out", dsc.out, "Scene file to write")->required();
  dscene->add_flag("--json", dsc.json, "Print what was written as JSON");
  dscene->add_option("--bvh-units", dsc.bvh_units, "Length unit of the BVH: auto, m, cm, mm, in")
      ->capture_default_str()
      ->check(CLI::IsMember({"auto", "m", "cm", "mm", "in"}));
  dbuild->add_option("--bvh-units", dso.bvh_units, "Length unit of the BVH files: auto, m, cm, mm, in")
      ->capture_default_str()
      ->check(CLI::IsMember({"auto", "m", "cm", "mm", "in"}));

  EvalCliOptions eo;
  CLI::App* eval = app.add_subcommand("eval", "Motion metrics of a set of motions against a reference set");
  eval->add_option("--reference", eo.reference, "Reference dataset folder")->required();
  eval->add_option("--generated", eo.generated, "Folder of motions to evaluate (BVH + JSON)")->required();
  eval->add_option("--fd-stride", eo.fd_stride, "Frames between FD samples")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  eval->add_flag("--json", eo.json, "Machine-readable output");
  eval->add_option("--bvh-units", eo.bvh_units, "Length unit of the BVH files: auto, m, cm, mm, in")
      ->capture_default_str()
      ->check(CLI::IsMember({"auto", "m", "cm", "mm", "in"}));

  CheckCliOptions co;
  CLI::App* check = app.add_subcommand("check", "Per-frame penetration of a motion into a scene");
  check->add_option("SCENE", co.scene, "Scene file (JSON)")->required();
  check->add_option("MOTION", co.motion, "Motion (BVH; a .json sidecar beside it adds action labels)")->required();
  check->add_option("-o,--out", co.out_dir, "Output folder for report.json and frames.csv");
  check->add_option("--points", co.points, "Body surface points")->capture_default_str()->check(CLI::Range(1, 1000000));
  check->add_option("--height", co.height, "Body height in metres (scales the capsule radii)")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  check->add_option("--voxel", co.voxel, "Voxel size of the scene index in metres")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  check->add_option("--bvh-units", co.bvh_units, "Length unit of the BVH: auto, m, cm, mm, in")
      ->capture_default_str()
      ->check(CLI::IsMember({"auto", "m", "cm", "mm", "in"}));
  check->add_flag("--json", co.json, "Print the summary as JSON");

  GenerateCliOptions gco;
  CLI::App* gen = app.add_subcommand("generate", "Generate motions for a scene with the trained models");
  gen->add_option("SCENE", gco.scene, "Scene file (JSON) with one target object");
  gen->add_option("--manifest", gco.manifest, "Batch mode: a file of scenes, one per line ('SCENE [NAME]')");
  gen->add_option("--shard", gco.shard, "Batch mode: run only shard I of N of the manifest (I/N, I from 0)");
  gen->add_option("-o,--out", gco.out_dir, "Output folder (BVH, JSON, report.json, frames.csv, plan.svg)")->required();
  gen->add_option("--models", gco.models, "Model folder (default: $WAYMARK_MODELS, ./models, or the shipped models)");
  gen->add_option("--samples", gco.samples, "Motions to draw (one batch)")
      ->capture_default_str()
      ->check(CLI::Range(1, 256));
  gen->add_option("--steps", gco.steps, "DDIM steps per diffusion stage")
      ->capture_default_str()
      ->check(CLI::Range(1, 1000));
  gen->add_option("--eta", gco.eta, "DDIM eta (0 deterministic, 1 DDPM-like)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 1.0));
  gen->add_option("--guidance", gco.guidance, "A* guidance weight s of eq. 3 (1 = off)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 1.0));
  gen->add_option("--t-stop", gco.t_stop, "Guidance applies while t >= t_stop")
      ->capture_default_str()
      ->check(CLI::Range(0, 999));
  gen->add_flag("--no-guidance", gco.no_guidance, "No A* injection; K from the length head");
  gen->add_option("--temperature", gco.temperature, "Goal-pose code sampling temperature (0 = most likely)")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  gen->add_option("--seed", gco.seed, "Random seed (same seed and inputs give identical outputs)")
      ->capture_default_str();
  gen->add_option("--start-pose", gco.start_pose, "Start pose from a BVH frame: FILE[:FRAME] (default: standing)");
  gen->add_option("--bvh-units", gco.bvh_units, "Length unit of the written BVH: m or cm")
      ->capture_default_str()
      ->check(CLI::IsMember({"m", "cm"}));
  gen->add_option("--format", gco.format, "Motion files: bvh, gltf (binary .glb, metres) or both")
      ->capture_default_str()
      ->check(CLI::IsMember({"bvh", "gltf", "both"}));
  gen->add_option("--points", gco.points, "Body surface points for the collision check")
      ->capture_default_str()
      ->check(CLI::Range(1, 1000000));
  gen->add_option("--voxel", gco.voxel, "Voxel / map cell size in metres")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  gen->add_option("--radius", gco.radius, "Body radius for the path planner in metres")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  gen->add_flag("--json", gco.json, "Print the per-sample summary as JSON");

  ViewCliOptions vco;
  CLI::App* view = app.add_subcommand("view", "Write an HTML page that plays the motions of a generate folder");
  view->add_option("OUT_DIR", vco.out_dir, "Folder written by 'waymark generate'")->required();
  view->add_option("-o,--out", vco.page, "Page to write (default OUT_DIR/view.html)");
  view->add_option("--scene", vco.scene, "Scene file (default: the one recorded in OUT_DIR/report.json)");
  view->add_flag("--json", vco.json, "Print the page's path and size as JSON");

  TrainCommand tc;
  std::string holdout;
  CLI::App* train = app.add_subcommand("train", "Train one model stage on the feature files of 'dataset build'");
  train
      ->add_option("--stage", tc.stage,
                   "goal_pose_vq, goal_pose_gpt, milestone_points, trajectory, milestone_poses, infilling")
      ->required()
      ->check(CLI::IsMember(
          {"goal_pose_vq", "goal_pose_gpt", "milestone_points", "trajectory", "milestone_poses", "infilling"}));
  train->add_option("--data", tc.data, "Feature folder written by 'waymark dataset build'")->required();
  train->add_option("-o,--out", tc.out, "Model file to write (a model card NAME.md is written beside it)")->required();
  train->add_option("--steps", tc.steps, "Optimizer steps (default 3000 for the VQ-VAE, else 2000)")
      ->check(CLI::PositiveNumber);
  train->add_option("--batch", tc.batch, "Batch size")->capture_default_str()->check(CLI::PositiveNumber);
  train->add_option("--d-model", tc.d_model, "Transformer width")->capture_default_str()->check(CLI::Range(8, 4096));
  train->add_option("--layers", tc.layers, "Transformer layers")->capture_default_str()->check(CLI::Range(1, 64));
  train->add_option("--heads", tc.heads, "Attention heads")->capture_default_str()->check(CLI::Range(1, 64));
  train->add_option("--ff", tc.ff, "Feed-forward width (default 4 x d-model)")->check(CLI::PositiveNumber);
  train->add_option("--lr", tc.lr, "Learning rate (default 1e-4 diffusion, 3e-4 VQ-VAE and GPT)")
      ->check(CLI::PositiveNumber);
  train->add_option("--seed", tc.seed, "Random seed")->capture_default_str();
  train
      ->add_option("--t-power", tc.t_power,
                   "Diffusion steps drawn as T * u^p: 1 uniform, > 1 more low-noise steps (see docs/design-notes.md)")
      ->capture_default_str()
      ->check(CLI::Range(0.1, 10.0));
  train
      ->add_option("--skip-sigma", tc.skip_sigma,
                   "Skip preconditioning of the denoiser with this data std (0 = off; 0.33 suits SAMP)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 10.0));
  train->add_option("--holdout", holdout, "Comma-separated take names kept out of training (validation)");
  train->add_option("--vq", tc.vq, "The trained goal_pose_vq model (for --stage goal_pose_gpt)");
  train->add_option("--checkpoint", tc.checkpoint, "Checkpoint folder (default OUT.ckpt)");
  train->add_flag("--resume", tc.resume, "Continue from the checkpoint folder");
  train->add_flag("--f32", tc.f32, "Store the weights as F32 (default F16)");
  bool train_json = false;
  train->add_flag("--json", train_json, "Print a summary of the run as JSON (progress stays on stderr)");

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    out << app.help();
    return 0;
  } catch (const CLI::CallForAllHelp& e) {
    out << app.help("", CLI::AppFormatMode::All);
    return 0;
  } catch (const CLI::CallForVersion& e) {
    out << e.what() << "\n";
    return 0;
  } catch (const CLI::ParseError& e) {
    err << "waymark: error: " << e.what() << "\n";
    err << "run 'waymark --help' for usage\n";
    return 2;
  }
  try {
    if (inspect->parsed()) return run_inspect(io, g, out);
    if (plan->parsed()) return run_plan(po, g, out, err);
    if (dbuild->parsed()) return run_dataset_build(dso, g, out, err);
    if (dscene->parsed()) return run_dataset_scene(dsc, g, out);
    if (eval->parsed()) return run_eval(eo, g, out, err);
    if (check->parsed()) return run_check(co, g, out, err);
    if (gen->parsed()) {
      if (!gco.manifest.empty()) return run_generate_batch(gco, g, out, err);
      if (!gco.shard.empty()) throw Error("generate: --shard needs --manifest");
      if (gco.scene.empty()) throw Error("generate: give a SCENE file (or --manifest FILE)");
      return run_generate(gco, g, out, err);
    }
    if (view->parsed()) return run_view(vco, g, out);
    if (train->parsed()) {
      std::stringstream ss(holdout);
      for (std::string h; std::getline(ss, h, ',');)
        if (!h.empty()) tc.holdout.push_back(h);
      return run_train(tc, train_json, g, argc, argv, out, err);
    }
  } catch (const Error& e) {
    err << "waymark: error: " << e.what() << "\n";
    return static_cast<int>(e.kind());
  } catch (const std::exception& e) {
    err << "waymark: internal error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}

}  // namespace waymark
