// FBX out (issue 16): the written file read back by an independent reader (assimp's FBX
// importer) gives the 22 joints where Waymark's forward kinematics puts them, in metres and in
// centimetres; the same clip gives the same bytes.
#include "motion/fbx.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <assimp/Importer.hpp>
#include <assimp/scene.h>
#include <cmath>
#include <functional>
#include <map>
#include <random>

#include "clips.h"
#include "core/error.h"

namespace waymark {
namespace {

// A channel's value at key k (one key per frame).
aiMatrix4x4 local_at(const aiNode* n, const std::map<std::string, const aiNodeAnim*>& channels, unsigned k) {
  const auto it = channels.find(n->mName.C_Str());
  if (it == channels.end()) return n->mTransformation;
  const aiNodeAnim* c = it->second;
  aiVector3D t, s(1, 1, 1);
  aiQuaternion q;
  aiVector3D ts, tt;
  aiQuaternion tq;
  n->mTransformation.Decompose(ts, tq, tt);
  t = c->mNumPositionKeys > k ? c->mPositionKeys[k].mValue : (c->mNumPositionKeys ? c->mPositionKeys[0].mValue : tt);
  q = c->mNumRotationKeys > k ? c->mRotationKeys[k].mValue : (c->mNumRotationKeys ? c->mRotationKeys[0].mValue : tq);
  return aiMatrix4x4(s, q, t);
}

void expect_reads_back(const MotionClip& clip, LengthUnit units) {
  const std::string bytes = write_fbx(clip, "take", units);
  Assimp::Importer importer;
  const aiScene* s = importer.ReadFileFromMemory(bytes.data(), bytes.size(), 0, "fbx");
  ASSERT_NE(s, nullptr) << importer.GetErrorString();
  ASSERT_EQ(s->mNumAnimations, 1u);
  const aiAnimation* anim = s->mAnimations[0];
  std::map<std::string, const aiNodeAnim*> channels;
  for (unsigned i = 0; i < anim->mNumChannels; ++i) channels[anim->mChannels[i]->mNodeName.C_Str()] = anim->mChannels[i];
  // Every joint is there, with a key per frame at the frame's time.
  for (const char* j : kJointNames) {
    ASSERT_NE(s->mRootNode->FindNode(j), nullptr) << j;
    ASSERT_TRUE(channels.count(j)) << j;
    ASSERT_EQ(channels[j]->mNumRotationKeys, clip.frames.size()) << j;
  }
  const double tps = anim->mTicksPerSecond > 0 ? anim->mTicksPerSecond : 1.0;
  for (unsigned k = 0; k < clip.frames.size(); ++k)
    EXPECT_NEAR(channels["pelvis"]->mRotationKeys[k].mTime / tps, k / clip.fps, 1e-6) << k;
  const double to_m = units == LengthUnit::Metres ? 1.0 : 0.01;
  const std::vector<GlobalPose> want = forward_kinematics(clip);
  double worst = 0;
  for (unsigned k = 0; k < clip.frames.size(); ++k) {
    std::map<std::string, aiMatrix4x4> global;
    std::function<void(const aiNode*, const aiMatrix4x4&)> walk = [&](const aiNode* n, const aiMatrix4x4& parent) {
      const aiMatrix4x4 g = parent * local_at(n, channels, k);
      global[n->mName.C_Str()] = g;
      for (unsigned c = 0; c < n->mNumChildren; ++c) walk(n->mChildren[c], g);
    };
    walk(s->mRootNode, aiMatrix4x4());
    for (int j = 0; j < kJoints; ++j) {
      const aiMatrix4x4& g = global.at(kJointNames[static_cast<std::size_t>(j)]);
      const Eigen::Vector3d got(g.a4 * to_m, g.b4 * to_m, g.c4 * to_m);
      const double d = (got - want[k].position[static_cast<std::size_t>(j)]).norm();
      worst = std::max(worst, d);
      EXPECT_LT(d, 1e-5) << kJointNames[static_cast<std::size_t>(j)] << " frame " << k;
    }
  }
  ::testing::Test::RecordProperty("worst_m", std::to_string(worst));
  // The file says its unit: UnitScaleFactor 1 (cm) or 100 (m).
  float unit = 0;  // assimp keeps it as a float
  ASSERT_TRUE(s->mMetaData && s->mMetaData->Get("UnitScaleFactor", unit));
  EXPECT_FLOAT_EQ(unit, units == LengthUnit::Metres ? 100.0f : 1.0f);
}

TEST(Fbx, AssimpReadsBackTheJointsWhereForwardKinematicsPutsThem) {
  const MotionClip clip = test::turning_walk(45, 5, 0.9);
  expect_reads_back(clip, LengthUnit::Centimetres);
  expect_reads_back(clip, LengthUnit::Metres);
}

TEST(Fbx, TheSameClipGivesTheSameBytesAndBadRequestsAreErrors) {
  const MotionClip clip = test::turning_walk(10, 5, 0.9);
  EXPECT_EQ(write_fbx(clip, "a"), write_fbx(clip, "a"));
  EXPECT_NE(write_fbx(clip, "a"), write_fbx(clip, "a", LengthUnit::Metres));
  EXPECT_EQ(write_fbx(clip, "a").rfind("Kaydara FBX Binary  ", 0), 0u);
  EXPECT_THROW(write_fbx(clip, "a", LengthUnit::Inches), Error);
  MotionClip empty = clip;
  empty.frames.clear();
  EXPECT_THROW(write_fbx(empty, "a"), Error);
}

}  // namespace
}  // namespace waymark
