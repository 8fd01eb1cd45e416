#pragma once
// The motion dataset format of `formats.md`: NAME.bvh + NAME.json per take. Takes are
// resampled to 30 fps (labels, valid ranges and the goal frame with them). Unknown sidecar
// keys are ignored; malformed ones are errors naming the file and key.
#include <Eigen/Geometry>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "motion/bvh.h"
#include "motion/representation.h"
#include "motion/skeleton.h"

namespace waymark {

struct TakeObject {
  std::string name;
  std::filesystem::path mesh;  // resolved; the proxy mesh when `mesh` is null
  bool proxy = false;          // true when only the coarse proxy exists
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d scale = Eigen::Vector3d::Ones();
};

struct InteractionGoal {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  double facing_deg = 0;
};

struct Take {
  std::string name;
  std::filesystem::path bvh, sidecar;
  MotionClip clip;                         // 30 fps
  std::vector<ActionWeights> actions;      // per frame (idle, walk, run, sit, lie)
  std::vector<std::pair<int, int>> valid;  // 0-based, half-open [begin, end)
  std::optional<TakeObject> object;
  std::optional<InteractionGoal> goal;
  int goal_frame = -1;  // 0-based; -1 when the sidecar has none
  std::string split = "train";
  std::vector<std::string> ignored_labels;  // label names not mapped to an action
};

constexpr double kDatasetFps = 30.0;

// Reads one take from its BVH path (the sidecar is the same name with .json); `units` is
// the BVH's length unit (Auto: detected from the skeleton).
Take read_take(const std::filesystem::path& bvh, const BvhImportOptions& options);
inline Take read_take(const std::filesystem::path& bvh, LengthUnit units = LengthUnit::Auto) {
  BvhImportOptions o;
  o.units = units;
  return read_take(bvh, o);
}

struct DatasetRead {
  std::vector<Take> takes;
  std::vector<std::pair<std::string, std::string>> skipped;  // (file, reason)
};
// Every *.bvh under `dir` (sorted by name); takes that fail are skipped with the reason.
DatasetRead read_dataset(const std::filesystem::path& dir, const BvhImportOptions& options);
inline DatasetRead read_dataset(const std::filesystem::path& dir, LengthUnit units = LengthUnit::Auto) {
  BvhImportOptions o;
  o.units = units;
  return read_dataset(dir, o);
}

}  // namespace waymark
