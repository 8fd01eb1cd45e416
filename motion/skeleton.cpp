#include "motion/skeleton.h"

#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <cctype>
#include <cmath>

#include "core/error.h"

namespace waymark {

const std::array<const char*, kJoints> kJointNames = {
    "pelvis",     "left_hip",    "right_hip",    "spine1",     "left_knee",     "right_knee",
    "spine2",     "left_ankle",  "right_ankle",  "spine3",     "left_foot",     "right_foot",
    "neck",       "left_collar", "right_collar", "head",       "left_shoulder", "right_shoulder",
    "left_elbow", "right_elbow", "left_wrist",   "right_wrist"};

const std::array<int, kJoints> kJointParents = {-1, 0, 0, 0, 1,  2,  3,  4,  5,  6,  7,
                                                8,  9, 9, 9, 12, 13, 14, 16, 17, 18, 19};

const std::array<int, kJoints> kBvhOrder = {
    kPelvis,    kLeftHip,   kLeftKnee,    kLeftAnkle,     kLeftFoot,   kRightHip,  kRightKnee,  kRightAnkle,
    kRightFoot, kSpine1,    kSpine2,      kSpine3,        kNeck,       kHead,      kLeftCollar, kLeftShoulder,
    kLeftElbow, kLeftWrist, kRightCollar, kRightShoulder, kRightElbow, kRightWrist};

const std::array<BodyPart, 5> kPartCodeOrder = {BodyPart::Body, BodyPart::LeftLeg, BodyPart::RightLeg,
                                                BodyPart::RightArm, BodyPart::LeftArm};

const std::vector<int>& body_part_joints(BodyPart part) {
  static const std::vector<int> body{0, 3, 6, 9, 12, 15}, ll{1, 4, 7, 10}, rl{2, 5, 8, 11}, la{13, 16, 18, 20},
      ra{14, 17, 19, 21};
  switch (part) {
    case BodyPart::Body:
      return body;
    case BodyPart::LeftLeg:
      return ll;
    case BodyPart::RightLeg:
      return rl;
    case BodyPart::LeftArm:
      return la;
    case BodyPart::RightArm:
      return ra;
  }
  return body;
}

int joint_index(const std::string& name) {
  for (int i = 0; i < kJoints; ++i)
    if (name == kJointNames[static_cast<std::size_t>(i)]) return i;
  return -1;
}

Skeleton default_adult_skeleton() {
  Skeleton s;
  auto& o = s.offsets;
  o[kLeftHip] = {0.06, -0.09, 0};
  o[kRightHip] = {-0.06, -0.09, 0};
  o[kSpine1] = {0, 0.11, 0};
  o[kLeftKnee] = {0.04, -0.38, 0};
  o[kRightKnee] = {-0.04, -0.38, 0};
  o[kSpine2] = {0, 0.14, 0};
  o[kLeftAnkle] = {0, -0.40, 0};
  o[kRightAnkle] = {0, -0.40, 0};
  o[kSpine3] = {0, 0.05, 0};
  o[kLeftFoot] = {0.02, -0.06, 0.12};
  o[kRightFoot] = {-0.02, -0.06, 0.12};
  o[kNeck] = {0, 0.21, 0};
  o[kLeftCollar] = {0.07, 0.11, 0};
  o[kRightCollar] = {-0.07, 0.11, 0};
  o[kHead] = {0, 0.09, 0};
  o[kLeftShoulder] = {0.11, 0.03, 0};
  o[kRightShoulder] = {-0.11, 0.03, 0};
  o[kLeftElbow] = {0.26, 0, 0};
  o[kRightElbow] = {-0.26, 0, 0};
  o[kLeftWrist] = {0.25, 0, 0};
  o[kRightWrist] = {-0.25, 0, 0};
  return s;
}

GlobalPose forward_kinematics(const Skeleton& skeleton, const PoseFrame& frame) {
  GlobalPose g;
  // Parents precede children in SMPL-X order.
  for (int j = 0; j < kJoints; ++j) {
    const std::size_t u = static_cast<std::size_t>(j);
    const int p = kJointParents[u];
    if (p < 0) {
      g.rotation[u] = frame.local[u];
      g.position[u] = frame.root;
    } else {
      const std::size_t pu = static_cast<std::size_t>(p);
      g.rotation[u] = g.rotation[pu] * frame.local[u];
      g.position[u] = g.position[pu] + g.rotation[pu] * skeleton.offsets[u];
    }
  }
  return g;
}

const std::array<int, kJoints> kMirrorJoint = {
    kPelvis,      kRightHip,     kLeftHip,       kSpine1,      kRightKnee,   kLeftKnee,     kSpine2,      kRightAnkle,
    kLeftAnkle,   kSpine3,       kRightFoot,     kLeftFoot,    kNeck,        kRightCollar,  kLeftCollar,  kHead,
    kRightShoulder, kLeftShoulder, kRightElbow, kLeftElbow,   kRightWrist,  kLeftWrist};

GlobalPose mirrored(const GlobalPose& pose) {
  const Eigen::Matrix3d M = Eigen::Vector3d(-1, 1, 1).asDiagonal();
  GlobalPose out;
  for (int j = 0; j < kJoints; ++j) {
    const auto src = static_cast<std::size_t>(kMirrorJoint[static_cast<std::size_t>(j)]);
    out.position[static_cast<std::size_t>(j)] = M * pose.position[src];
    out.rotation[static_cast<std::size_t>(j)] = M * pose.rotation[src] * M;
  }
  return out;
}

std::string source_take_name(const std::string& name) {
  std::string out = name;
  // ~bentN (one or more digits) at the end, then ~mirrored.
  const std::string bent = kBentTakeSuffix;
  std::size_t digits = 0;
  while (digits < out.size() && std::isdigit(static_cast<unsigned char>(out[out.size() - 1 - digits]))) ++digits;
  if (digits > 0 && out.size() > bent.size() + digits &&
      out.compare(out.size() - digits - bent.size(), bent.size(), bent) == 0)
    out.resize(out.size() - digits - bent.size());
  const std::string mirrored = kMirroredTakeSuffix;
  if (out.size() > mirrored.size() && out.compare(out.size() - mirrored.size(), mirrored.size(), mirrored) == 0)
    out.resize(out.size() - mirrored.size());
  return out;
}

std::vector<GlobalPose> forward_kinematics(const MotionClip& clip) {
  std::vector<GlobalPose> out;
  out.reserve(clip.frames.size());
  for (const auto& f : clip.frames) out.push_back(forward_kinematics(clip.skeleton, f));
  return out;
}

MotionClip clip_from_joints(const std::vector<GlobalPose>& poses, double fps, RotationFit fit) {
  MotionClip out;
  out.fps = fps;
  out.skeleton = default_adult_skeleton();
  if (poses.empty()) return out;
  std::array<std::vector<int>, kJoints> children;
  for (int j = 1; j < kJoints; ++j) children[static_cast<std::size_t>(kJointParents[static_cast<std::size_t>(j)])].push_back(j);
  for (int j = 1; j < kJoints; ++j) {
    const auto ju = static_cast<std::size_t>(j), pu = static_cast<std::size_t>(kJointParents[ju]);
    Eigen::Vector3d dir = Eigen::Vector3d::Zero();
    double length = 0;
    for (const GlobalPose& g : poses) {
      const Eigen::Vector3d bone = g.position[ju] - g.position[pu];
      dir += g.rotation[pu].transpose() * bone;
      length += bone.norm();
    }
    dir /= static_cast<double>(poses.size());
    length /= static_cast<double>(poses.size());
    if (fit == RotationFit::None) {
      out.skeleton.offsets[ju] = dir;  // the rotations as given: the mean offset itself
    } else {
      // A direction that averages out (rotations at odds with the bone on every frame) keeps
      // the default skeleton's; fitting makes either one point where the positions say.
      const Eigen::Vector3d along = dir.norm() > 1e-6 ? dir.normalized() : out.skeleton.offsets[ju].normalized();
      out.skeleton.offsets[ju] = along * length;
    }
  }
  for (const GlobalPose& g : poses) {
    std::array<Eigen::Matrix3d, kJoints> R = g.rotation;
    if (fit != RotationFit::None) {
      std::array<Eigen::Vector3d, kJoints> at{};  // the clip's joints, parents first
      at[0] = g.position[0];
      for (int j = 0; j < kJoints; ++j) {
        const auto ju = static_cast<std::size_t>(j);
        const std::vector<int>& ch = children[ju];
        const bool leg = j == kPelvis || j == kLeftHip || j == kRightHip || j == kLeftKnee || j == kRightKnee || j == kLeftAnkle ||
                         j == kRightAnkle;
        const bool fitted = fit == RotationFit::All || leg;
        if (fitted && ch.size() == 1) {
          const auto cu = static_cast<std::size_t>(ch[0]);
          const Eigen::Vector3d from = R[ju] * out.skeleton.offsets[cu], to = g.position[cu] - at[ju];
          if (from.norm() > 1e-9 && to.norm() > 1e-9)
            R[ju] = Eigen::Quaterniond::FromTwoVectors(from, to).toRotationMatrix() * R[ju];
        } else if (fitted && ch.size() > 1) {
          // Kabsch: the rotation taking the rest offsets closest onto the bones' targets.
          Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
          for (int c : ch) {
            const auto cu = static_cast<std::size_t>(c);
            H += out.skeleton.offsets[cu] * (g.position[cu] - at[ju]).transpose();
          }
          const Eigen::JacobiSVD<Eigen::Matrix3d> svd(H, Eigen::ComputeFullU | Eigen::ComputeFullV);
          Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
          D(2, 2) = (svd.matrixV() * svd.matrixU().transpose()).determinant() < 0 ? -1.0 : 1.0;
          R[ju] = svd.matrixV() * D * svd.matrixU().transpose();
        }
        for (int c : ch) at[static_cast<std::size_t>(c)] = at[ju] + R[ju] * out.skeleton.offsets[static_cast<std::size_t>(c)];
      }
    }
    PoseFrame f;
    f.root = g.position[kPelvis];
    for (int j = 0; j < kJoints; ++j) {
      const auto ju = static_cast<std::size_t>(j);
      f.local[ju] = j == 0 ? R[ju] : Eigen::Matrix3d(R[static_cast<std::size_t>(kJointParents[ju])].transpose() * R[ju]);
    }
    out.frames.push_back(f);
  }
  return out;
}

MotionClip resample(const MotionClip& clip, double fps) {
  if (!(fps > 0)) throw Error("resample: the frame rate must be positive");
  if (clip.frames.empty() || std::abs(clip.fps - fps) < 1e-9) {
    MotionClip c = clip;
    c.fps = fps;
    return c;
  }
  MotionClip out;
  out.skeleton = clip.skeleton;
  out.fps = fps;
  const double duration = (clip.frames.size() - 1) / clip.fps;
  const std::size_t n = static_cast<std::size_t>(std::floor(duration * fps + 1e-9)) + 1;
  out.frames.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    const double t = i / fps * clip.fps;
    const std::size_t a = std::min(static_cast<std::size_t>(std::floor(t)), clip.frames.size() - 1);
    const std::size_t b = std::min(a + 1, clip.frames.size() - 1);
    const double w = t - a;
    const PoseFrame& fa = clip.frames[a];
    const PoseFrame& fb = clip.frames[b];
    PoseFrame& f = out.frames[i];
    f.root = (1 - w) * fa.root + w * fb.root;
    for (std::size_t j = 0; j < static_cast<std::size_t>(kJoints); ++j) {
      Eigen::Quaterniond qa(fa.local[j]), qb(fb.local[j]);
      f.local[j] = qa.slerp(w, qb).toRotationMatrix();
    }
  }
  return out;
}

}  // namespace waymark
