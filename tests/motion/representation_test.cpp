#include "motion/representation.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include "core/error.h"
#include "motion/bvh.h"
#include "motion/dataset.h"
#include "motion/metrics.h"
#include "motion/rotation.h"
#include "test_util.h"

namespace waymark {
namespace {

// A standing T-pose skeleton (SMPL-X-like proportions) facing +z, left side at +x.
MotionClip t_pose_clip(int frames, const Eigen::Vector3d& step, double yaw_deg) {
  MotionClip c;
  c.skeleton = default_adult_skeleton();
  c.fps = 30;
  for (int f = 0; f < frames; ++f) {
    PoseFrame p;
    for (auto& r : p.local) r.setIdentity();
    p.local[kPelvis] = yaw_matrix(yaw_deg);
    p.local[kLeftKnee] = euler_to_matrix("ZXY", {0, 20.0 * std::sin(0.3 * f), 0});
    p.root = Eigen::Vector3d(0, 0.93, 0) + f * step;
    c.frames.push_back(p);
  }
  return c;
}

TEST(Representation, RootFacesAwayFromTheBackAndFollowsYaw) {
  GlobalPose g = forward_kinematics(t_pose_clip(1, Eigen::Vector3d::Zero(), 0)).front();
  Root r = root_of(g);
  EXPECT_NEAR((r.facing - Eigen::Vector2d(0, 1)).norm(), 0, 1e-12);
  EXPECT_NEAR(r.position.x(), 0, 1e-12);
  GlobalPose h = forward_kinematics(t_pose_clip(1, Eigen::Vector3d::Zero(), 90)).front();
  EXPECT_NEAR(root_of(h).facing_deg(), 90, 1e-9);
}

TEST(Representation, RelativeRootsOnAHandComputedCase) {
  Root ref, r;
  ref.position = {1, 1};
  ref.facing = {1, 0};  // facing +x: its right-hand axis (+x of the root frame) is -z
  r.position = {2, 0};
  r.facing = {0, 1};
  Eigen::Vector4d v = relative_root(ref, r);
  // d = (1, -1): along the root's x axis (0, -1) -> 1, along its facing (1, 0) -> 1.
  EXPECT_NEAR((v - Eigen::Vector4d(1, 1, -1, 0)).norm(), 0, 1e-12);
  Eigen::Vector3d p(3, 0.5, -2);
  EXPECT_NEAR((from_root_frame(ref, to_root_frame(ref, p)) - p).norm(), 0, 1e-12);
}

TEST(Representation, PoseAndWindowAreInvariantToWhereAndWhichWayTheMotionHappens) {
  MotionClip a = t_pose_clip(70, Eigen::Vector3d(0, 0, 0.04), 0);
  MotionClip b = t_pose_clip(70, Eigen::Vector3d(0.04, 0, 0), 90);  // the same walk turned 90°
  for (auto& f : b.frames) f.root += Eigen::Vector3d(5, 0, -3);
  auto pa = forward_kinematics(a), pb = forward_kinematics(b);
  auto ra = roots_of(pa), rb = roots_of(pb);
  std::vector<ActionWeights> act(70, ActionWeights{0, 1, 0, 0, 0});
  for (std::size_t t : {0u, 10u, 35u, 69u}) {
    Vec va = pose_vector(pa, ra, t, 30), vb = pose_vector(pb, rb, t, 30);
    EXPECT_EQ(va.size(), kPoseDim);
    EXPECT_LT((va - vb).norm(), 1e-9) << t;
    Vec wa = trajectory_window(ra, act, t), wb = trajectory_window(rb, act, t);
    EXPECT_EQ(wa.size(), kWindowDim);
    EXPECT_LT((wa - wb).norm(), 1e-9) << t;
    EXPECT_LT((fd_feature(pa, ra, t) - fd_feature(pb, rb, t)).norm(), 1e-9);
  }
  Vec va = pose_vector(pa, ra, 10, 30);
  // The pelvis moves 4 cm per frame forward: its velocity is 1.2 m/s along +z of the root.
  EXPECT_NEAR(va[9], 0.0, 1e-9);
  EXPECT_NEAR(va[11], 1.2, 1e-9);
  // Window: the sample 30 frames ahead is 1.2 m in front; the sample at t itself is 0.
  Vec w = trajectory_window(ra, act, 35);
  EXPECT_NEAR(w[9 * 12 + 1], 1.2, 1e-9);
  EXPECT_NEAR(w[9 * 6 + 1], 0.0, 1e-12);
  // Clamped at the start: all past samples of frame 0 are frame 0.
  EXPECT_NEAR(trajectory_window(ra, act, 0).segment<4>(0).norm(), 1.0, 1e-12);
}

// smooth_roots: a straight walk at constant speed stays where it is away from its ends, a
// sideways sway of a stride's period (0.8 s) is mostly taken out, facings stay unit vectors.
TEST(Representation, SmoothRootsTakesOutTheSwayAndKeepsAStraightWalk) {
  std::vector<Root> roots(121);
  for (std::size_t t = 0; t < roots.size(); ++t) {
    roots[t].position = {0.03 * std::sin(2 * M_PI * static_cast<double>(t) / 24.0), 0.04 * static_cast<double>(t)};
    const double yaw = 0.2 * std::sin(2 * M_PI * static_cast<double>(t) / 24.0);
    roots[t].facing = {std::sin(yaw), std::cos(yaw)};
  }
  std::vector<Root> s = roots;
  smooth_roots(s, 8.0);
  double sway = 0, along = 0, yaw = 0;
  for (std::size_t t = 30; t + 30 < s.size(); ++t) {
    sway = std::max(sway, std::abs(s[t].position.x()));
    along = std::max(along, std::abs(s[t].position.y() - roots[t].position.y()));
    yaw = std::max(yaw, std::abs(std::atan2(s[t].facing.x(), s[t].facing.y())));
    EXPECT_NEAR(s[t].facing.norm(), 1.0, 1e-9);
  }
  EXPECT_LT(sway, 0.25 * 0.03);
  EXPECT_LT(along, 1e-6);
  EXPECT_LT(yaw, 0.25 * 0.2);
  std::vector<Root> same = roots;
  smooth_roots(same, 0.0);
  EXPECT_EQ(same[17].position, roots[17].position);
}

TEST(Representation, ContactsNeedNearnessAndStillness) {
  MotionClip c = t_pose_clip(3, Eigen::Vector3d(0, 0, 0.0), 0);
  auto p = forward_kinematics(c);
  auto floor_only = [](const Eigen::Vector3d& q) { return q.y(); };
  auto k = contacts_at(p, 1, 30, floor_only);
  EXPECT_EQ(k[4], 1.0);  // right ankle: 0.06 m above the floor and still
  EXPECT_EQ(k[3], 0.0);  // left ankle: as near, but its knee swings (about 1.2 m/s)
  EXPECT_EQ(k[0], 0.0);  // pelvis 0.93 m up
  MotionClip moving = t_pose_clip(3, Eigen::Vector3d(0, 0, 0.05), 0);  // 1.5 m/s
  auto pm = forward_kinematics(moving);
  EXPECT_EQ(contacts_at(pm, 1, 30, floor_only)[4], 0.0);
  Vec s = state_vector(trajectory_window(roots_of(p), std::vector<ActionWeights>(3), 1), k);
  EXPECT_EQ(s.size(), kStateDim);
  EXPECT_EQ(s[kWindowDim + 4], 1.0);
  Root r0;
  EXPECT_EQ(milestone_point(r0, r0, r0, r0, s).size(), kMilestoneDim);
}

TEST(Representation, LabelNamesMapToTheFiveActions) {
  EXPECT_EQ(action_of_label("Idle"), kIdle);
  EXPECT_EQ(action_of_label("walk"), kWalk);
  EXPECT_EQ(action_of_label("Liedown"), kLie);
  EXPECT_EQ(action_of_label("Lie Down"), kLie);
  EXPECT_EQ(action_of_label("Dance"), -1);
}

TEST(Dataset, SampTakesReadWithLabelsRangesObjectsAndGoals) {
  if (!test::have_shared()) GTEST_SKIP() << "../shared/data is absent";
  DatasetRead d = read_dataset(test::shared_dir() / "data/samp");
  EXPECT_EQ(d.takes.size(), 76u);
  EXPECT_TRUE(d.skipped.empty());
  std::size_t proxies = 0, sitting = 0;
  double slide_sum = 0;
  std::size_t slide_n = 0;
  for (const Take& t : d.takes) {
    ASSERT_TRUE(t.object.has_value()) << t.name;
    EXPECT_TRUE(std::filesystem::exists(t.object->mesh)) << t.name;
    proxies += t.object->proxy;
    ASSERT_TRUE(t.goal.has_value()) << t.name;
    ASSERT_FALSE(t.valid.empty());
    EXPECT_EQ(t.actions.size(), t.clip.frames.size());
    for (const auto& w : t.actions) {
      double s = w[0] + w[1] + w[2] + w[3] + w[4];
      ASSERT_NEAR(s, 1.0, 1e-6) << t.name;
    }
    // The pelvis at the goal frame is low (seated or lying), and the interaction weight high.
    auto poses = forward_kinematics(t.clip);
    ASSERT_GE(t.goal_frame, 0);
    const auto& w = t.actions[static_cast<std::size_t>(t.goal_frame)];
    EXPECT_GT(w[kSit] + w[kLie], 0.5) << t.name;
    sitting += w[kSit] > 0.5;
    std::size_t n = 0;
    slide_sum += foot_sliding_cm(poses, t.clip.fps, &n) * static_cast<double>(n);
    slide_n += n;
  }
  EXPECT_EQ(proxies, 17u);  // armchair (8) and highstool (9) takes have only proxies
  EXPECT_EQ(sitting, 63u);
  // Real mocap slides little: well under the 0.5 cm/frame the paper reports for generation.
  const double slide = slide_sum / static_cast<double>(slide_n);
  std::printf("  SAMP foot sliding %.3f cm/frame over %zu frames\n", slide, slide_n);
  EXPECT_GT(slide, 0.05);
  EXPECT_LT(slide, 0.4);
}

TEST(Dataset, SidecarErrorsNameFileAndKey) {
  test::TempDir dir;
  MotionClip c = t_pose_clip(10, Eigen::Vector3d(0, 0, 0.01), 0);
  test::write_text(dir / "a.bvh", write_bvh(c, LengthUnit::Metres));
  test::write_text(dir / "a.json", R"({"fps": 30, "frames": 10, "valid_ranges": [[0, 10]]})");
  try {
    read_take(dir / "a.bvh");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("a.json: valid_ranges[0]"), std::string::npos) << e.what();
  }
  test::write_text(dir / "a.json", R"({"fps": 30, "frames": 12})");
  EXPECT_THROW(read_take(dir / "a.bvh"), Error);
  test::write_text(dir / "a.json", R"({"fps": 30, "labels": {"names": ["Walk"], "values": [[1, 1]]}})");
  EXPECT_THROW(read_take(dir / "a.bvh"), Error);
  test::write_text(dir / "a.json", R"({"fps": 30, "notes": "unknown keys are fine",
      "labels": {"names": ["Walk", "Dance"], "values": [[1,1,1,1,1,1,1,1,1,1], [0,0,0,0,0,0,0,0,0,0]]}})");
  Take t = read_take(dir / "a.bvh");
  EXPECT_EQ(t.actions[3][kWalk], 1.0);
  ASSERT_EQ(t.ignored_labels.size(), 1u);
  EXPECT_EQ(t.ignored_labels[0], "Dance");
  std::filesystem::remove(dir / "a.json");
  EXPECT_THROW(read_take(dir / "a.bvh"), Error);
}

