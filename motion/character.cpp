#include "motion/character.h"

#include <Eigen/Geometry>
#include <cmath>

#include "core/error.h"

namespace waymark {

namespace {

// The joint of the 22 each joint's bone points to (its rotation is aligned along it), or -1
// where the bone of the joint before is used (head, feet, wrists) or none (the pelvis).
constexpr std::array<int, kJoints> kBoneChild = {
    -1,           kLeftKnee,     kRightKnee,  kSpine2,     kLeftAnkle,    kRightAnkle,    kSpine3,    kLeftFoot,
    kRightFoot,   kNeck,         -1,          -1,          kHead,         kLeftShoulder,  kRightShoulder, -1,
    kLeftElbow,   kRightElbow,   kLeftWrist,  kRightWrist, -1,            -1};

double leg_length(const std::array<Eigen::Vector3d, kJoints>& p) {
  return (p[kLeftKnee] - p[kLeftHip]).norm() + (p[kLeftAnkle] - p[kLeftKnee]).norm();
}

}  // namespace

Character read_character(const std::filesystem::path& path, const BvhImportOptions& options) {
  Character c;
  c.source = path.string();
  c.file = read_bvh_file(path);
  if (c.file.frames.empty()) c.file.frames.push_back(std::vector<double>(static_cast<std::size_t>(c.file.channel_count), 0.0));
  const BvhImport im = bvh_to_clip(c.file, c.source, options);  // the mapping, units and axes
  c.mapping = im.mapping;
  c.unit_scale = im.unit_scale;
  c.file.frames.clear();
  return c;
}

TreeMotion retarget(const MotionClip& clip, const Character& ch, double floor) {
  if (clip.frames.empty()) throw Error(ch.source + ": no motion to retarget onto the character");
  const BvhFile& f = ch.file;
  const std::size_t nj = f.joints.size();
  const Eigen::Matrix3d& C = ch.mapping.to_waymark;
  TreeMotion m;
  m.fps = clip.fps;
  for (const BvhJoint& j : f.joints) {
    m.names.push_back(j.name);
    m.parents.push_back(j.parent);
    m.offsets.push_back(j.parent < 0 ? Eigen::Vector3d::Zero() : Eigen::Vector3d(C * j.offset * ch.unit_scale));
    m.end_sites.push_back(j.has_end_site ? Eigen::Vector3d(C * j.end_site * ch.unit_scale) : Eigen::Vector3d::Zero());
  }
  // A leaf without an End Site in the file gets none written either: BVH wants one per leaf.
  for (std::size_t j = 0; j < nj; ++j)
    if (m.end_sites[j].isZero()) {
      bool leaf = true;
      for (std::size_t k = 0; k < nj; ++k) leaf = leaf && m.parents[k] != static_cast<int>(j);
      if (leaf) m.end_sites[j] = m.offsets[j].norm() > 1e-9 ? Eigen::Vector3d(0.05 * m.offsets[j].normalized()) : Eigen::Vector3d(0, 0.05, 0);
    }
  const std::vector<Eigen::Vector3d> rest = rest_positions(m);

  // The 22's rest positions on both skeletons (a virtual joint on its bone).
  std::array<Eigen::Vector3d, kJoints> src{}, dst{};
  {
    PoseFrame r;
    for (auto& l : r.local) l.setIdentity();
    const GlobalPose g = forward_kinematics(clip.skeleton, r);
    for (int k = 0; k < kJoints; ++k) src[static_cast<std::size_t>(k)] = g.position[static_cast<std::size_t>(k)];
  }
  for (int k = 0; k < kJoints; ++k) {
    const auto ku = static_cast<std::size_t>(k);
    if (!ch.mapping.is_virtual(k)) {
      dst[ku] = rest[static_cast<std::size_t>(ch.mapping.joint[ku])];
    } else {
      const auto e = static_cast<std::size_t>(ch.mapping.bone_end[ku]);
      dst[ku] = rest[static_cast<std::size_t>(f.joints[e].parent)] + ch.mapping.fraction[ku] * m.offsets[e];
    }
  }
  // Per joint, the rest correction: the rotation taking the character's bone onto the source's.
  std::array<Eigen::Matrix3d, kJoints> align{};
  for (int k = 0; k < kJoints; ++k) {
    const auto ku = static_cast<std::size_t>(k);
    const int b = kBoneChild[ku];
    if (b < 0) {
      const int p = kJointParents[ku];
      align[ku] = p < 0 ? Eigen::Matrix3d::Identity() : align[static_cast<std::size_t>(p)];
      continue;
    }
    const Eigen::Vector3d ds = src[static_cast<std::size_t>(b)] - src[ku], dc = dst[static_cast<std::size_t>(b)] - dst[ku];
    align[ku] = ds.norm() < 1e-9 || dc.norm() < 1e-9 ? Eigen::Matrix3d::Identity()
                                                     : Eigen::Quaterniond::FromTwoVectors(dc, ds).toRotationMatrix();
  }
  const double scale = leg_length(dst) / std::max(leg_length(src), 1e-9);
  // Which of the 22 each file joint is (-1: held at rest).
  std::vector<int> part(nj, -1);
  for (int k = 0; k < kJoints; ++k)
    if (!ch.mapping.is_virtual(k)) part[static_cast<std::size_t>(ch.mapping.joint[static_cast<std::size_t>(k)])] = k;
  const int pelvis = ch.mapping.joint[kPelvis];
  int root = 0;
  for (std::size_t j = 0; j < nj; ++j)
    if (f.joints[j].parent < 0) root = static_cast<int>(j);
  const Eigen::Vector3d root_to_pelvis = rest[static_cast<std::size_t>(pelvis)] - rest[static_cast<std::size_t>(root)];

  const std::vector<GlobalPose> g = forward_kinematics(clip);
  std::vector<Eigen::Matrix3d> glob(nj);
  for (std::size_t fr = 0; fr < g.size(); ++fr) {
    std::vector<Eigen::Matrix3d> local(nj);
    for (std::size_t j = 0; j < nj; ++j) {
      const int p = f.joints[j].parent;
      const Eigen::Matrix3d parent = p < 0 ? Eigen::Matrix3d::Identity() : glob[static_cast<std::size_t>(p)];
      if (part[j] >= 0) {
        const auto k = static_cast<std::size_t>(part[j]);
        glob[j] = g[fr].rotation[k] * align[k];
        local[j] = parent.transpose() * glob[j];
      } else {
        glob[j] = parent;
        local[j].setIdentity();
      }
    }
    const Eigen::Vector3d& p = g[fr].position[kPelvis];
    const Eigen::Vector3d target(p.x(), floor + scale * (p.y() - floor), p.z());
    // Extra roots above the pelvis stay at rest: the root sits where it puts the pelvis there.
    m.root.push_back(target - root_to_pelvis);
    m.local.push_back(std::move(local));
  }
  return m;
}

std::string write_character_bvh(const TreeMotion& motion, const Character& character) {
  return write_bvh(motion, 1.0 / character.unit_scale, character.mapping.to_waymark.transpose());
}

}  // namespace waymark
