#include "pipeline/commands.h"

#include <unistd.h>

#include <CLI/CLI.hpp>
#include <chrono>
#include <fstream>
#include <functional>
#include <iomanip>
#include <nlohmann/json.hpp>
#include <sstream>

#include "collision/penetration.h"
#include "core/atomic_file.h"
#include "core/error.h"
#include "core/hash.h"
#include "motion/bvh.h"
#include "motion/dataset.h"
#include "pipeline/dataset_builder.h"
#include "pipeline/evaluation.h"
#include "pipeline/plan_output.h"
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

// Progress on stderr: one updating line on a terminal, plain lines otherwise, nothing when
// quiet.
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
  EvalReport r = evaluate(o.reference, o.generated, opt);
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
    rep = check_penetration(index, clip, body, actions, g.threads);
  }
  const PenetrationSummary& s = rep.summary;
  json objects = json::array();
  for (std::size_t i = 0; i < index.objects.size(); ++i) {
    const auto& ob = index.objects[i];
    objects.push_back({{"name", ob.name},
                       {"inside_test", ob.method == InsideMethod::FirstHitRays ? "embree_first_hit_3_rays"
                                                                               : "nearest_face_pseudo_normal"},
                       {"why", ob.why},
                       {"pct_frames", round_to(s.object_pct_frames[i], 3)}});
  }
  double slide = 0;
  std::size_t slide_n = 0;
  for (std::size_t t = 1; t < rep.frames.size(); ++t) {
    const int a = rep.frames[t].action;
    if (!actions.empty() && a != kWalk && a != kIdle) continue;
    slide += rep.frames[t].foot_slide_cm;
    ++slide_n;
  }
  json summary = {{"frames", s.frames},
                  {"pct_frames_penetrating", round_to(s.pct_frames_above_0, 3)},
                  {"pct_frames_above_1pct", round_to(s.pct_frames_above_1, 3)},
                  {"pct_frames_above_2pct", round_to(s.pct_frames_above_2, 3)},
                  {"pct_frames_above_5pct", round_to(s.pct_frames_above_5, 3)},
                  {"mean_ratio", round_to(s.mean_ratio, 6)},
                  {"max_ratio", round_to(s.max_ratio, 6)},
                  {"max_depth_cm", round_to(s.max_depth_cm, 3)},
                  {"max_volume_cm3", round_to(s.max_volume_cm3, 2)},
                  {"foot_sliding_cm", round_to(slide_n ? slide / static_cast<double>(slide_n) : 0.0, 4)},
                  {"foot_sliding_frames", actions.empty() ? "all" : "walk and idle"}};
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
  csv << "sample,frame,time_s,action,penetration_ratio,max_depth_cm,volume_cm3,objects_hit,foot_slide_cm,contacts\n";
  char buf[256];
  for (std::size_t t = 0; t < rep.frames.size(); ++t) {
    const auto& f = rep.frames[t];
    std::string hit;
    for (std::size_t i = 0; i < index.objects.size(); ++i)
      if (f.object_ratio[i] > 0) hit += (hit.empty() ? "" : ";") + index.objects[i].name;
    std::string contacts;
    for (double c : f.contacts) contacts += c > 0.5 ? '1' : '0';
    std::snprintf(buf, sizeof buf, "0,%zu,%.4f,%s,%.6f,%.3f,%.2f,%s,%.4f,%s\n", t, t / clip.fps,
                  f.action >= 0 ? kActionNames[static_cast<std::size_t>(f.action)] : "", f.ratio, f.max_depth_cm,
                  f.volume_cm3, hit.c_str(), f.foot_slide_cm, contacts.c_str());
    csv << buf;
  }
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
  (void)err;
  return 0;
}

// ---- train ------------------------------------------------------------------------------
int run_train(TrainCommand c, const GlobalOptions& g, int argc, char** argv, std::ostream& out) {
  c.threads = g.threads;
  for (int i = 0; i < argc; ++i) c.command_line += (i ? " " : "") + std::string(i == 0 ? "waymark" : argv[i]);
  const bool tty = isatty(STDOUT_FILENO) != 0 && &out == &std::cout;
  run_train_command(c, [&](const std::string& l) {
    if (g.quiet) return;
    // One updating line on a terminal for step lines; plain lines otherwise.
    const bool step_line = l.find(": step ") != std::string::npos;
    if (tty && step_line)
      out << "\r" << l << "\033[K" << std::flush;
    else
      out << (tty ? "\r\033[K" : "") << l << "\n" << std::flush;
  });
  return 0;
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
  app.add_flag("-q,--quiet", g.quiet, "Print nothing but errors");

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
  train->add_option("--holdout", holdout, "Comma-separated take names kept out of training (validation)");
  train->add_option("--vq", tc.vq, "The trained goal_pose_vq model (for --stage goal_pose_gpt)");
  train->add_option("--checkpoint", tc.checkpoint, "Checkpoint folder (default OUT.ckpt)");
  train->add_flag("--resume", tc.resume, "Continue from the checkpoint folder");
  train->add_flag("--f32", tc.f32, "Store the weights as F32 (default F16)");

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
    if (eval->parsed()) return run_eval(eo, g, out, err);
    if (check->parsed()) return run_check(co, g, out, err);
    if (train->parsed()) {
      std::stringstream ss(holdout);
      for (std::string h; std::getline(ss, h, ',');)
        if (!h.empty()) tc.holdout.push_back(h);
      return run_train(tc, g, argc, argv, out);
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
