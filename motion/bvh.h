#pragma once
// BVH files. `parse_bvh` reads any hierarchy (any channel order and count per joint, End
// Sites, frame time) and reports syntax errors with the line number. `bvh_to_clip` maps the
// joints to the 22 of `representation.md` by motion/skeleton_mapping.h (known namings, else
// the skeleton's structure, a --joint-map on top), turned into Waymark's axes; extra joints
// are dropped. `write_bvh` writes what Blender's and MotionBuilder's importers
// expect: Y up, ZXY rotation channels, 6 root channels, End Sites.
#include <filesystem>
#include <string>
#include <vector>

#include "motion/skeleton.h"
#include "motion/skeleton_mapping.h"

namespace waymark {

enum class BvhChannel { Xposition, Yposition, Zposition, Xrotation, Yrotation, Zrotation };

struct BvhJoint {
  std::string name;
  int parent = -1;
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();
  std::vector<BvhChannel> channels;
  int first_channel = 0;  // column of its first channel in a MOTION row
  bool has_end_site = false;
  Eigen::Vector3d end_site = Eigen::Vector3d::Zero();
};

struct BvhFile {
  std::vector<BvhJoint> joints;  // declaration order; parents precede children
  int channel_count = 0;
  double frame_time = 1.0 / 30;
  std::vector<std::vector<double>> frames;  // frames × channel_count
};

BvhFile parse_bvh_text(const std::string& text, const std::string& source_name);
BvhFile read_bvh_file(const std::filesystem::path& path);

enum class LengthUnit { Auto, Metres, Centimetres, Millimetres, Inches };
// Parses "auto", "m", "cm", "mm", "in"; throws Error otherwise.
LengthUnit parse_length_unit(const std::string& s);

struct BvhImportOptions {
  LengthUnit units = LengthUnit::Auto;  // Auto: from the skeleton's leg length
  JointMapOverrides joint_map;          // --joint-map (empty: none)
};

struct BvhImport {
  MotionClip clip;
  double unit_scale = 1.0;      // file units -> metres
  std::string naming;           // how the joints were found: "names (smplx)", "structure", ...
  SkeletonMapping mapping;      // which file joint is which of the 22, and why
  std::vector<std::string> dropped;  // joints of the file not among the 22
};

// Maps a parsed file to the 22-joint clip (metres). Errors name `source_name`.
BvhImport bvh_to_clip(const BvhFile& file, const std::string& source_name, const BvhImportOptions& options = {});
BvhImport read_bvh(const std::filesystem::path& path, const BvhImportOptions& options = {});
// The readers' options from the command line: --bvh-units ("auto", "m", ...) and --joint-map
// (a file path, or empty for none).
BvhImportOptions bvh_import_options(const std::string& units, const std::string& joint_map_path);

// BVH text of a clip (22 joints, depth-first, 6 decimals), positions in `units`
// (Metres or Centimetres).
std::string write_bvh(const MotionClip& clip, LengthUnit units = LengthUnit::Centimetres);
// Any hierarchy (motion/tree_motion.h), lengths × per_metre, in the axes `to_file` turns
// Waymark's into (a character's own: its offsets, rotations and root positions).
struct TreeMotion;
std::string write_bvh(const TreeMotion& motion, double per_metre,
                      const Eigen::Matrix3d& to_file = Eigen::Matrix3d::Identity());

}  // namespace waymark
