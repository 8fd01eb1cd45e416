#pragma once
// The user's character (issue 16, part 3): a skeleton from a BVH file (or a glTF, GLB or FBX
// file's skeleton, read through assimp in a child process) — its joint names,
// hierarchy, rest offsets, extra joints, units and axes — mapped to the 22 joints by
// motion/skeleton_mapping.h, and a motion retargeted onto it:
//   - every mapped joint takes the source joint's world rotation, corrected by the rotation
//     that turns the character's rest bone onto the source's (an A-pose arm is not a T-pose
//     arm), so each bone points where the source's does;
//   - joints the 22 do not have (twist bones, fingers, extra spine segments, end joints,
//     extra roots) are held at their rest rotation;
//   - the pelvis height above the floor is scaled by the ratio of the legs (hip → knee →
//     ankle), so the feet stay on the floor; its floor position is the source's, so the
//     character sits where the motion sits.
// Retargeting onto the source's own skeleton gives the source motion back.
#include <filesystem>
#include <string>

#include "motion/bvh.h"
#include "motion/skeleton_mapping.h"
#include "motion/tree_motion.h"

namespace waymark {

struct Character {
  std::string source;       // the file, for messages
  BvhFile file;             // its hierarchy (the frames are not kept)
  SkeletonMapping mapping;  // which of its joints are the 22
  double unit_scale = 1.0;  // its length unit in metres
};

// Reads a character from a BVH file (its first frame need not be a rest pose: the hierarchy's
// offsets are) or a .glb / .gltf / .fbx (its nodes' rest positions); errors name the file.
Character read_character(const std::filesystem::path& path, const BvhImportOptions& options = {});

// `clip` on the character, in Waymark's axes and metres (write_bvh with 1 / unit_scale and
// mapping.to_waymark transposed writes it in the character's own units and axes).
TreeMotion retarget(const MotionClip& clip, const Character& character, double floor = 0.0);

// The BVH text of a retargeted motion in the character's own units and axes.
std::string write_character_bvh(const TreeMotion& motion, const Character& character);

}  // namespace waymark
