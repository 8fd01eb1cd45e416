#include "pipeline/view.h"

#include <cmath>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>

#include "core/error.h"
#include "motion/bvh.h"
#include "scene/mesh_layer.h"
#include "scene/scene.h"

namespace waymark {
bool viewer_assets(std::string* html, std::string* script);  // viewer_assets.cpp

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

std::string read_text(const fs::path& path, const char* what) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw Error(path.string() + ": cannot read " + what + " (is this a folder written by 'waymark generate'?)");
  std::ostringstream s;
  s << f.rdbuf();
  return s.str();
}

json read_json(const fs::path& path, const char* what) {
  try {
    return json::parse(read_text(path, what));
  } catch (const json::exception& e) {
    throw Error(path.string() + ": malformed JSON (" + e.what() + ")");
  }
}

template <typename T>
T field(const json& j, const char* key, const fs::path& file) {
  try {
    return j.at(key).get<T>();
  } catch (const json::exception&) {
    throw Error(file.string() + ": missing or malformed \"" + key + "\"");
  }
}

json xz(const Eigen::Vector2d& p) { return {std::round(p.x() * 1000) / 1000, std::round(p.y() * 1000) / 1000}; }

// The per-frame columns of frames.csv for every sample.
struct FrameRows {
  std::vector<double> ratio, depth_cm;
  std::vector<std::string> action;
  std::vector<std::vector<int>> hits;
};

std::map<int, FrameRows> read_frames_csv(const fs::path& path, const std::map<std::string, int>& object_index) {
  std::istringstream in(read_text(path, "frames.csv"));
  std::string line;
  std::getline(in, line);
  if (line.rfind("sample,frame,time_s,action,penetration_ratio,max_depth_cm,volume_cm3,objects_hit", 0) != 0)
    throw Error(path.string() + ": line 1 is not the frames.csv header of waymark");
  std::map<int, FrameRows> out;
  for (int n = 2; std::getline(in, line); ++n) {
    if (line.empty()) continue;
    std::vector<std::string> cols;
    std::stringstream ss(line);
    for (std::string c; std::getline(ss, c, ',');) cols.push_back(c);
    if (cols.size() < 8) throw Error(path.string() + ": line " + std::to_string(n) + " has too few columns");
    try {
      FrameRows& r = out[std::stoi(cols[0])];
      if (std::stoul(cols[1]) != r.ratio.size())
        throw Error(path.string() + ": line " + std::to_string(n) + ": frames of a sample are not consecutive");
      r.action.push_back(cols[3]);
      r.ratio.push_back(std::stod(cols[4]));
      r.depth_cm.push_back(std::stod(cols[5]));
      std::vector<int> hit;
      std::stringstream hs(cols[7]);
      for (std::string name; std::getline(hs, name, ';');) {
        const auto it = object_index.find(name);
        if (it == object_index.end())
          throw Error(path.string() + ": line " + std::to_string(n) + " names object \"" + name +
                      "\", which the scene does not have (was it made with another scene? give --scene)");
        hit.push_back(it->second);
      }
      r.hits.push_back(hit);
    } catch (const std::logic_error&) {
      throw Error(path.string() + ": line " + std::to_string(n) + " has a malformed number");
    }
  }
  return out;
}

}  // namespace

bool viewer_available() {
  std::string html, script;
  return viewer_assets(&html, &script);
}

