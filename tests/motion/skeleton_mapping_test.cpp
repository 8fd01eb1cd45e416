// Any humanoid BVH in (issue 16): skeletons written from the documented hierarchies of other
// tools — their names, extra roots, extra spine segments, split and twist bones, fingers, toe
// and head ends, rest poses (A-pose arms) and axes (Z up) — are mapped to the 22 joints, and
// the mapped clip puts each of them where the file's own forward kinematics does (1e-5 m).
#include "motion/skeleton_mapping.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <map>
#include <random>
#include <sstream>

#include "clips.h"
#include "core/error.h"
#include "motion/bvh.h"
#include "motion/character.h"
#include "test_util.h"

namespace waymark {
namespace {
namespace fs = std::filesystem;

// A rig: joints with rest positions (metres, Waymark axes: Y up, facing +Z, left at +X), the
// part of the 22 each one is (or ""), and whether it turns in the motion (joints inside a
// chain between two mapped joints stay still: their rotation would move the mapped joints in
// a way no 22-joint skeleton can follow).
struct Bone {
  std::string name, parent;
  Eigen::Vector3d at;
  std::string role;
  bool still = false;
};
struct Rig {
  std::string tool;
  std::vector<Bone> bones;
  Eigen::Matrix3d to_file = Eigen::Matrix3d::Identity();  // Waymark axes → the file's
  std::vector<std::string> virtual_roles;
  const Bone& bone(const std::string& n) const {
    for (const auto& b : bones)
      if (b.name == n) return b;
    throw Error("no bone " + n);
  }
  void add(const std::string& name, const std::string& parent, const Eigen::Vector3d& at, const std::string& role = "",
           bool still = false) {
    bones.push_back({name, parent, at, role, still});
  }
};

// The 22 joints' rest positions of the default adult skeleton.
std::array<Eigen::Vector3d, kJoints> canonical() {
  const Skeleton s = default_adult_skeleton();
  std::array<Eigen::Vector3d, kJoints> p{};
  p[0] = Eigen::Vector3d(0, 0.95, 0);
  for (int k = 1; k < kJoints; ++k)
    p[static_cast<std::size_t>(k)] = p[static_cast<std::size_t>(kJointParents[static_cast<std::size_t>(k)])] + s.offsets[static_cast<std::size_t>(k)];
  return p;
}
const std::array<Eigen::Vector3d, kJoints> P = canonical();
Eigen::Vector3d at(int k) { return P[static_cast<std::size_t>(k)]; }
Eigen::Vector3d lerp(int a, int b, double f) { return (1 - f) * at(a) + f * at(b); }

// Five fingers of three joints and an end below `hand` (x: the side's outward sign).
void fingers(Rig& r, const std::string& hand, const Eigen::Vector3d& wrist, double x, const std::string& prefix,
             const std::string& suffix) {
  const char* names[5] = {"Thumb", "Index", "Middle", "Ring", "Pinky"};
  for (int f = 0; f < 5; ++f) {
    std::string parent = hand;
    for (int i = 1; i <= 4; ++i) {
      const std::string n = prefix + names[f] + std::to_string(i) + suffix;
      r.add(n, parent, wrist + Eigen::Vector3d(x * (0.03 + 0.025 * i), -0.005 * f, 0.02 * (f - 2)));
      parent = n;
    }
  }
}

// Mixamo: mixamorig: prefix, three spine joints, head top and toe ends, fingers.
Rig mixamo(const std::string& pre = "mixamorig:") {
  Rig r;
  r.tool = "Mixamo";
  r.add(pre + "Hips", "", at(kPelvis), "pelvis");
  r.add(pre + "Spine", pre + "Hips", at(kSpine1), "spine1");
  r.add(pre + "Spine1", pre + "Spine", at(kSpine2), "spine2");
  r.add(pre + "Spine2", pre + "Spine1", at(kSpine3), "spine3");
  r.add(pre + "Neck", pre + "Spine2", at(kNeck), "neck");
  r.add(pre + "Head", pre + "Neck", at(kHead), "head");
  r.add(pre + "HeadTop_End", pre + "Head", at(kHead) + Eigen::Vector3d(0, 0.18, 0));
  for (int side : {1, -1}) {
    const std::string S = side > 0 ? "Left" : "Right", s = side > 0 ? "left_" : "right_";
    const int o = side > 0 ? 0 : 1;
    r.add(pre + S + "Shoulder", pre + "Spine2", at(kLeftCollar + o), s + "collar");
    r.add(pre + S + "Arm", pre + S + "Shoulder", at(kLeftShoulder + o), s + "shoulder");
    r.add(pre + S + "ForeArm", pre + S + "Arm", at(kLeftElbow + o), s + "elbow");
    r.add(pre + S + "Hand", pre + S + "ForeArm", at(kLeftWrist + o), s + "wrist");
    fingers(r, pre + S + "Hand", at(kLeftWrist + o), side, pre + S + "Hand", "");
    r.add(pre + S + "UpLeg", pre + "Hips", at(kLeftHip + o), s + "hip");
    r.add(pre + S + "Leg", pre + S + "UpLeg", at(kLeftKnee + o), s + "knee");
    r.add(pre + S + "Foot", pre + S + "Leg", at(kLeftAnkle + o), s + "ankle");
    r.add(pre + S + "ToeBase", pre + S + "Foot", at(kLeftFoot + o), s + "foot");
    r.add(pre + S + "Toe_End", pre + S + "ToeBase", at(kLeftFoot + o) + Eigen::Vector3d(0, 0, 0.06));
  }
  return r;
}

// The same structure with meaningless names: mapped by the structure alone.
Rig anonymous() {
  Rig r = mixamo("");
  r.tool = "anonymous";
  std::map<std::string, std::string> rename;
  for (std::size_t i = 0; i < r.bones.size(); ++i) rename[r.bones[i].name] = "j" + std::to_string(i);
  for (auto& b : r.bones) {
    b.name = rename[b.name];
    if (!b.parent.empty()) b.parent = rename[b.parent];
  }
  return r;
}

// Unreal's mannequin: an extra root with IK chains beside the pelvis, twist bones as leaves,
// arms in an A-pose (40° down), Z up with the character facing +Y.
Rig unreal() {
  Rig r;
  r.tool = "Unreal mannequin";
  r.to_file << -1, 0, 0, 0, 0, 1, 0, 1, 0;  // left → -X, up → +Z, forward → +Y
  auto apose = [&](int k, int side) {
    const Eigen::Vector3d sh = at(side > 0 ? kLeftShoulder : kRightShoulder);
    return Eigen::Vector3d(sh + Eigen::AngleAxisd(-side * 40 * M_PI / 180, Eigen::Vector3d::UnitZ()) * (at(k) - sh));
  };
  r.add("root", "", Eigen::Vector3d::Zero());
  r.add("pelvis", "root", at(kPelvis), "pelvis");
  r.add("spine_01", "pelvis", at(kSpine1), "spine1");
  r.add("spine_02", "spine_01", at(kSpine2), "spine2");
  r.add("spine_03", "spine_02", at(kSpine3), "spine3");
  r.add("neck_01", "spine_03", at(kNeck), "neck");
  r.add("head", "neck_01", at(kHead), "head");
  for (int side : {1, -1}) {
    const std::string l = side > 0 ? "_l" : "_r", s = side > 0 ? "left_" : "right_";
    const int o = side > 0 ? 0 : 1;
    r.add("clavicle" + l, "spine_03", at(kLeftCollar + o), s + "collar");
    r.add("upperarm" + l, "clavicle" + l, at(kLeftShoulder + o), s + "shoulder");
    r.add("lowerarm" + l, "upperarm" + l, apose(kLeftElbow + o, side), s + "elbow");
    r.add("hand" + l, "lowerarm" + l, apose(kLeftWrist + o, side), s + "wrist");
    r.add("upperarm_twist_01" + l, "upperarm" + l, 0.5 * (at(kLeftShoulder + o) + apose(kLeftElbow + o, side)));
    r.add("lowerarm_twist_01" + l, "lowerarm" + l, 0.5 * (apose(kLeftElbow + o, side) + apose(kLeftWrist + o, side)));
    Rig f;
    fingers(f, "hand" + l, Eigen::Vector3d::Zero(), side, "", l);
    for (auto b : f.bones) {
      b.at = apose(kLeftWrist + o, side) + Eigen::AngleAxisd(-side * 40 * M_PI / 180, Eigen::Vector3d::UnitZ()) * b.at;
      r.bones.push_back(b);
    }
    r.add("thigh" + l, "pelvis", at(kLeftHip + o), s + "hip");
    r.add("thigh_twist_01" + l, "thigh" + l, lerp(kLeftHip + o, kLeftKnee + o, 0.5));
    r.add("calf" + l, "thigh" + l, at(kLeftKnee + o), s + "knee");
    r.add("calf_twist_01" + l, "calf" + l, lerp(kLeftKnee + o, kLeftAnkle + o, 0.5));
    r.add("foot" + l, "calf" + l, at(kLeftAnkle + o), s + "ankle");
    r.add("ball" + l, "foot" + l, at(kLeftFoot + o), s + "foot");
  }
  r.add("ik_foot_root", "root", Eigen::Vector3d::Zero());
  r.add("ik_foot_l", "ik_foot_root", at(kLeftAnkle));
  r.add("ik_foot_r", "ik_foot_root", at(kRightAnkle));
  r.add("ik_hand_root", "root", Eigen::Vector3d::Zero());
  r.add("ik_hand_gun", "ik_hand_root", at(kRightWrist));
  r.add("ik_hand_r", "ik_hand_gun", at(kRightWrist));
  r.add("ik_hand_l", "ik_hand_gun", at(kLeftWrist));
  return r;
}

// Blender's Rigify (DEF bones): .L/.R, split bones (thigh.L.001) inside the chains, a
// seven-bone spine whose last three are neck and head, Z up facing -Y.
Rig rigify() {
  Rig r;
  r.tool = "Blender Rigify";
  r.to_file << 1, 0, 0, 0, 0, -1, 0, 1, 0;  // left → +X, up → +Z, forward → -Y
  r.add("DEF-spine", "", at(kPelvis), "pelvis");
  r.add("DEF-spine.001", "DEF-spine", at(kSpine1), "spine1");
  r.add("DEF-spine.002", "DEF-spine.001", at(kSpine2), "spine2");
  r.add("DEF-spine.003", "DEF-spine.002", at(kSpine3), "spine3");
  r.add("DEF-spine.004", "DEF-spine.003", at(kNeck), "neck");
  r.add("DEF-spine.005", "DEF-spine.004", lerp(kNeck, kHead, 0.5), "", true);
  r.add("DEF-spine.006", "DEF-spine.005", at(kHead), "head");
  for (int side : {1, -1}) {
    const std::string L = side > 0 ? ".L" : ".R", s = side > 0 ? "left_" : "right_";
    const int o = side > 0 ? 0 : 1;
    r.add("DEF-shoulder" + L, "DEF-spine.003", at(kLeftCollar + o), s + "collar");
    r.add("DEF-upper_arm" + L, "DEF-shoulder" + L, at(kLeftShoulder + o), s + "shoulder");
    r.add("DEF-upper_arm" + L + ".001", "DEF-upper_arm" + L, lerp(kLeftShoulder + o, kLeftElbow + o, 0.5), "", true);
    r.add("DEF-forearm" + L, "DEF-upper_arm" + L + ".001", at(kLeftElbow + o), s + "elbow");
    r.add("DEF-forearm" + L + ".001", "DEF-forearm" + L, lerp(kLeftElbow + o, kLeftWrist + o, 0.5), "", true);
    r.add("DEF-hand" + L, "DEF-forearm" + L + ".001", at(kLeftWrist + o), s + "wrist");
    fingers(r, "DEF-hand" + L, at(kLeftWrist + o), side, "DEF-f_", L);
    r.add("DEF-thigh" + L, "DEF-spine", at(kLeftHip + o), s + "hip");
    r.add("DEF-thigh" + L + ".001", "DEF-thigh" + L, lerp(kLeftHip + o, kLeftKnee + o, 0.5), "", true);
    r.add("DEF-shin" + L, "DEF-thigh" + L + ".001", at(kLeftKnee + o), s + "knee");
    r.add("DEF-shin" + L + ".001", "DEF-shin" + L, lerp(kLeftKnee + o, kLeftAnkle + o, 0.5), "", true);
    r.add("DEF-foot" + L, "DEF-shin" + L + ".001", at(kLeftAnkle + o), s + "ankle");
    r.add("DEF-toe" + L, "DEF-foot" + L, at(kLeftFoot + o), s + "foot");
  }
  return r;
}

// 3ds Max Biped: Bip01 above Bip01 Pelvis, the thighs below Bip01 Spine (the branching joint
// is the pelvis), the clavicles below Bip01 Neck (so the neck is virtual), Nub ends, Z up
// facing -Y.
Rig biped() {
  Rig r;
  r.tool = "3ds Max Biped";
  r.to_file << 1, 0, 0, 0, 0, -1, 0, 1, 0;
  r.add("Bip01", "", at(kPelvis));
  r.add("Bip01 Pelvis", "Bip01", at(kPelvis), "", true);
  r.add("Bip01 Spine", "Bip01 Pelvis", at(kPelvis), "pelvis");
  r.add("Bip01 Spine1", "Bip01 Spine", at(kSpine1), "spine1");
  r.add("Bip01 Spine2", "Bip01 Spine1", at(kSpine2), "spine2");
  r.add("Bip01 Neck", "Bip01 Spine2", at(kSpine3), "spine3");
  r.add("Bip01 Head", "Bip01 Neck", at(kHead), "head");
  r.add("Bip01 HeadNub", "Bip01 Head", at(kHead) + Eigen::Vector3d(0, 0.2, 0));
  r.virtual_roles = {"neck"};
  for (int side : {1, -1}) {
    const std::string S = side > 0 ? " L " : " R ", s = side > 0 ? "left_" : "right_";
    const int o = side > 0 ? 0 : 1;
    r.add("Bip01" + S + "Clavicle", "Bip01 Neck", at(kLeftCollar + o), s + "collar");
    r.add("Bip01" + S + "UpperArm", "Bip01" + S + "Clavicle", at(kLeftShoulder + o), s + "shoulder");
    r.add("Bip01" + S + "Forearm", "Bip01" + S + "UpperArm", at(kLeftElbow + o), s + "elbow");
    r.add("Bip01" + S + "Hand", "Bip01" + S + "Forearm", at(kLeftWrist + o), s + "wrist");
    for (int f = 0; f < 5; ++f) {
      std::string parent = "Bip01" + S + "Hand";
      for (int i = 0; i < 4; ++i) {
        const std::string n = "Bip01" + S + "Finger" + std::to_string(f) + (i == 3 ? "Nub" : (i ? std::to_string(i) : ""));
        r.add(n, parent, at(kLeftWrist + o) + Eigen::Vector3d(side * 0.03 * (i + 1), -0.005 * f, 0.02 * (f - 2)));
        parent = n;
      }
    }
    r.add("Bip01" + S + "Thigh", "Bip01 Spine", at(kLeftHip + o), s + "hip");
    r.add("Bip01" + S + "Calf", "Bip01" + S + "Thigh", at(kLeftKnee + o), s + "knee");
    r.add("Bip01" + S + "Foot", "Bip01" + S + "Calf", at(kLeftAnkle + o), s + "ankle");
    r.add("Bip01" + S + "Toe0", "Bip01" + S + "Foot", at(kLeftFoot + o), s + "foot");
    r.add("Bip01" + S + "Toe0Nub", "Bip01" + S + "Toe0", at(kLeftFoot + o) + Eigen::Vector3d(0, 0, 0.05));
  }
  return r;
}

// Bandai-Namco Research Motion: Hips, Spine, Chest (one spine joint: spine2 is virtual),
// Shoulder_L as the collar, no fingers (the hand ends the arm).
Rig bandai() {
  Rig r;
  r.tool = "Bandai-Namco";
  r.add("Hips", "", at(kPelvis), "pelvis");
  r.add("Spine", "Hips", at(kSpine1), "spine1");
  r.add("Chest", "Spine", at(kSpine3), "spine3");
  r.add("Neck", "Chest", at(kNeck), "neck");
  r.add("Head", "Neck", at(kHead), "head");
  r.virtual_roles = {"spine2"};
  for (int side : {1, -1}) {
    const std::string L = side > 0 ? "_L" : "_R", s = side > 0 ? "left_" : "right_";
    const int o = side > 0 ? 0 : 1;
    r.add("Shoulder" + L, "Chest", at(kLeftCollar + o), s + "collar");
    r.add("UpperArm" + L, "Shoulder" + L, at(kLeftShoulder + o), s + "shoulder");
    r.add("LowerArm" + L, "UpperArm" + L, at(kLeftElbow + o), s + "elbow");
    r.add("Hand" + L, "LowerArm" + L, at(kLeftWrist + o), s + "wrist");
    r.add("UpperLeg" + L, "Hips", at(kLeftHip + o), s + "hip");
    r.add("LowerLeg" + L, "UpperLeg" + L, at(kLeftKnee + o), s + "knee");
    r.add("Foot" + L, "LowerLeg" + L, at(kLeftAnkle + o), s + "ankle");
    r.add("Toes" + L, "Foot" + L, at(kLeftFoot + o), s + "foot");
  }
  return r;
}

// Xsens MVN: Pelvis, L5, L3, T12, T8 (the shoulders branch there), Neck, Head; no collar
// on this variant's arms (upper arms straight off T8: the collars are virtual).
Rig xsens() {
  Rig r;
  r.tool = "Xsens MVN";
  r.add("Pelvis", "", at(kPelvis), "pelvis");
  r.add("L5", "Pelvis", lerp(kPelvis, kSpine2, 0.4), "spine1");
  // spine1 and spine2: the joints nearest a third and two thirds of the way to T8.
  r.add("L3", "L5", at(kSpine2), "spine2");
  r.add("T12", "L3", lerp(kSpine2, kSpine3, 0.5), "", true);
  r.add("T8", "T12", at(kSpine3), "spine3");
  r.add("Neck", "T8", at(kNeck), "neck");
  r.add("Head", "Neck", at(kHead), "head");
  r.virtual_roles = {"left_collar", "right_collar"};
  for (int side : {1, -1}) {
    const std::string S = side > 0 ? "Left" : "Right", s = side > 0 ? "left_" : "right_";
    const int o = side > 0 ? 0 : 1;
    r.add(S + "UpperArm", "T8", at(kLeftShoulder + o), s + "shoulder");
    r.add(S + "ForeArm", S + "UpperArm", at(kLeftElbow + o), s + "elbow");
    r.add(S + "Hand", S + "ForeArm", at(kLeftWrist + o), s + "wrist");
    r.add(S + "UpperLeg", "Pelvis", at(kLeftHip + o), s + "hip");
    r.add(S + "LowerLeg", S + "UpperLeg", at(kLeftKnee + o), s + "knee");
    r.add(S + "Foot", S + "LowerLeg", at(kLeftAnkle + o), s + "ankle");
    r.add(S + "Toe", S + "Foot", at(kLeftFoot + o), s + "foot");
  }
  return r;
}

// CMU (cgspeed): LHipJoint at the pelvis before the thigh, LowerBack, Neck1, finger base and
// thumb below the hand — the naming table's case.
Rig cmu() {
  Rig r;
  r.tool = "CMU";
  r.add("Hips", "", at(kPelvis), "pelvis");
  r.add("LowerBack", "Hips", at(kSpine1), "spine1");
  r.add("Spine", "LowerBack", at(kSpine2), "spine2");
  r.add("Spine1", "Spine", at(kSpine3), "spine3");
  r.add("Neck", "Spine1", at(kNeck), "neck");
  r.add("Neck1", "Neck", lerp(kNeck, kHead, 0.5), "", true);
  r.add("Head", "Neck1", at(kHead), "head");
  for (int side : {1, -1}) {
    const std::string S = side > 0 ? "Left" : "Right", c = side > 0 ? "L" : "R", s = side > 0 ? "left_" : "right_";
    const int o = side > 0 ? 0 : 1;
    r.add(c + "HipJoint", "Hips", at(kPelvis), "", true);
    r.add(S + "UpLeg", c + "HipJoint", at(kLeftHip + o), s + "hip");
    r.add(S + "Leg", S + "UpLeg", at(kLeftKnee + o), s + "knee");
    r.add(S + "Foot", S + "Leg", at(kLeftAnkle + o), s + "ankle");
    r.add(S + "ToeBase", S + "Foot", at(kLeftFoot + o), s + "foot");
    r.add(S + "Shoulder", "Spine1", at(kLeftCollar + o), s + "collar");
    r.add(S + "Arm", S + "Shoulder", at(kLeftShoulder + o), s + "shoulder");
    r.add(S + "ForeArm", S + "Arm", at(kLeftElbow + o), s + "elbow");
    r.add(S + "Hand", S + "ForeArm", at(kLeftWrist + o), s + "wrist");
    r.add(S + "FingerBase", S + "Hand", at(kLeftWrist + o) + Eigen::Vector3d(side * 0.06, 0, 0));
    r.add(S + "HandIndex1", S + "FingerBase", at(kLeftWrist + o) + Eigen::Vector3d(side * 0.09, 0, 0));
    r.add(c + "Thumb", S + "Hand", at(kLeftWrist + o) + Eigen::Vector3d(side * 0.02, 0, 0.03));
  }
  return r;
}

// The rig as BVH text (centimetres, in the file's axes) with `frames` frames: the root
// moves, every joint that is not `still` turns by up to ±35° about each axis.
std::string bvh_of(const Rig& r, int frames, unsigned seed) {
  std::map<std::string, std::vector<std::size_t>> children;
  std::size_t root = 0;
  for (std::size_t i = 0; i < r.bones.size(); ++i) {
    if (r.bones[i].parent.empty()) root = i;
    else children[r.bones[i].parent].push_back(i);
  }
  std::ostringstream s;
  std::vector<std::size_t> order;
  auto v3 = [&](const Eigen::Vector3d& v) {
    const Eigen::Vector3d f = r.to_file * v * 100.0;
    std::ostringstream o;
    o.precision(10);
    o << f.x() << " " << f.y() << " " << f.z();
    return o.str();
  };
  std::function<void(std::size_t, int)> emit = [&](std::size_t i, int depth) {
    const Bone& b = r.bones[i];
    const std::string ind(static_cast<std::size_t>(depth), ' ');
    order.push_back(i);
    s << ind << (depth == 0 ? "ROOT " : "JOINT ") << b.name << "\n" << ind << "{\n";
    s << ind << " OFFSET " << v3(depth == 0 ? b.at : Eigen::Vector3d(b.at - r.bone(b.parent).at)) << "\n";
    s << ind << (depth == 0 ? " CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
                            : " CHANNELS 3 Zrotation Xrotation Yrotation\n");
    const auto it = children.find(b.name);
    if (it == children.end())
      s << ind << " End Site\n" << ind << " {\n" << ind << "  OFFSET " << v3(Eigen::Vector3d(0, 0.03, 0)) << "\n" << ind << " }\n";
    else
      for (std::size_t c : it->second) emit(c, depth + 1);
    s << ind << "}\n";
  };
  s << "HIERARCHY\n";
  emit(root, 0);
  s << "MOTION\nFrames: " << frames << "\nFrame Time: 0.0333333\n";
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> angle(-35, 35), step(-20, 20);
  for (int f = 0; f < frames; ++f) {
    const Eigen::Vector3d root_at = r.bones[root].at + Eigen::Vector3d(step(rng), 0, step(rng)) * 0.01 * f;
    s << v3(root_at);
    for (std::size_t i : order) {
      for (int c = 0; c < 3; ++c) s << " " << (r.bones[i].still ? 0.0 : angle(rng));
    }
    s << "\n";
  }
  return s.str();
}

// The file's own forward kinematics (every joint, ZXY channels as written): world positions.
std::vector<std::vector<Eigen::Vector3d>> file_fk(const BvhFile& f) {
  std::vector<std::vector<Eigen::Vector3d>> out;
  for (const auto& row : f.frames) {
    std::vector<Eigen::Matrix3d> R(f.joints.size());
    std::vector<Eigen::Vector3d> p(f.joints.size());
    for (std::size_t j = 0; j < f.joints.size(); ++j) {
      const BvhJoint& b = f.joints[j];
      const std::size_t c0 = static_cast<std::size_t>(b.first_channel) + (b.parent < 0 ? 3 : 0);
      const Eigen::Matrix3d r = (Eigen::AngleAxisd(row[c0] * M_PI / 180, Eigen::Vector3d::UnitZ()) *
                                 Eigen::AngleAxisd(row[c0 + 1] * M_PI / 180, Eigen::Vector3d::UnitX()) *
                                 Eigen::AngleAxisd(row[c0 + 2] * M_PI / 180, Eigen::Vector3d::UnitY()))
                                    .toRotationMatrix();
      if (b.parent < 0) {
        R[j] = r;
        p[j] = Eigen::Vector3d(row[0], row[1], row[2]) * 0.01;
      } else {
        const auto q = static_cast<std::size_t>(b.parent);
        R[j] = R[q] * r;
        p[j] = p[q] + R[q] * b.offset * 0.01;
      }
    }
    out.push_back(p);
  }
  return out;
}

int file_index(const BvhFile& f, const std::string& name) {
  for (std::size_t j = 0; j < f.joints.size(); ++j)
    if (f.joints[j].name == name) return static_cast<int>(j);
  return -1;
}

void expect_rig_maps(const Rig& rig, const std::string& method_prefix) {
  SCOPED_TRACE(rig.tool);
  const BvhFile f = parse_bvh_text(bvh_of(rig, 4, 11), rig.tool + ".bvh");
  const BvhImport im = bvh_to_clip(f, rig.tool + ".bvh");
  EXPECT_EQ(im.naming.rfind(method_prefix, 0), 0u) << im.naming;
  EXPECT_DOUBLE_EQ(im.unit_scale, 0.01);
  // Every part where the rig says it is, the virtual ones virtual.
  for (const Bone& b : rig.bones) {
    if (b.role.empty()) continue;
    const int k = joint_index(b.role);
    ASSERT_GE(k, 0) << b.role;
    EXPECT_EQ(im.mapping.joint[static_cast<std::size_t>(k)], file_index(f, b.name))
        << b.role << " should be \"" << b.name << "\"; the mapping says:\n"
        << [&] {
             std::string all;
             for (const auto& line : im.mapping.reasons) all += "  " + line + "\n";
             return all;
           }();
  }
  for (const std::string& v : rig.virtual_roles) EXPECT_TRUE(im.mapping.is_virtual(joint_index(v))) << v;
  // The file's axes turned into Waymark's: exactly the rig's.
  EXPECT_TRUE(im.mapping.to_waymark.isApprox(rig.to_file.transpose(), 1e-12)) << im.mapping.to_waymark;
  // Positions: the clip's forward kinematics against the file's, turned into Waymark's axes.
  const auto fk = file_fk(f);
  const std::vector<GlobalPose> g = forward_kinematics(im.clip);
  ASSERT_EQ(g.size(), fk.size());
  for (std::size_t fr = 0; fr < fk.size(); ++fr)
    for (int k = 0; k < kJoints; ++k) {
      const auto ku = static_cast<std::size_t>(k);
      Eigen::Vector3d want;
      if (im.mapping.is_virtual(k)) {
        // On its bone: the bone's start plus the fraction of the way to its end.
        const int e = im.mapping.bone_end[ku];
        const int s = f.joints[static_cast<std::size_t>(e)].parent;
        want = fk[fr][static_cast<std::size_t>(s)] + im.mapping.fraction[ku] * (fk[fr][static_cast<std::size_t>(e)] -
                                                                               fk[fr][static_cast<std::size_t>(s)]);
      } else {
        want = fk[fr][static_cast<std::size_t>(im.mapping.joint[ku])];
      }
      want = rig.to_file.transpose() * want;
      EXPECT_LT((g[fr].position[ku] - want).norm(), 1e-5) << kJointNames[ku] << " frame " << fr;
    }
  // Standing upright in Waymark's frame: the head above the pelvis, the left hip at +X.
  const GlobalPose rest = forward_kinematics(im.clip.skeleton, PoseFrame{Eigen::Vector3d::Zero(), [] {
                                                std::array<Eigen::Matrix3d, kJoints> a{};
                                                a.fill(Eigen::Matrix3d::Identity());
                                                return a;
                                              }()});
  EXPECT_GT(rest.position[kHead].y() - rest.position[kPelvis].y(), 0.4);
  EXPECT_GT(rest.position[kLeftHip].x(), rest.position[kRightHip].x());
  EXPECT_GT(rest.position[kLeftFoot].z(), rest.position[kLeftAnkle].z());
}

TEST(SkeletonMapping, ToolSkeletonsMapByStructureOrNamesToTheSamePositions) {
  expect_rig_maps(mixamo(), "names (lafan)");
  expect_rig_maps(cmu(), "names (cmu)");
  expect_rig_maps(anonymous(), "structure");
  expect_rig_maps(unreal(), "structure");
  expect_rig_maps(rigify(), "structure");
  expect_rig_maps(biped(), "structure");
  expect_rig_maps(bandai(), "structure");
  expect_rig_maps(xsens(), "structure");
}

TEST(SkeletonMapping, TheNamingsRigsAlsoMapByTheirStructureAlone) {
  // The rigs the name tables know give the same parts when their names say nothing.
  for (Rig r : {mixamo(), cmu()}) {
    std::map<std::string, std::string> rename;
    for (std::size_t i = 0; i < r.bones.size(); ++i) rename[r.bones[i].name] = "bone" + std::to_string(i);
    for (auto& b : r.bones) {
      b.name = rename[b.name];
      if (!b.parent.empty()) b.parent = rename[b.parent];
    }
    r.tool += " (renamed)";
    expect_rig_maps(r, "structure");
  }
}

BvhImport import_text(const std::string& text, const JointMapOverrides* jm = nullptr) {
  BvhImportOptions o;
  if (jm) o.joint_map = *jm;
  return bvh_to_clip(parse_bvh_text(text, "rig.bvh"), "rig.bvh", o);
}
std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(SkeletonMapping, AJointMapOverridesAndItsMistakesAreNamed) {
  test::TempDir dir;
  const std::string text = bvh_of(anonymous(), 2, 3);
  // Collar and shoulder named the other way round: a map that breaks the hierarchy is an
  // error naming the joint.
  const Rig a = anonymous();
  std::string collar, shoulder;
  for (const auto& b : a.bones) {
    if (b.role == "left_collar") collar = b.name;
    if (b.role == "left_shoulder") shoulder = b.name;
  }
  test::write_text(dir / "swap.json", "{\"left_collar\": \"" + shoulder + "\", \"left_shoulder\": \"" + collar + "\"}");
  JointMapOverrides swap = read_joint_map(dir / "swap.json");
  std::string e = error_of([&] { import_text(text, &swap); });
  EXPECT_NE(e.find("is not below"), std::string::npos) << e;
  // A map that names one joint: applied on top of the structure, and the method says so.
  test::write_text(dir / "ok.json", "{\"left_collar\": \"" + collar + "\"}");
  JointMapOverrides ok = read_joint_map(dir / "ok.json");
  const BvhImport im = import_text(text, &ok);
  EXPECT_EQ(im.naming, "structure + joint map");
  // Unknown names, on either side, and malformed files.
  test::write_text(dir / "bad1.json", "{\"left_hand\": \"j3\"}");
  e = error_of([&] { read_joint_map(dir / "bad1.json"); });
  EXPECT_NE(e.find("bad1.json"), std::string::npos) << e;
  EXPECT_NE(e.find("\"left_hand\" is not one of the 22 joints"), std::string::npos) << e;
  test::write_text(dir / "bad2.json", "{\"left_wrist\": \"no_such_bone\"}");
  JointMapOverrides bad2 = read_joint_map(dir / "bad2.json");
  e = error_of([&] { import_text(text, &bad2); });
  EXPECT_NE(e.find("bad2.json: left_wrist: \"no_such_bone\" is not a joint of rig.bvh"), std::string::npos) << e;
  test::write_text(dir / "bad3.json", "[1, 2");
  e = error_of([&] { read_joint_map(dir / "bad3.json"); });
  EXPECT_NE(e.find("bad3.json: not valid JSON"), std::string::npos) << e;
  test::write_text(dir / "bad4.json", "{\"left_wrist\": 3}");
  e = error_of([&] { read_joint_map(dir / "bad4.json"); });
  EXPECT_NE(e.find("left_wrist: expected the file's joint name"), std::string::npos) << e;
  e = error_of([&] { read_joint_map(dir / "missing.json"); });
  EXPECT_NE(e.find("missing.json: cannot open"), std::string::npos) << e;
}

TEST(SkeletonMapping, SkeletonsThatAreNotHumanoidsNameTheChainNotFound) {
  // No legs: only a spine with arms.
  Rig noleg = bandai();
  std::vector<Bone> kept;
  for (const auto& b : noleg.bones)
    if (b.name.find("Leg") == std::string::npos && b.name.find("Foot") == std::string::npos &&
        b.name.find("Toes") == std::string::npos)
      kept.push_back(b);
  noleg.bones = kept;
  std::string e = error_of([&] { import_text(bvh_of(noleg, 1, 1)); });
  EXPECT_NE(e.find("rig.bvh: no pelvis found"), std::string::npos) << e;
  EXPECT_NE(e.find("--joint-map"), std::string::npos) << e;
  // Legs whose chains never turn forward to a toe (the last joint straight below the last
  // but one): no ankle.
  Rig nofeet = bandai();
  for (auto& b : nofeet.bones)
    if (b.name.rfind("Toes", 0) == 0) b.at = nofeet.bone(b.parent).at - Eigen::Vector3d(0, 0.1, 0);
  e = error_of([&] { import_text(bvh_of(nofeet, 1, 1)); });
  EXPECT_NE(e.find("rig.bvh: cannot find the ankle of a leg"), std::string::npos) << e;
  // Two roots, an empty hierarchy: the parser says so with the line.
  const std::string one = bvh_of(bandai(), 1, 1);
  const std::string hier = one.substr(0, one.find("MOTION"));
  e = error_of([&] { parse_bvh_text(hier + hier.substr(hier.find("ROOT")) + one.substr(one.find("MOTION")), "two.bvh"); });
  EXPECT_NE(e.find("two.bvh:"), std::string::npos) << e;
  EXPECT_NE(e.find("second ROOT"), std::string::npos) << e;
  e = error_of([&] { parse_bvh_text("HIERARCHY\nMOTION\nFrames: 0\nFrame Time: 0.1\n", "empty.bvh"); });
  EXPECT_NE(e.find("empty.bvh:2: the hierarchy is empty"), std::string::npos) << e;
}

// ---- The user's character (issue 16, part 3) ----------------------------------------------

Character character_of(const Rig& rig, test::TempDir& dir) {
  const fs::path p = dir / (rig.tool + ".bvh");
  test::write_text(p, bvh_of(rig, 1, 2));
  return read_character(p);
}

TEST(Retarget, OntoTheMotionsOwnSkeletonGivesTheMotionBack) {
  test::TempDir dir;
  const MotionClip clip = test::turning_walk(20, 9, 0.6);
  test::write_text(dir / "own.bvh", write_bvh(clip, LengthUnit::Centimetres));
  const Character ch = read_character(dir / "own.bvh");
  const std::string text = write_character_bvh(retarget(clip, ch), ch);
  const BvhImport back = bvh_to_clip(parse_bvh_text(text, "back.bvh"), "back.bvh");
  const std::vector<GlobalPose> a = forward_kinematics(clip), b = forward_kinematics(back.clip);
  for (std::size_t f = 0; f < a.size(); ++f)
    for (int k = 0; k < kJoints; ++k) {
      EXPECT_LT((a[f].position[static_cast<std::size_t>(k)] - b[f].position[static_cast<std::size_t>(k)]).norm(), 1e-6);
      EXPECT_LT((a[f].rotation[static_cast<std::size_t>(k)] - b[f].rotation[static_cast<std::size_t>(k)]).norm(), 1e-5);
    }
}

TEST(Retarget, OntoOtherToolsCharactersBonesPointAsTheSourceAndFeetStayOnTheFloor) {
  test::TempDir dir;
  const MotionClip clip = test::turning_walk(30, 9, 0.6);
  const std::vector<GlobalPose> src = forward_kinematics(clip);
  const double src_leg = clip.skeleton.offsets[kLeftKnee].norm() + clip.skeleton.offsets[kLeftAnkle].norm();
  for (const Rig& rig : {unreal(), bandai(), rigify(), biped(), mixamo(), xsens()}) {
    SCOPED_TRACE(rig.tool);
    const Character ch = character_of(rig, dir);
    const TreeMotion tm = retarget(clip, ch);
    const std::string text = write_character_bvh(tm, ch);
    // Written on the character: its names and hierarchy, in its own units and axes; the file
    // reads back through the mapping with the character's own mapping.
    const BvhFile file = parse_bvh_text(text, "out.bvh");
    ASSERT_EQ(file.joints.size(), rig.bones.size());
    for (std::size_t j = 0; j < file.joints.size(); ++j) EXPECT_EQ(file.joints[j].name, ch.file.joints[j].name);
    const BvhImport back = bvh_to_clip(file, "out.bvh");
    EXPECT_EQ(back.mapping.joint, ch.mapping.joint);
    EXPECT_TRUE(back.mapping.to_waymark.isApprox(ch.mapping.to_waymark));
    EXPECT_DOUBLE_EQ(back.unit_scale, 0.01);
    // Joints outside the 22 are held at rest.
    std::vector<bool> mapped(file.joints.size(), false);
    for (int j : ch.mapping.joint)
      if (j >= 0) mapped[static_cast<std::size_t>(j)] = true;
    for (std::size_t j = 1; j < file.joints.size(); ++j) {
      if (mapped[j]) continue;
      for (const auto& row : file.frames)
        for (int c = 0; c < 3; ++c) {
          EXPECT_EQ(row[static_cast<std::size_t>(file.joints[j].first_channel + c)], 0.0) << file.joints[j].name;
        }
    }
    // Every bone of the 22 that the character has points where the source's does (the neck's
    // and the collar's only where the character has them: Biped's neck and Xsens's collars are
    // virtual, they turn with the chest).
    const std::vector<GlobalPose> got = forward_kinematics(back.clip);
    std::vector<std::pair<int, int>> bones = {
        {kLeftHip, kLeftKnee},       {kLeftKnee, kLeftAnkle},   {kRightHip, kRightKnee},       {kRightKnee, kRightAnkle},
        {kLeftShoulder, kLeftElbow}, {kLeftElbow, kLeftWrist},  {kRightShoulder, kRightElbow}, {kRightElbow, kRightWrist},
        {kLeftAnkle, kLeftFoot},     {kRightAnkle, kRightFoot}};
    if (!ch.mapping.is_virtual(kNeck)) bones.push_back({kNeck, kHead});
    if (!ch.mapping.is_virtual(kLeftCollar)) bones.push_back({kSpine3, kLeftCollar});
    for (std::size_t f = 0; f < src.size(); ++f)
      for (const auto& [a, b] : bones) {
        const auto au = static_cast<std::size_t>(a), bu = static_cast<std::size_t>(b);
        const Eigen::Vector3d ds = (src[f].position[bu] - src[f].position[au]).normalized();
        const Eigen::Vector3d dg = (got[f].position[bu] - got[f].position[au]).normalized();
        EXPECT_GT(ds.dot(dg), std::cos(0.2 * M_PI / 180)) << kJointNames[au] << " frame " << f;
      }
    // The pelvis over the source's floor position, its height scaled by the legs.
    const double leg = (back.clip.skeleton.offsets[kLeftKnee].norm() + back.clip.skeleton.offsets[kLeftAnkle].norm());
    for (std::size_t f = 0; f < src.size(); ++f) {
      const Eigen::Vector3d &a = src[f].position[kPelvis], &b = got[f].position[kPelvis];
      EXPECT_NEAR(b.x(), a.x(), 1e-5);
      EXPECT_NEAR(b.z(), a.z(), 1e-5);
      EXPECT_NEAR(b.y(), a.y() * leg / src_leg, 1e-5);
    }
  }
}

}  // namespace
}  // namespace waymark
