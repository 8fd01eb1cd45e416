#include "scene/scene_file.h"

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "core/error.h"
#include "scene/mesh_io.h"

namespace waymark {
namespace fs = std::filesystem;
using nlohmann::json;

const char* action_name(Action a) { return a == Action::Sit ? "sit" : "lie"; }

Eigen::Matrix3d euler_xyz_deg(const Eigen::Vector3d& deg) {
  const double k = M_PI / 180.0;
  Eigen::Matrix3d r = (Eigen::AngleAxisd(deg.z() * k, Eigen::Vector3d::UnitZ()) *
                       Eigen::AngleAxisd(deg.y() * k, Eigen::Vector3d::UnitY()) *
                       Eigen::AngleAxisd(deg.x() * k, Eigen::Vector3d::UnitX()))
                          .toRotationMatrix();
  return r;
}

int SceneFile::target_index() const {
  for (std::size_t i = 0; i < objects.size(); ++i)
    if (objects[i].target) return static_cast<int>(i);
  return -1;
}

namespace {

const char* type_name(const json& j) {
  switch (j.type()) {
    case json::value_t::null:
      return "null";
    case json::value_t::boolean:
      return "a boolean";
    case json::value_t::string:
      return "a string";
    case json::value_t::array:
      return "an array";
    case json::value_t::object:
      return "an object";
    case json::value_t::number_integer:
    case json::value_t::number_unsigned:
    case json::value_t::number_float:
      return "a number";
    default:
      return "an unsupported value";
  }
}

// Walks one JSON object, checking that every key it holds is one the reader asked for.
class Reader {
 public:
  Reader(const fs::path& file, const json& j, std::string path) : file_(file), j_(j), path_(std::move(path)) {
    if (!j_.is_object()) fail(path_.empty() ? "the document" : path_, "an object", j_);
  }

  [[noreturn]] void fail(const std::string& key, const std::string& expected, const json& got) const {
    throw Error(file_.string() + ": " + key + ": expected " + expected + ", got " + type_name(got) +
                (got.is_primitive() && !got.is_null() ? " (" + got.dump() + ")" : ""));
  }
  [[noreturn]] void fail_msg(const std::string& key, const std::string& msg) const {
    throw Error(file_.string() + ": " + key + ": " + msg);
  }

  std::string key(const std::string& k) const { return path_.empty() ? k : path_ + "." + k; }

  bool has(const std::string& k) {
    seen_.insert(k);
    return j_.contains(k);
  }
  const json& at(const std::string& k) {
    seen_.insert(k);
    if (!j_.contains(k)) fail_msg(key(k), "required key is missing");
    return j_.at(k);
  }

  double number(const std::string& k) {
    const json& v = at(k);
    if (!v.is_number()) fail(key(k), "a number", v);
    double d = v.get<double>();
    if (!std::isfinite(d)) fail_msg(key(k), "must be finite");
    return d;
  }
  double number_or(const std::string& k, double def) { return has(k) ? number(k) : def; }

  std::string string(const std::string& k) {
    const json& v = at(k);
    if (!v.is_string()) fail(key(k), "a string", v);
    return v.get<std::string>();
  }
  bool boolean_or(const std::string& k, bool def) {
    if (!has(k)) return def;
    const json& v = at(k);
    if (!v.is_boolean()) fail(key(k), "true or false", v);
    return v.get<bool>();
  }

  template <int N>
  Eigen::Matrix<double, N, 1> vec(const std::string& k) {
    const json& v = at(k);
    const std::string what = "an array of " + std::to_string(N) + " numbers";
    if (!v.is_array() || v.size() != static_cast<std::size_t>(N)) fail(key(k), what, v);
    Eigen::Matrix<double, N, 1> out;
    for (int i = 0; i < N; ++i) {
      const json& e = v[static_cast<std::size_t>(i)];
      if (!e.is_number()) fail(key(k) + "[" + std::to_string(i) + "]", "a number", e);
      out[i] = e.get<double>();
    }
    return out;
  }

  Reader child(const std::string& k) { return Reader(file_, at(k), key(k)); }

  // Rejects unknown keys before anything else is read, so a misspelt key is reported as
  // such rather than as the missing key it was meant to be.
  void allow(std::initializer_list<const char*> keys) const {
    for (auto it = j_.begin(); it != j_.end(); ++it) {
      bool known = false;
      for (const char* k : keys) known = known || it.key() == k;
      if (known) continue;
      std::string list;
      for (const char* k : keys) list += (list.empty() ? "" : ", ") + std::string(k);
      fail_msg(key(it.key()), "unknown key (expected one of: " + list + ")");
    }
  }

  // Call after reading: any key not asked for is an error.
  void finish() const {
    for (auto it = j_.begin(); it != j_.end(); ++it) {
      if (!seen_.count(it.key())) {
        std::ostringstream known;
        bool first = true;
        for (const auto& s : seen_) {
          known << (first ? "" : ", ") << s;
          first = false;
        }
        fail_msg(key(it.key()), "unknown key (known here: " + known.str() + ")");
      }
    }
  }

