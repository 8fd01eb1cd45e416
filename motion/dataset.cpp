#include "motion/dataset.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "core/error.h"
#include "motion/bvh.h"

namespace waymark {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

[[noreturn]] void bad(const fs::path& f, const std::string& key, const std::string& what) {
  throw Error(f.string() + ": " + key + ": " + what);
}

Eigen::Vector3d vec3(const fs::path& f, const json& j, const std::string& key) {
  if (!j.is_array() || j.size() != 3 || !j[0].is_number() || !j[1].is_number() || !j[2].is_number())
    bad(f, key, "expected an array of 3 numbers");
  return {j[0].get<double>(), j[1].get<double>(), j[2].get<double>()};
}

}  // namespace

Take read_take(const fs::path& bvh, const BvhImportOptions& options) {
  Take take;
  take.name = bvh.stem().string();
  take.bvh = bvh;
  take.sidecar = fs::path(bvh).replace_extension(".json");
  if (!fs::exists(take.sidecar)) throw Error(take.sidecar.string() + ": sidecar JSON not found");
  json j;
  try {
    std::ifstream in(take.sidecar);
    j = json::parse(in);
  } catch (const json::exception& e) {
    throw Error(take.sidecar.string() + ": malformed JSON: " + e.what());
  }
  if (!j.is_object()) throw Error(take.sidecar.string() + ": expected a JSON object");
  BvhImport im = read_bvh(bvh, options);
  const MotionClip& raw = im.clip;
  const std::size_t raw_n = raw.frames.size();
  const double raw_fps = raw.fps;
  if (j.contains("fps") && j["fps"].is_number() && std::abs(j["fps"].get<double>() - raw_fps) > 1e-3 * raw_fps)
    bad(take.sidecar, "fps",
        "says " + std::to_string(j["fps"].get<double>()) + " but the BVH frame time gives " + std::to_string(raw_fps));
  if (j.contains("frames") && j["frames"].is_number_integer() &&
      j["frames"].get<long long>() != static_cast<long long>(raw_n))
    bad(take.sidecar, "frames",
        "says " + std::to_string(j["frames"].get<long long>()) + " but the BVH has " + std::to_string(raw_n));

  // Labels per raw frame.
  std::vector<ActionWeights> raw_actions(raw_n, ActionWeights{});
  if (j.contains("labels") && !j["labels"].is_null()) {
    const json& l = j["labels"];
    if (!l.is_object() || !l.contains("names") || !l.contains("values") || !l["names"].is_array() ||
        !l["values"].is_array() || l["names"].size() != l["values"].size())
      bad(take.sidecar, "labels", "expected {\"names\": [...], \"values\": [[...], ...]} of equal length");
    for (std::size_t i = 0; i < l["names"].size(); ++i) {
      const std::string name = l["names"][i].is_string() ? l["names"][i].get<std::string>() : "";
      const json& vals = l["values"][i];
      if (!vals.is_array() || vals.size() != raw_n)
        bad(take.sidecar, "labels.values[" + std::to_string(i) + "]",
            "expected " + std::to_string(raw_n) + " values (one per frame)");
      const int a = action_of_label(name);
      if (a < 0) {
        take.ignored_labels.push_back(name);
        continue;
      }
      for (std::size_t f = 0; f < raw_n; ++f) {
        if (!vals[f].is_number()) bad(take.sidecar, "labels.values[" + std::to_string(i) + "]", "expected numbers");
        raw_actions[f][static_cast<std::size_t>(a)] += std::clamp(vals[f].get<double>(), 0.0, 1.0);
      }
    }
    for (auto& w : raw_actions) {
      double s = 0;
      for (double v : w) s += v;
      if (s > 1e-9)
        for (double& v : w) v /= s;
    }
  }

  // Valid ranges: 1-based inclusive in raw frames.
  std::vector<std::pair<double, double>> raw_valid;
  if (j.contains("valid_ranges") && !j["valid_ranges"].is_null()) {
    const json& v = j["valid_ranges"];
    if (!v.is_array()) bad(take.sidecar, "valid_ranges", "expected an array of [first, last] pairs");
    for (std::size_t i = 0; i < v.size(); ++i) {
      if (!v[i].is_array() || v[i].size() != 2 || !v[i][0].is_number_integer() || !v[i][1].is_number_integer())
        bad(take.sidecar, "valid_ranges[" + std::to_string(i) + "]", "expected [first, last] frame numbers");
      long long a = v[i][0].get<long long>(), b = v[i][1].get<long long>();
      if (a < 1 || b < a || b > static_cast<long long>(raw_n))
        bad(take.sidecar, "valid_ranges[" + std::to_string(i) + "]",
            "must satisfy 1 <= first <= last <= " + std::to_string(raw_n));
      raw_valid.emplace_back(static_cast<double>(a - 1), static_cast<double>(b));
    }
  } else {
    raw_valid.emplace_back(0.0, static_cast<double>(raw_n));
  }

  // Resample to 30 fps.
  take.clip = resample(raw, kDatasetFps);
  const double ratio = kDatasetFps / raw_fps;
  const std::size_t n = take.clip.frames.size();
  take.actions.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    const double t = i / ratio;
    const std::size_t a = std::min(static_cast<std::size_t>(std::floor(t)), raw_n - 1), b = std::min(a + 1, raw_n - 1);
    const double w = t - a;
    for (std::size_t k = 0; k < static_cast<std::size_t>(kActions); ++k)
      take.actions[i][k] = (1 - w) * raw_actions[a][k] + w * raw_actions[b][k];
  }
  for (const auto& [a, b] : raw_valid) {
    int ra = static_cast<int>(std::ceil(a * ratio - 1e-9)),
        rb = static_cast<int>(std::floor((b - 1) * ratio + 1e-9)) + 1;
    rb = std::min<int>(rb, static_cast<int>(n));
    if (rb > ra) take.valid.emplace_back(ra, rb);
  }
  if (j.contains("goal_frame") && j["goal_frame"].is_number_integer()) {
    long long g = j["goal_frame"].get<long long>();
    if (g < 0 || g >= static_cast<long long>(raw_n)) bad(take.sidecar, "goal_frame", "is outside the motion");
    take.goal_frame = std::min<int>(static_cast<int>(std::lround(g * ratio)), static_cast<int>(n) - 1);
  }
  if (j.contains("split") && j["split"].is_string()) take.split = j["split"].get<std::string>();

  if (j.contains("object") && !j["object"].is_null()) {
    const json& o = j["object"];
    if (!o.is_object()) bad(take.sidecar, "object", "expected an object");
    TakeObject obj;
    obj.name = o.value("name", std::string());
    const fs::path base = take.sidecar.parent_path().parent_path();  // meshes are relative to the dataset root
    std::string mesh;
    if (o.contains("mesh") && o["mesh"].is_string()) {
      mesh = o["mesh"].get<std::string>();
    } else if (o.contains("proxy_mesh") && o["proxy_mesh"].is_string()) {
      mesh = o["proxy_mesh"].get<std::string>();
      obj.proxy = true;
    }
    if (!mesh.empty()) {
      fs::path p = base / mesh;
      if (!fs::exists(p)) p = take.sidecar.parent_path() / mesh;
      if (!fs::exists(p)) bad(take.sidecar, "object.mesh", "mesh file not found: " + mesh);
      obj.mesh = p.lexically_normal();
    }
    if (o.contains("position")) obj.position = vec3(take.sidecar, o["position"], "object.position");
    if (o.contains("rotation_wxyz")) {
      const json& q = o["rotation_wxyz"];
      if (!q.is_array() || q.size() != 4) bad(take.sidecar, "object.rotation_wxyz", "expected [w, x, y, z]");
      Eigen::Quaterniond qq(q[0].get<double>(), q[1].get<double>(), q[2].get<double>(), q[3].get<double>());
      if (qq.norm() < 1e-9) bad(take.sidecar, "object.rotation_wxyz", "must not be zero");
      obj.rotation = qq.normalized();
    }
    if (o.contains("scale")) {
      if (o["scale"].is_number())
        obj.scale = Eigen::Vector3d::Constant(o["scale"].get<double>());
      else
        obj.scale = vec3(take.sidecar, o["scale"], "object.scale");
    }
    take.object = obj;
  }
  if (j.contains("interaction_goal") && !j["interaction_goal"].is_null()) {
    const json& g = j["interaction_goal"];
    InteractionGoal goal;
    goal.position = vec3(take.sidecar, g.value("position", json()), "interaction_goal.position");
    if (g.contains("facing_deg") && g["facing_deg"].is_number()) goal.facing_deg = g["facing_deg"].get<double>();
    take.goal = goal;
  }
  return take;
}

DatasetRead read_dataset(const fs::path& dir, const BvhImportOptions& options) {
  DatasetRead out;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw Error(dir.string() + ": not a dataset folder");
  fs::path motions = fs::is_directory(dir / "motions") ? dir / "motions" : dir;
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(motions))
    if (e.path().extension() == ".bvh") files.push_back(e.path());
  std::sort(files.begin(), files.end());
  if (files.empty()) throw Error(dir.string() + ": no .bvh files found");
  for (const auto& f : files) {
    try {
      out.takes.push_back(read_take(f, options));
    } catch (const Error& e) {
      out.skipped.emplace_back(f.filename().string(), e.what());
    }
  }
  return out;
}

}  // namespace waymark
