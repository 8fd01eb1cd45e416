// waymark plan SCENE -o DIR: the walking path and guide milestones (plan.json, plan.svg);
// plan --movingai MAP --scen SCEN: the A* benchmark mode (one JSON line per scenario).
#include <chrono>
#include <iomanip>
#include <nlohmann/json.hpp>

#include "core/atomic_file.h"
#include "core/error.h"
#include "pipeline/cli/cli.h"
#include "pipeline/plan_output.h"
#include "planning/movingai.h"
#include "planning/route.h"
#include "scene/scene.h"

namespace waymark::cli {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

struct PlanCliOptions {
  std::string scene, out_dir, movingai_map, movingai_scen;
  double voxel = 0.05, radius = 0.25, spacing = 1.0;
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
    for (std::size_t i = 0; i < plan.tasks.size(); ++i) {
      const PlannedTask& t = plan.tasks[i];
      out << "  " << (t.label == "target" ? std::string("target") : t.label) << " \""
          << scene.objects[static_cast<std::size_t>(t.object)].spec.name << "\" (" << action_name(t.action)
          << "), anchor (" << t.anchor.position.x() << ", " << t.anchor.position.z() << ") facing "
          << t.anchor.facing_deg << "°, " << plan.map->anchors[i].size() << " candidate(s)\n";
    }
    for (const auto& leg : plan.legs)
      out << "  leg " << leg.name << " (" << plan.tasks[static_cast<std::size_t>(leg.task)].label << "): " << leg.length
          << " m, " << leg.milestones.size() << " guide milestones, " << leg.expanded << " cells expanded\n";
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

}  // namespace

void add_plan(CLI::App& app, const GlobalOptions& g, const Io& io, std::vector<Command>& commands) {
  auto po = std::make_shared<PlanCliOptions>();
  CLI::App* plan = app.add_subcommand("plan", "Plan the walking path and guide milestones of a scene");
  plan->add_option("SCENE", po->scene, "Scene file (JSON)");
  plan->add_option("-o,--out", po->out_dir, "Output folder for plan.json and plan.svg");
  plan->add_option("--voxel", po->voxel, "Voxel / map cell size in metres")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  plan->add_option("--radius", po->radius, "Body radius for inflation in metres")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  plan->add_option("--spacing", po->spacing, "Guide milestone spacing along the planned path in metres")
      ->capture_default_str()
      ->check(CLI::Range(0.3, 5.0));
  plan->add_option("--anchor", po->anchor, "Which anchor candidate to approach (0 = best)")->capture_default_str();
  plan->add_flag("--json", po->json, "Print plan.json to stdout as one line");
  plan->add_option("--movingai", po->movingai_map, "Moving AI .map file (benchmark mode)");
  plan->add_option("--scen", po->movingai_scen, "Moving AI .map.scen file (benchmark mode)");
  commands.push_back({plan, [po, &g, io] { return run_plan(*po, g, io.out, io.err); }});
}

}  // namespace waymark::cli
