// waymark inspect SCENE [--json]: objects, mesh checks, the inside test each gets, anchors.
// waymark inspect MOTION.bvh [--json]: which of the file's joints are the 22, and why.
#include <iomanip>
#include <nlohmann/json.hpp>

#include "collision/penetration.h"
#include "motion/bvh.h"
#include "core/error.h"
#include "pipeline/cli/cli.h"
#include "pipeline/plan_output.h"
#include "planning/route.h"
#include "scene/anchors.h"
#include "scene/scene.h"

namespace waymark::cli {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

struct InspectOptions {
  std::string scene;
  bool json = false;
  std::string bvh_units = "auto", joint_map;
};

bool is_bvh(const std::string& path) {
  std::string ext = fs::path(path).extension().string();
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return ext == ".bvh";
}

// The mapping of a motion file's skeleton (motion/skeleton_mapping.h).
int run_inspect_motion(const InspectOptions& o, std::ostream& out) {
  const BvhFile file = read_bvh_file(o.scene);
  const BvhImport im = bvh_to_clip(file, o.scene, bvh_import_options(o.bvh_units, o.joint_map));
  const SkeletonMapping& m = im.mapping;
  auto joint_name = [&](int b) { return file.joints[static_cast<std::size_t>(b)].name; };
  auto axis = [&](int row) {
    const Eigen::Vector3d r = m.to_waymark.row(row).transpose();  // the file axis that becomes X, Y or Z
    const char* names[3] = {"X", "Y", "Z"};
    for (int i = 0; i < 3; ++i)
      if (r[i] != 0) return std::string(r[i] < 0 ? "-" : "+") + names[i];
    return std::string("?");
  };
  if (o.json) {
    json j;
    j["file"] = o.scene;
    j["joints"] = file.joints.size();
    j["frames"] = file.frames.size();
    j["fps"] = im.clip.fps;
    j["unit_scale"] = im.unit_scale;
    j["method"] = m.method;
    j["reasons"] = m.reasons;
    j["axes"] = {{"left", axis(0)}, {"up", axis(1)}, {"forward", axis(2)}};
    json map = json::object();
    for (int k = 0; k < kJoints; ++k) {
      const auto ku = static_cast<std::size_t>(k);
      if (m.is_virtual(k))
        map[kJointNames[ku]] = {{"virtual_on", {joint_name(file.joints[static_cast<std::size_t>(m.bone_end[ku])].parent),
                                                joint_name(m.bone_end[ku])}},
                                {"fraction", round_to(m.fraction[ku], 4)}};
      else
        map[kJointNames[ku]] = joint_name(m.joint[ku]);
    }
    j["mapping"] = map;
    j["dropped"] = im.dropped;
    out << j.dump(2) << "\n";
    return 0;
  }
  out << o.scene << ": " << file.joints.size() << " joints, " << file.frames.size() << " frames at " << im.clip.fps
      << " fps, 1 file unit = " << im.unit_scale << " m\n";
  out << "mapped by " << m.method << "; the file's " << axis(1) << " is up, " << axis(2) << " forward, " << axis(0)
      << " left\n";
  for (const auto& r : m.reasons) out << "  " << r << "\n";
  out << "the 22 joints:\n";
  for (int k = 0; k < kJoints; ++k) {
    const auto ku = static_cast<std::size_t>(k);
    out << "  " << std::left << std::setw(15) << kJointNames[ku] << std::right;
    if (m.is_virtual(k)) {
      out << "(virtual, " << static_cast<int>(std::lround(100 * m.fraction[ku])) << " % of the way from \""
          << joint_name(file.joints[static_cast<std::size_t>(m.bone_end[ku])].parent) << "\" to \""
          << joint_name(m.bone_end[ku]) << "\")\n";
    } else {
      out << joint_name(m.joint[ku]) << "\n";
    }
  }
  out << "dropped: " << im.dropped.size() << " joint(s)";
  for (std::size_t i = 0; i < im.dropped.size() && i < 12; ++i) out << (i ? ", " : " (") << im.dropped[i];
  if (!im.dropped.empty()) out << (im.dropped.size() > 12 ? ", ...)" : ")");
  out << "\n";
  return 0;
}

int run_inspect(const InspectOptions& o, const GlobalOptions& g, std::ostream& out) {
  if (is_bvh(o.scene)) return run_inspect_motion(o, out);
  TimingContext timing;
  SceneLoadOptions lo;
  lo.threads = g.threads;
  Scene scene = load_scene(o.scene, lo, &timing);
  // Every interaction's anchors (the seated start first), as the planner finds them.
  const std::vector<PlannedTask> tasks = plan_interactions(scene.file);
  std::vector<std::vector<Anchor>> anchors(tasks.size());
  std::vector<std::string> anchor_error(tasks.size());
  for (std::size_t i = 0; i < tasks.size(); ++i) {
    try {
      anchors[i] = interaction_anchors(scene, tasks, i);
    } catch (const Error& e) {
      anchor_error[i] = e.what();
    }
  }
  auto anchors_json = [&](std::size_t i) {
    json an = json::array();
    for (const auto& a : anchors[i])
      an.push_back(
          {{"position", {round_to(a.position.x(), 4), round_to(a.position.y(), 4), round_to(a.position.z(), 4)}},
           {"facing_deg", round_to(a.facing_deg, 2)},
           {"source", a.source}});
    return an;
  };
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
           {"inside_test", inside_method_id(inside_method(c))},
           {"target", obj.spec.target},
           {"action", obj.spec.target ? json(action_name(obj.spec.action)) : json(nullptr)}});
    }
    // "anchors" and "anchor_error": the first interaction's (the one-target form's target).
    j["anchors"] = tasks.empty() ? json::array() : anchors_json(0);
    if (!tasks.empty() && !anchor_error[0].empty()) j["anchor_error"] = anchor_error[0];
    j["tasks"] = json::array();
    for (std::size_t i = 0; i < tasks.size(); ++i) {
      json t = {{"task", tasks[i].task < 0 ? json("start") : json(tasks[i].task)},
                {"object", scene.objects[static_cast<std::size_t>(tasks[i].object)].spec.name},
                {"action", action_name(tasks[i].action)},
                {"hold_s", tasks[i].hold_s},
                {"anchors", anchors_json(i)}};
      if (!anchor_error[i].empty()) t["anchor_error"] = anchor_error[i];
      j["tasks"].push_back(t);
    }
    j["triangles"] = scene.triangle_count();
    out << j.dump(2) << "\n";
    return 0;
  }
  out << "scene " << o.scene << ": " << scene.objects.size() << " objects, " << scene.triangle_count()
      << " triangles\n";
  out << std::fixed << std::setprecision(3);
  // Each object's roles: "target: sit" (one-target form), or the tasks it is the target of.
  std::vector<std::string> roles(scene.objects.size());
  for (const PlannedTask& t : tasks) {
    std::string& r = roles[static_cast<std::size_t>(t.object)];
    r += (r.empty() ? "" : ", ") + (t.label == "target" ? std::string("target") : t.label) + ": " + action_name(t.action);
  }
  for (std::size_t oi = 0; oi < scene.objects.size(); ++oi) {
    const SceneObject& obj = scene.objects[oi];
    out << "\n  " << obj.spec.name << (roles[oi].empty() ? std::string() : "  [" + roles[oi] + "]")
        << "\n    mesh        " << obj.spec.mesh.string() << "\n    triangles   " << obj.checks.triangles << " ("
        << obj.checks.vertices << " vertices, " << obj.checks.components << " components)"
        << "\n    bounds      [" << obj.box.min.x() << ", " << obj.box.min.y() << ", " << obj.box.min.z() << "] – ["
        << obj.box.max.x() << ", " << obj.box.max.y() << ", " << obj.box.max.z() << "] m"
        << "\n    checks      " << obj.checks.summary();
    if (obj.checks.volume_m3 > 0) out << ", volume " << obj.checks.volume_m3 << " m³";
    out << "\n    inside test " << inside_method_words(inside_method(obj.checks)) << "\n";
  }
  for (std::size_t t = 0; t < tasks.size(); ++t) {
    const std::string& name = scene.objects[static_cast<std::size_t>(tasks[t].object)].spec.name;
    if (tasks[t].label == "target")
      out << "\n  anchors of \"" << name << "\":\n";
    else
      out << "\n  anchors of " << tasks[t].label << " (" << action_name(tasks[t].action) << " on \"" << name
          << "\"):\n";
    if (!anchor_error[t].empty()) out << "    none: " << anchor_error[t] << "\n";
    for (std::size_t i = 0; i < anchors[t].size(); ++i) {
      const auto& a = anchors[t][i];
      out << "    [" << i << "] pelvis (" << a.position.x() << ", " << a.position.y() << ", " << a.position.z()
          << ") facing " << std::setprecision(1) << a.facing_deg << "°" << std::setprecision(3) << "  (" << a.source
          << ", surface " << a.surface_height << " m)\n";
    }
  }
  return 0;
}

}  // namespace

void add_inspect(CLI::App& app, const GlobalOptions& g, const Io& io, std::vector<Command>& commands) {
  auto o = std::make_shared<InspectOptions>();
  CLI::App* inspect = app.add_subcommand(
      "inspect", "Show a scene's objects, mesh checks and anchors, or which joints of a BVH are the 22 and why");
  inspect->add_option("SCENE", o->scene, "Scene file (JSON), or a motion (.bvh)")->required();
  inspect->add_flag("--json", o->json, "Machine-readable output");
  add_bvh_units_option(inspect, o->bvh_units, "a BVH");
  add_joint_map_option(inspect, o->joint_map, "a BVH");
  commands.push_back({inspect, [o, &g, io] { return run_inspect(*o, g, io.out); }});
}

}  // namespace waymark::cli