  const json& raw() const { return j_; }

 private:
  const fs::path& file_;
  const json& j_;
  std::string path_;
  std::set<std::string> seen_;
};

Action read_action(Reader& r, const std::string& k) {
  const std::string a = r.string(k);
  if (a == "sit") return Action::Sit;
  if (a == "lie") return Action::Lie;
  r.fail_msg(r.key(k), "expected \"sit\" or \"lie\", got \"" + a + "\"");
}

AnchorSpec read_anchor(Reader a) {
  a.allow({"position", "facing_deg"});
  AnchorSpec an;
  an.position = a.vec<3>("position");
  an.facing_deg = a.number("facing_deg");
  a.finish();
  return an;
}

// An object named by a task or a seated start: its index, or an error naming the key.
int object_named(Reader& r, const std::string& k, const std::vector<SceneObjectSpec>& objects) {
  const std::string name = r.string(k);
  for (std::size_t i = 0; i < objects.size(); ++i)
    if (objects[i].name == name) return static_cast<int>(i);
  std::string list;
  for (const auto& o : objects) list += (list.empty() ? "\"" : ", \"") + o.name + "\"";
  r.fail_msg(r.key(k), "no object is named \"" + name + "\"" + (list.empty() ? "" : " (objects: " + list + ")"));
}

FloorPose read_floor_pose(Reader r, bool facing_allowed) {
  r.allow({"position", "facing_deg"});
  FloorPose p;
  p.position = r.vec<2>("position");
  if (facing_allowed && r.has("facing_deg")) p.facing_deg = r.number("facing_deg");
  r.finish();
  return p;
}

}  // namespace

SceneFile parse_scene_text(const std::string& text, const fs::path& path) {
  json doc;
  try {
    doc = json::parse(text, nullptr, true, /*ignore_comments=*/true);
  } catch (const json::exception& e) {
    // nlohmann's message carries line and column ("parse error at line 3, column 5: ...").
    std::string what = e.what();
    auto pos = what.find("parse error");
    throw Error(path.string() + ": malformed JSON: " + (pos == std::string::npos ? what : what.substr(pos)));
  }
  SceneFile scene;
  scene.path = path;
  const fs::path base = path.parent_path();
  Reader r(path, doc, "");
  r.allow({"waymark_scene", "units", "up", "floor", "objects", "tasks", "start", "end", "bounds"});

  const json& version = r.at("waymark_scene");
  if (!version.is_number_integer() || version.get<long long>() != 1)
    r.fail("waymark_scene", "the format version 1", version);

  if (r.has("units")) {
    std::string u = r.string("units");
    if (u == "m")
      scene.unit_scale = 1.0;
    else if (u == "cm")
      scene.unit_scale = 0.01;
    else if (u == "mm")
      scene.unit_scale = 0.001;
    else
      r.fail_msg("units", "expected \"m\", \"cm\" or \"mm\", got \"" + u + "\"");
  }
  if (r.has("up")) {
    std::string u = r.string("up");
    if (u == "y")
      scene.up = UpAxis::Y;
    else if (u == "z")
      scene.up = UpAxis::Z;
    else
      r.fail_msg("up", "expected \"y\" or \"z\", got \"" + u + "\"");
  }
  scene.floor = r.number_or("floor", 0.0);

  const json& objects = r.at("objects");
  if (!objects.is_array()) r.fail("objects", "an array of objects", objects);
  std::set<std::string> names;
  for (std::size_t i = 0; i < objects.size(); ++i) {
    const std::string opath = "objects[" + std::to_string(i) + "]";
    Reader o(path, objects[i], opath);
    o.allow({"name", "mesh", "position", "rotation_deg", "rotation_wxyz", "scale", "target", "action", "anchor"});
    SceneObjectSpec obj;
    obj.name = o.string("name");
    if (obj.name.empty()) o.fail_msg(o.key("name"), "must not be empty");
    // Names are columns of frames.csv (objects_hit is ';'-separated): no separators there.
    for (char ch : obj.name)
      if (ch == ',' || ch == ';' || static_cast<unsigned char>(ch) < 0x20)
        o.fail_msg(o.key("name"), "\"" + obj.name + "\" must not contain ',', ';' or control characters");
    if (!names.insert(obj.name).second) o.fail_msg(o.key("name"), "duplicate object name \"" + obj.name + "\"");
    std::string mesh = o.string("mesh");
    fs::path mp = fs::path(mesh).is_absolute() ? fs::path(mesh) : base / mesh;
    std::error_code ec;
    if (!fs::exists(mp, ec)) o.fail_msg(o.key("mesh"), "mesh file not found: " + mp.string());
    {
      std::string ext = mp.extension().string();
      for (auto& ch : ext) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
      if (!is_supported_mesh_extension(ext))
        o.fail_msg(o.key("mesh"), mp.string() + ": unsupported mesh format '" + ext +
                                      "' (expected .obj, .off, .ply, .stl, .gltf, .glb or .fbx)");
    }
    obj.mesh = mp.lexically_normal();
    if (o.has("position")) {
      obj.position = o.vec<3>("position");
      if (!obj.position.allFinite()) o.fail_msg(o.key("position"), "must be finite");
    }
    bool has_euler = o.has("rotation_deg"), has_quat = o.has("rotation_wxyz");
    if (has_euler && has_quat) o.fail_msg(opath, "give either rotation_deg or rotation_wxyz, not both");
    if (has_euler) {
      Eigen::Vector3d e = o.vec<3>("rotation_deg");
      obj.rotation = Eigen::Quaterniond(euler_xyz_deg(e));
    }
    if (has_quat) {
      Eigen::Vector4d q = o.vec<4>("rotation_wxyz");
      double n = q.norm();
      if (!(n > 1e-9)) o.fail_msg(o.key("rotation_wxyz"), "a rotation quaternion must not be zero");
      if (std::abs(n - 1.0) > 1e-3)
        o.fail_msg(o.key("rotation_wxyz"), "quaternion is not unit length (norm " + std::to_string(n) + ")");
      obj.rotation = Eigen::Quaterniond(q[0] / n, q[1] / n, q[2] / n, q[3] / n);
    }
    if (o.has("scale")) {
      const json& s = o.raw().at("scale");
      if (s.is_number()) {
        obj.scale = Eigen::Vector3d::Constant(s.get<double>());
      } else {
        obj.scale = o.vec<3>("scale");
      }
      if (!(obj.scale.array() > 0).all() || !obj.scale.allFinite())
        o.fail_msg(o.key("scale"), "every scale factor must be a positive number");
    }
    obj.target = o.boolean_or("target", false);
    if (o.has("action")) {
      obj.action = read_action(o, "action");
      if (!obj.target) o.fail_msg(o.key("action"), "only the target object takes an action");
    }
    if (o.has("anchor")) {
      if (!obj.target) o.fail_msg(o.key("anchor"), "only the target object takes an anchor");
      obj.anchor = read_anchor(o.child("anchor"));
    }
    o.finish();
    scene.objects.push_back(std::move(obj));
  }
  int targets = 0;
  for (const auto& o : scene.objects) targets += o.target ? 1 : 0;
  if (targets > 1)
    r.fail_msg("objects", "more than one object has \"target\": true (a sequence of interactions is \"tasks\")");

  if (r.has("tasks")) {
    if (targets > 0)
      r.fail_msg("tasks", "give either \"tasks\" or an object with \"target\": true, not both (object \"" +
                              scene.objects[static_cast<std::size_t>(scene.target_index())].name + "\")");
    const json& tasks = r.at("tasks");
    if (!tasks.is_array()) r.fail("tasks", "an array of tasks", tasks);
    if (tasks.empty()) r.fail_msg("tasks", "must list at least one task");
    for (std::size_t i = 0; i < tasks.size(); ++i) {
      Reader t(path, tasks[i], "tasks[" + std::to_string(i) + "]");
      t.allow({"target", "action", "hold_s", "anchor"});
      TaskSpec task;
      task.object = object_named(t, "target", scene.objects);
      task.action = read_action(t, "action");
      task.hold_s = t.number_or("hold_s", kDefaultHoldSeconds);
      if (!(task.hold_s > 0)) t.fail_msg(t.key("hold_s"), "must be more than 0 seconds");
      if (t.has("anchor")) task.anchor = read_anchor(t.child("anchor"));
      t.finish();
      scene.tasks.push_back(task);
    }
    scene.task_list = true;
  } else if (targets == 1) {
    const SceneObjectSpec& o = scene.objects[static_cast<std::size_t>(scene.target_index())];
    scene.tasks.push_back({scene.target_index(), o.action, kDefaultHoldSeconds, o.anchor});
  }

  if (r.has("start")) {
    Reader st = r.child("start");
    if (st.raw().contains("on")) {
      st.allow({"on", "action"});
      TaskSpec on;
      on.object = object_named(st, "on", scene.objects);
      on.action = read_action(st, "action");
      on.hold_s = kSeatedStartHoldSeconds;
      st.finish();
      scene.start_on = on;
    } else {
      scene.start = read_floor_pose(st, true);
    }
  }
  if (r.has("end")) scene.end = read_floor_pose(r.child("end"), true);
  if (r.has("bounds")) {
    Reader b = r.child("bounds");
    b.allow({"min", "max"});
    Bounds2 bb{b.vec<2>("min"), b.vec<2>("max")};
    b.finish();
    if (!(bb.min.array() < bb.max.array()).all()) r.fail_msg("bounds", "min must be below max in both x and z");
    scene.bounds = bb;
  }
  r.finish();
  return scene;
}

SceneFile parse_scene_file(const fs::path& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw Error(path.string() + ": scene file not found");
  if (fs::is_directory(path, ec)) throw Error(path.string() + ": is a directory, expected a scene file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path.string() + ": cannot read scene file");
  std::stringstream ss;
  ss << in.rdbuf();
  return parse_scene_text(ss.str(), path);
}

}  // namespace waymark
