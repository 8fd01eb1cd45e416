#pragma once
// glTF 2.0 export of a motion (binary .glb, one file, metres, Y up): the 22 joints as a node
// hierarchy with a skin (rest translations = the skeleton's offsets, inverse bind matrices
// of the rest pose), and one animation with a rotation channel per joint and the root's
// translation, one keyframe per frame, linear interpolation. Blender, three.js and
// Unity's glTF importers read it as an armature with an action. Deterministic: the same
// clip gives the same bytes.
#include <string>

#include "motion/skeleton.h"

namespace waymark {

// The .glb bytes; `name` names the scene and the animation.
std::string write_glb(const MotionClip& clip, const std::string& name);
// Any hierarchy (a character's: motion/character.h), Waymark's axes, metres.
struct TreeMotion;
std::string write_glb(const TreeMotion& motion, const std::string& name);

}  // namespace waymark