TEST(Dataset, TakesAtOtherRatesAreResampledTo30Fps) {
  test::TempDir dir;
  MotionClip c = t_pose_clip(121, Eigen::Vector3d(0, 0, 0.01), 0);
  c.fps = 60;
  test::write_text(dir / "b.bvh", write_bvh(c, LengthUnit::Metres));
  std::string vals;
  for (int i = 0; i < 121; ++i) vals += (i ? "," : "") + std::string(i < 60 ? "1" : "0");
  test::write_text(
      dir / "b.json", R"({"fps": 60, "valid_ranges": [[1, 121]], "goal_frame": 60,
      "labels": {"names": ["Walk", "Sit"], "values": [[)" +
                          vals + "], [" +
                          [&] {
                            std::string s;
                            for (int i = 0; i < 121; ++i) s += (i ? "," : "") + std::string(i < 60 ? "0" : "1");
                            return s;
                          }() +
                          "]]}}");
  Take t = read_take(dir / "b.bvh");
  EXPECT_EQ(t.clip.fps, 30.0);
  EXPECT_EQ(t.clip.frames.size(), 61u);
  EXPECT_EQ(t.goal_frame, 30);
  ASSERT_EQ(t.valid.size(), 1u);
  EXPECT_EQ(t.valid[0], std::make_pair(0, 61));
  EXPECT_NEAR(t.clip.frames[10].root.z(), 0.2, 1e-9);  // 10 frames at 30 fps = 20 at 60
  EXPECT_EQ(t.actions[10][kWalk], 1.0);
  EXPECT_EQ(t.actions[40][kSit], 1.0);
}

}  // namespace
}  // namespace waymark
