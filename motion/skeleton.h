#pragma once
// The 22-joint skeleton of `representation.md` (SMPL-X body order), motion clips and
// forward kinematics. Positions in metres, Y up; rotations are 3×3 matrices.
#include <Eigen/Core>
#include <array>
#include <string>
#include <vector>

namespace waymark {

constexpr int kJoints = 22;

enum JointId : int {
  kPelvis = 0,
  kLeftHip,
  kRightHip,
  kSpine1,
  kLeftKnee,
  kRightKnee,
  kSpine2,
  kLeftAnkle,
  kRightAnkle,
  kSpine3,
  kLeftFoot,
  kRightFoot,
  kNeck,
  kLeftCollar,
  kRightCollar,
  kHead,
  kLeftShoulder,
  kRightShoulder,
  kLeftElbow,
  kRightElbow,
  kLeftWrist,
  kRightWrist,
};

extern const std::array<const char*, kJoints> kJointNames;
extern const std::array<int, kJoints> kJointParents;
// Depth-first order for writing BVH (pelvis, left leg, right leg, spine, head, arms).
extern const std::array<int, kJoints> kBvhOrder;

enum class BodyPart { Body, LeftLeg, RightLeg, LeftArm, RightArm };
// Joints of each part, for the part VQ-VAE (representation.md).
const std::vector<int>& body_part_joints(BodyPart part);
// Code prediction order at inference: body, left leg, right leg, right arm, left arm.
extern const std::array<BodyPart, 5> kPartCodeOrder;

int joint_index(const std::string& name);  // -1 when not one of the 22

struct Skeleton {
  // Rest offset of each joint from its parent, in the parent's frame (metres); the
  // pelvis offset is unused (the root position is animated).
  std::array<Eigen::Vector3d, kJoints> offsets{};
};

// One frame: the root (pelvis) position in the world and each joint's rotation relative to
// its parent (the pelvis: relative to the world).
struct PoseFrame {
  Eigen::Vector3d root = Eigen::Vector3d::Zero();
  std::array<Eigen::Matrix3d, kJoints> local{};
};

struct MotionClip {
  Skeleton skeleton;
  double fps = 30.0;
  std::vector<PoseFrame> frames;
  std::size_t size() const { return frames.size(); }
};

// A default adult rest skeleton (1.75 m, SMPL-X proportions, T-pose facing +z, left side at
// +x); used for default poses and tests.
Skeleton default_adult_skeleton();

// Global joint positions and rotations of one frame.
struct GlobalPose {
  std::array<Eigen::Vector3d, kJoints> position{};
  std::array<Eigen::Matrix3d, kJoints> rotation{};
};

GlobalPose forward_kinematics(const Skeleton& skeleton, const PoseFrame& frame);

// The left-right counterpart of each joint (pelvis, spine, neck and head: themselves).
extern const std::array<int, kJoints> kMirrorJoint;
// The pose reflected in the plane x = 0, for mirror augmentation: positions x -> -x, each
// joint takes its counterpart's place, rotations R -> M R M with M = diag(-1, 1, 1) (still
// proper rotations: the 6D axes R·z and R·y are reflected like positions).
GlobalPose mirrored(const GlobalPose& pose);
// Mirror augmentation (`dataset build --mirror`) names each reflected take NAME~mirrored, bend
// augmentation (`--bent-copies N`) its copies NAME~bent1 … NAME~bentN (NAME~mirrored~bent1 for
// a mirror image's); the trainer holds every copy of a take out with the take.
constexpr const char* kMirroredTakeSuffix = "~mirrored";
constexpr const char* kBentTakeSuffix = "~bent";
// The take a copy was made from: NAME for each of those names.
std::string source_take_name(const std::string& name);
std::vector<GlobalPose> forward_kinematics(const MotionClip& clip);

// A clip on one skeleton from per-frame world joints, positions and rotations, such as the
// networks' θ gives (pipeline/stages/assembly.cpp). Bone offsets: the mean over frames of
// R_parentᵀ (p_j − p_parent) (a mocap skeleton comes back exactly); when fitting, that mean's
// direction at the mean length |p_j − p_parent| (where the rotations scatter, the mean offset
// is shorter than the bone). Where the rotations and the positions disagree — they are
// separate outputs of a network — only the rotations reach a BVH, and its joints end up
// elsewhere than predicted. Fitting turns joints' world
// rotations, root first, so that their bones point from where the clip's joint now is to the
// predicted positions of their children: by the least rotation where a joint has one child
// (the twist about the bone stays as given), by the best rotation over its children (Kabsch)
// where it has several (pelvis, spine3); joints with no child keep their rotation.
// RotationFit::Legs fits the pelvis, hips, knees and ankles only (the feet go where the
// positions say; spine, neck and arms keep their predicted world rotations); All, every joint
// with a child (measured: the upper body's FD rose with it, docs/benchmark/history.md).
enum class RotationFit { None, Legs, All };
MotionClip clip_from_joints(const std::vector<GlobalPose>& poses, double fps, RotationFit fit);

// Resamples to `fps` by time: root positions linearly, rotations by quaternion slerp.
MotionClip resample(const MotionClip& clip, double fps);

}  // namespace waymark