std::string build_view_html(const ViewOptions& o) {
  std::string html, script;
  if (!viewer_assets(&html, &script))
    throw Error("this waymark was built without the viewer (CMake option WAYMARK_VIEWER=OFF or no npm at build time)");
  const fs::path report_path = o.out_dir / "report.json";
  const json report = read_json(report_path, "report.json");
  if (!report.is_object() || report.value("command", "") != "generate")
    throw Error(report_path.string() + ": not a report of 'waymark generate'");

  fs::path scene_path = o.scene;
  if (scene_path.empty()) {
    const json& in = report.value("inputs", json::object());
    if (!in.contains("scene_path") || !in["scene_path"].is_string())
      throw Error(report_path.string() + ": records no scene path; give the scene with --scene");
    scene_path = o.out_dir / in["scene_path"].get<std::string>();
  }
  SceneLoadOptions lo;
  lo.run_checks = false;
  const Scene scene = load_scene(scene_path, lo);

  json objects = json::array();
  std::map<std::string, int> object_index;
  for (std::size_t i = 0; i < scene.objects.size(); ++i) {
    const SceneObject& ob = scene.objects[i];
    object_index[ob.spec.name] = static_cast<int>(i);
    // Display copy: big meshes simplified (the checks used the exact mesh).
    const TriangleMesh shown = decimate_for_display(ob.world, o.max_triangles);
    json pos = json::array(), idx = json::array();
    for (const auto& v : shown.vertices)
      for (int k = 0; k < 3; ++k) pos.push_back(std::round(v[k] * 1000) / 1000);
    for (const auto& f : shown.faces)
      for (int k : f) idx.push_back(k);
    objects.push_back({{"name", ob.spec.name},
                       {"target", ob.spec.target},
                       {"positions", pos},
                       {"indices", idx},
                       {"triangles", ob.world.faces.size()},
                       {"shown_triangles", shown.faces.size()}});
  }
  const Bounds2 pb = scene.planning_bounds();
  json scene_j = {
      {"objects", objects}, {"floor", scene.file.floor}, {"bounds", {{"min", xz(pb.min)}, {"max", xz(pb.max)}}}};

  const fs::path csv_path = o.out_dir / "frames.csv";
  const std::map<int, FrameRows> rows = read_frames_csv(csv_path, object_index);

  json parents = json::array();
  for (int p : kJointParents) parents.push_back(p);
  json samples = json::array();
  const json& rsamples = report.value("samples", json::array());
  if (!rsamples.is_array() || rsamples.empty()) throw Error(report_path.string() + ": lists no samples");
  for (const json& rs : rsamples) {
    const int si = field<int>(rs, "sample", report_path);
    char name[32];
    std::snprintf(name, sizeof name, "sample_%03d", si);
    const fs::path bvh_path = o.out_dir / (std::string(name) + ".bvh");
    const fs::path side_path = o.out_dir / (std::string(name) + ".json");
    if (!fs::exists(bvh_path))
      throw Error(bvh_path.string() +
                  ": not found; the viewer reads the BVH files (generate with --format bvh or both)");
    const MotionClip clip = read_bvh(bvh_path).clip;
    const json side = read_json(side_path, "the sample's JSON");
    const auto r = rows.find(si);
    if (r == rows.end()) throw Error(csv_path.string() + ": has no rows of sample " + std::to_string(si));
    if (r->second.ratio.size() != clip.frames.size())
      throw Error(csv_path.string() + ": sample " + std::to_string(si) + " has " +
                  std::to_string(r->second.ratio.size()) + " rows but " + bvh_path.filename().string() + " has " +
                  std::to_string(clip.frames.size()) + " frames");
    json joints = json::array();
    for (const PoseFrame& f : clip.frames) {
      const GlobalPose g = forward_kinematics(clip.skeleton, f);
      for (const auto& p : g.position)
        for (int k = 0; k < 3; ++k) joints.push_back(static_cast<long>(std::lround(p[k] * 1000)));
    }
    json hits = json::object();
    for (std::size_t f = 0; f < r->second.hits.size(); ++f)
      if (!r->second.hits[f].empty()) hits[std::to_string(f)] = r->second.hits[f];
    json milestones = json::array(), trajectory = json::array();
    for (const json& leg : side.value("legs", json::array()))
      for (const json& m : leg.value("milestones", json::array())) milestones.push_back({m.at(0), m.at(1)});
    for (const json& rt : side.value("root", json::array())) trajectory.push_back({rt.at(0), rt.at(1)});
    const json& plan = side.value("plan", json());
    if (!plan.is_object()) throw Error(side_path.string() + ": has no \"plan\" (written by an older waymark?)");
    json legs = json::array();
    for (const json& leg : plan.value("legs", json::array()))
      legs.push_back({{"name", leg.value("name", "")},
                      {"path", leg.value("path", json::array())},
                      {"milestones", leg.value("guide_milestones", json::array())}});
    const json& goal = field<json>(side, "interaction_goal", side_path);
    // The interactions (a chain has several): the timeline's task bands and the plan's anchors.
    json tasks = json::array(), anchors = json::array();
    for (const json& t : side.value("tasks", json::array())) {
      if (!t.is_object()) continue;
      tasks.push_back({{"task", t.value("task", json(""))},
                       {"object", t.value("object", "")},
                       {"action", t.value("action", "")},
                       {"first", t.value("first_frame", 0)},
                       {"last", t.value("last_frame", 0)}});
      const json& a = t.value("anchor", json::object());
      if (a.is_object() && a.contains("position")) anchors.push_back(a["position"]);
    }
    if (anchors.empty()) anchors.push_back(goal.value("position", json::array({0, 0, 0})));
    samples.push_back({{"name", name},
                       {"fps", clip.fps},
                       {"frames", clip.frames.size()},
                       {"joints", joints},
                       {"penetration", r->second.ratio},
                       {"depth_cm", r->second.depth_cm},
                       {"actions", r->second.action},
                       {"hits", hits},
                       {"milestones", milestones},
                       {"trajectory", trajectory},
                       {"pct_penetrating", rs.value("pct_frames_penetrating", 0.0)},
                       {"success", rs.value("success", false)},
                       {"tasks", tasks},
                       {"plan",
                        {{"legs", legs},
                         {"start", plan.value("start", json::array({0, 0}))},
                         {"end", plan.value("end", json())},
                         {"anchors", anchors}}}});
  }
  const json data = {{"title", "Waymark · " + scene_path.filename().string() + " · " + std::to_string(samples.size()) +
                                   (samples.size() == 1 ? " sample" : " samples")},
                     {"scene", scene_j},
                     {"parents", parents},
                     {"samples", samples}};
  // JSON inside <script>: no literal "<" (no "</script>", no "<!--"); in JSON "<" only
  // occurs inside strings, where \u003c means the same.
  std::string text;
  for (char c : data.dump()) {
    if (c == '<')
      text += "\\u003c";
    else
      text += c;
  }
  auto put = [&](const std::string& mark, const std::string& what) {
    const auto at = html.find(mark);
    if (at == std::string::npos) throw Error("viewer page shell lacks " + mark + " (broken build)");
    html.replace(at, mark.size(), what);
  };
  put("<!--WAYMARK_SCRIPT-->", script);
  put("<!--WAYMARK_DATA-->", text);
  return html;
}

}  // namespace waymark
