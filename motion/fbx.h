#pragma once
// FBX export of a motion (binary FBX 7.4, the format Blender, Maya, MotionBuilder, Unity and
// Unreal import): the 22 joints as a LimbNode hierarchy (a skeleton, ready to be skinned)
// with the skeleton's rest offsets, a bind pose, and one take with a rotation curve per joint
// and the root's translation, one key per frame. Y up, facing +Z; lengths in metres or
// centimetres (GlobalSettings' UnitScaleFactor says which). Deterministic: the same clip gives
// the same bytes (no creation time is stamped).
//
// Written by Waymark itself, not assimp's FBX exporter: with the assimp of Debian 12 (5.2.5)
// that exporter's binary files cannot be read back by assimp's own importer, and it stamps the
// export time into every file (so the same motion would not give the same bytes).
#include <string>

#include "motion/bvh.h"
#include "motion/skeleton.h"

namespace waymark {

// The .fbx bytes; `name` names the take. `units`: Metres or Centimetres.
std::string write_fbx(const MotionClip& clip, const std::string& name, LengthUnit units = LengthUnit::Centimetres);
// Any hierarchy (a character's: motion/character.h), Waymark's axes.
struct TreeMotion;
std::string write_fbx(const TreeMotion& motion, const std::string& name, LengthUnit units = LengthUnit::Centimetres);

}  // namespace waymark
