#pragma once
// A motion on any joint hierarchy: the 22 joints of representation.md, or a user's character
// (motion/character.h). The motion writers (BVH, glTF, FBX) write this; their 22-joint forms
// lay a MotionClip out as one.
#include <Eigen/Core>
#include <array>
#include <string>
#include <vector>

#include "motion/skeleton.h"

namespace waymark {

struct TreeMotion {
  // Joints: parents precede their children; a writer visits children in index order.
  std::vector<std::string> names;
  std::vector<int> parents;                // -1: the root (exactly one)
  std::vector<Eigen::Vector3d> offsets;    // rest offset from the parent (metres, Waymark axes)
  std::vector<Eigen::Vector3d> end_sites;  // a leaf's end site (from the joint); zero elsewhere
  double fps = 30.0;
  std::vector<Eigen::Vector3d> root;                 // per frame: the root joint's position
  std::vector<std::vector<Eigen::Matrix3d>> local;   // per frame, per joint: rotation in the parent's frame
  std::size_t joints() const { return names.size(); }
  std::size_t frames() const { return root.size(); }
};

// The 22-joint clip as a tree whose joint i is `order[i]` (parents first): kBvhOrder for BVH
// and FBX (depth first), the representation's order for glTF. End sites: 10 cm along the bone
// (the head's: straight up).
TreeMotion tree_motion(const MotionClip& clip, const std::array<int, kJoints>& order);

// Rest global positions of every joint (the root at the origin).
std::vector<Eigen::Vector3d> rest_positions(const TreeMotion& m);

}  // namespace waymark
