#pragma once
// Which joints of a file's skeleton are the 22 of representation.md (issue 16, "any humanoid
// BVH in"). Known namings (SMPL-X, CMU, LaFAN1 / Mixamo) are taken as they are; any other
// humanoid is mapped by its structure:
//   - the pelvis: the joint nearest the root with three deep branches (extra roots above it,
//     IK or prop chains beside it allowed); the branch holding the most joints is the spine;
//     the two others going down are the legs;
//   - up: from the legs' joints to the spine's; forward: the way the feet point (ankle → toe);
//     left = up × forward. Each is snapped to the file's nearest axis, and the clip is turned
//     into Waymark's frame (Y up, facing +Z, left at +X);
//   - a leg: the ankle where the chain turns forward to the toes, the foot after it, the hip
//     where the chain leaves the pelvis sideways, the knee halfway between (split and twist
//     joints on a bone are passed over);
//   - the chest (spine3): the first joint up the spine where two arms branch off sideways;
//     spine1 and spine2 split the way pelvis → chest in thirds; the neck is the chest's next
//     joint up, the head the joint named so or the chain's last (an end joint left out);
//   - an arm: the wrist where the fingers branch (else the end of the arm's last long bone),
//     the elbow halfway, the shoulder where the upper arm (about a forearm long) begins, the
//     collar before it.
// Names break ties (L/R, Left/Right, _l/_r, .L/.R, prefixes like mixamorig: or Bip01, "head"),
// and a joint map (--joint-map FILE.json: {"left_wrist": "hand_l", ...}) overrides anything.
// A skeleton with fewer joints (no spine2, no neck, no collar) gets virtual joints on the
// file's bone in their place, turning with it. Joints that are not mapped are dropped; their
// rotations are folded into the mapped joints' global rotations.
#include <Eigen/Core>
#include <array>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "motion/skeleton.h"

namespace waymark {

struct BvhFile;

// --joint-map: Waymark joint name → the file's joint name.
struct JointMapOverrides {
  std::map<std::string, std::string> joints;
  std::string source;  // the file it came from, for errors
};
// Reads and checks a joint map file (a JSON object of the 22 names; unknown names, non-string
// values and broken JSON are errors naming the file).
JointMapOverrides read_joint_map(const std::filesystem::path& path);

struct SkeletonMapping {
  // For each of the 22 joints: the file joint, or -1 for a virtual joint placed on the file
  // bone that ends at `bone_end` (at `fraction` of it from its start), turning with the joint
  // that bone starts at.
  std::array<int, kJoints> joint{};
  std::array<int, kJoints> bone_end{};
  std::array<double, kJoints> fraction{};
  std::string method;                // "names (smplx)", "structure", "joint map", "structure + joint map"
  std::vector<std::string> reasons;  // one line per chain: what was found and why
  // The file's axes → Waymark's (a signed permutation: file up → +Y, forward → +Z).
  Eigen::Matrix3d to_waymark = Eigen::Matrix3d::Identity();
  bool is_virtual(int k) const { return joint[static_cast<std::size_t>(k)] < 0; }
};

// Finds the 22 joints in a parsed BVH hierarchy; errors name `source` and the chain that could
// not be found.
SkeletonMapping map_skeleton(const BvhFile& file, const std::string& source,
                             const JointMapOverrides* overrides = nullptr);

}  // namespace waymark
