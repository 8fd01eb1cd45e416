#include "motion/tree_motion.h"

namespace waymark {

TreeMotion tree_motion(const MotionClip& clip, const std::array<int, kJoints>& order) {
  TreeMotion m;
  m.fps = clip.fps;
  std::array<int, kJoints> index{};  // joint → its place in the tree
  for (int i = 0; i < kJoints; ++i) index[static_cast<std::size_t>(order[static_cast<std::size_t>(i)])] = i;
  std::array<bool, kJoints> leaf{};
  leaf.fill(true);
  for (int j = 0; j < kJoints; ++j)
    if (kJointParents[static_cast<std::size_t>(j)] >= 0) leaf[static_cast<std::size_t>(kJointParents[static_cast<std::size_t>(j)])] = false;
  for (int j : order) {
    const auto ju = static_cast<std::size_t>(j);
    const int p = kJointParents[ju];
    m.names.push_back(kJointNames[ju]);
    m.parents.push_back(p < 0 ? -1 : index[static_cast<std::size_t>(p)]);
    m.offsets.push_back(p < 0 ? Eigen::Vector3d::Zero() : clip.skeleton.offsets[ju]);
    Eigen::Vector3d end = Eigen::Vector3d::Zero();
    if (leaf[ju]) {
      const Eigen::Vector3d& d = clip.skeleton.offsets[ju];
      end = j == kHead ? Eigen::Vector3d(0, 0.1, 0) : d.norm() > 1e-9 ? Eigen::Vector3d(0.1 * d.normalized()) : Eigen::Vector3d(0, 0.1, 0);
    }
    m.end_sites.push_back(end);
  }
  for (const PoseFrame& f : clip.frames) {
    m.root.push_back(f.root);
    std::vector<Eigen::Matrix3d> l;
    l.reserve(kJoints);
    for (int j : order) l.push_back(f.local[static_cast<std::size_t>(j)]);
    m.local.push_back(std::move(l));
  }
  return m;
}

std::vector<Eigen::Vector3d> rest_positions(const TreeMotion& m) {
  std::vector<Eigen::Vector3d> p(m.joints(), Eigen::Vector3d::Zero());
  for (std::size_t j = 0; j < m.joints(); ++j)
    if (m.parents[j] >= 0) p[j] = p[static_cast<std::size_t>(m.parents[j])] + m.offsets[j];
  return p;
}

}  // namespace waymark
