// glTF export: reading the .glb back with tinygltf and evaluating its node hierarchy and
// animation at a frame gives the same joint positions as Waymark's forward kinematics.
#include "motion/gltf.h"

#include <gtest/gtest.h>
#include <tiny_gltf.h>

#include <Eigen/Geometry>
#include <cstring>

#include "motion/rotation.h"

namespace waymark {
namespace {

MotionClip wavy_clip(int frames) {
  MotionClip clip;
  clip.skeleton = default_adult_skeleton();
  for (int f = 0; f < frames; ++f) {
    PoseFrame p;
    p.root = Eigen::Vector3d(0.01 * f, 0.9 + 0.02 * std::sin(0.3 * f), -0.02 * f);
    for (int j = 0; j < kJoints; ++j)
      p.local[static_cast<std::size_t>(j)] =
          (Eigen::AngleAxisd(0.4 * std::sin(0.1 * f + j), Eigen::Vector3d::UnitX()) *
           Eigen::AngleAxisd(0.3 * std::cos(0.07 * f * (j + 1)), Eigen::Vector3d::UnitY()) *
           Eigen::AngleAxisd(0.2 * j * 0.1 + 0.05 * f, Eigen::Vector3d::UnitZ()))
              .toRotationMatrix();
    clip.frames.push_back(p);
  }
  return clip;
}

template <typename T>
const T* accessor_data(const tinygltf::Model& m, int accessor) {
  const auto& a = m.accessors[static_cast<std::size_t>(accessor)];
  const auto& v = m.bufferViews[static_cast<std::size_t>(a.bufferView)];
  return reinterpret_cast<const T*>(m.buffers[static_cast<std::size_t>(v.buffer)].data.data() + v.byteOffset +
                                    a.byteOffset);
}

TEST(Gltf, ReadBackHierarchyAndAnimationGiveTheSameJointPositions) {
  const MotionClip clip = wavy_clip(40);
  const std::string glb = write_glb(clip, "wavy");
  EXPECT_EQ(glb, write_glb(clip, "wavy"));  // deterministic
  ASSERT_EQ(glb.compare(0, 4, "glTF"), 0);

  tinygltf::TinyGLTF loader;
  tinygltf::Model m;
  std::string err, warn;
  ASSERT_TRUE(loader.LoadBinaryFromMemory(&m, &err, &warn, reinterpret_cast<const unsigned char*>(glb.data()),
                                          static_cast<unsigned>(glb.size())))
      << err;
  ASSERT_EQ(m.nodes.size(), static_cast<std::size_t>(kJoints));
  ASSERT_EQ(m.skins.size(), 1u);
  EXPECT_EQ(m.skins[0].joints.size(), static_cast<std::size_t>(kJoints));
  ASSERT_EQ(m.animations.size(), 1u);
  const auto& anim = m.animations[0];
  EXPECT_EQ(anim.channels.size(), static_cast<std::size_t>(kJoints + 1));
  std::vector<int> parent(kJoints, -1);
  for (int j = 0; j < kJoints; ++j) {
    EXPECT_EQ(m.nodes[static_cast<std::size_t>(j)].name, kJointNames[static_cast<std::size_t>(j)]);
    for (int c : m.nodes[static_cast<std::size_t>(j)].children) parent[static_cast<std::size_t>(c)] = j;
  }
  for (int j = 0; j < kJoints; ++j)
    EXPECT_EQ(parent[static_cast<std::size_t>(j)], kJointParents[static_cast<std::size_t>(j)]);

  for (const std::size_t f : {std::size_t{0}, std::size_t{17}, std::size_t{39}}) {
    // Evaluate the animation at keyframe f: translation of the root, rotation of each joint.
    std::array<Eigen::Vector3d, kJoints> t{};
    std::array<Eigen::Quaterniond, kJoints> r{};
    for (int j = 0; j < kJoints; ++j) {
      const auto& tr = m.nodes[static_cast<std::size_t>(j)].translation;
      t[static_cast<std::size_t>(j)] = Eigen::Vector3d(tr[0], tr[1], tr[2]);
    }
    for (const auto& ch : anim.channels) {
      const auto& s = anim.samplers[static_cast<std::size_t>(ch.sampler)];
      const float* times = accessor_data<float>(m, s.input);
      EXPECT_NEAR(times[f], f / clip.fps, 1e-6);
      const float* out = accessor_data<float>(m, s.output);
      const auto node = static_cast<std::size_t>(ch.target_node);
      if (ch.target_path == "translation")
        t[node] = Eigen::Vector3d(out[3 * f], out[3 * f + 1], out[3 * f + 2]);
      else
        r[node] = Eigen::Quaterniond(out[4 * f + 3], out[4 * f], out[4 * f + 1], out[4 * f + 2]);
    }
    const GlobalPose want = forward_kinematics(clip.skeleton, clip.frames[f]);
    std::array<Eigen::Isometry3d, kJoints> global;
    for (int j = 0; j < kJoints; ++j) {  // parents precede children
      Eigen::Isometry3d local = Eigen::Isometry3d::Identity();
      local.translate(t[static_cast<std::size_t>(j)]);
      local.rotate(r[static_cast<std::size_t>(j)].normalized());
      const int p = kJointParents[static_cast<std::size_t>(j)];
      global[static_cast<std::size_t>(j)] = p < 0 ? local : global[static_cast<std::size_t>(p)] * local;
      EXPECT_LT((global[static_cast<std::size_t>(j)].translation() - want.position[static_cast<std::size_t>(j)]).norm(),
                1e-5)
          << "joint " << j << " frame " << f;
    }
  }
}

TEST(Gltf, EmptyClipIsAnError) { EXPECT_ANY_THROW(write_glb(MotionClip{}, "empty")); }

}  // namespace
}  // namespace waymark
