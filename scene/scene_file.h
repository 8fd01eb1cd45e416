#pragma once
// The scene file (JSON, `formats.md`): parsed with strict validation. Unknown keys, wrong
// types, out-of-range values and bad transforms are waymark::Error naming the file and the
// key path (`objects[2].rotation_deg`). Mesh paths are resolved relative to the scene file
// and must exist. `units` and `up` describe the mesh files; every position, anchor, floor
// and bound in the scene file itself is in metres, Y up.
#include <Eigen/Geometry>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "core/heading.h"

namespace waymark {

enum class Action { Sit, Lie };
const char* action_name(Action a);

enum class UpAxis { Y, Z };

struct AnchorSpec {
  Eigen::Vector3d position;  // pelvis target, world, metres
  double facing_deg = 0;     // yaw about +y; 0 faces +z, 90 faces +x
};

struct SceneObjectSpec {
  std::string name;
  std::filesystem::path mesh;  // absolute (resolved against the scene file's folder)
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d scale = Eigen::Vector3d::Ones();
  bool target = false;
  Action action = Action::Sit;
  std::optional<AnchorSpec> anchor;
};

struct FloorPose {
  Eigen::Vector2d position;          // x, z on the floor
  std::optional<double> facing_deg;  // 0 faces +z
};

struct Bounds2 {
  Eigen::Vector2d min, max;  // x, z
};

// Seconds an interaction is held before leaving it (`hold_s`, formats.md).
constexpr double kDefaultHoldSeconds = 4.0;

// One interaction of the motion: sit or lie on an object (formats.md, "Chains of
// interactions"). The one-target form is one task.
struct TaskSpec {
  int object = -1;  // index into SceneFile::objects
  Action action = Action::Sit;
  double hold_s = kDefaultHoldSeconds;
  std::optional<AnchorSpec> anchor;
};

struct SceneFile {
  std::filesystem::path path;
  double unit_scale = 1.0;  // mesh units -> metres
  UpAxis up = UpAxis::Y;
  double floor = 0.0;
  std::vector<SceneObjectSpec> objects;
  // `start` as a floor position; or `start_on`: the motion begins in that interaction
  // ("start": {"on": NAME, "action": ...}; its hold_s is kSeatedStartHoldSeconds).
  std::optional<FloorPose> start, end;
  std::optional<TaskSpec> start_on;
  // The interactions in order: `tasks`, or the object with "target": true as one task, or
  // none (a scene to check or plan without a task).
  std::vector<TaskSpec> tasks;
  bool task_list = false;  // true when the file has `tasks` (false: the one-target form)
  std::optional<Bounds2> bounds;

  // Index of the object with "target": true (the one-target form), or -1.
  int target_index() const;
};

// A seated or lying start is held this long before the character gets up.
constexpr double kSeatedStartHoldSeconds = 2.0;

SceneFile parse_scene_file(const std::filesystem::path& path);
// Parses text as if read from `path` (used by tests and fuzzers).
SceneFile parse_scene_text(const std::string& text, const std::filesystem::path& path);

// Rotation of "rotation_deg": [x, y, z]: about world X first, then Y, then Z
// (R = Rz · Ry · Rx).
Eigen::Matrix3d euler_xyz_deg(const Eigen::Vector3d& deg);

}  // namespace waymark
