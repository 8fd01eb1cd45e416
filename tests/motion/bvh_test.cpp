#include "motion/bvh.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <random>

#include "core/error.h"
#include "motion/rotation.h"
#include "clips.h"
#include "test_util.h"

namespace waymark {
namespace {

TEST(Rotation, EulerOrdersComposeIntrinsically) {
  Eigen::Matrix3d r = euler_to_matrix("ZXY", {30, 40, 50});
  Eigen::Matrix3d want = (Eigen::AngleAxisd(30 * M_PI / 180, Eigen::Vector3d::UnitZ()) *
                          Eigen::AngleAxisd(40 * M_PI / 180, Eigen::Vector3d::UnitX()) *
                          Eigen::AngleAxisd(50 * M_PI / 180, Eigen::Vector3d::UnitY()))
                             .toRotationMatrix();
  EXPECT_LT((r - want).norm(), 1e-12);
  EXPECT_LT((euler_to_matrix("ZXY", matrix_to_euler_zxy(r)) - r).norm(), 1e-12);
  // At the pole (x = 90°) the decomposition still reproduces the matrix.
  Eigen::Matrix3d pole = euler_to_matrix("ZXY", {20, 90, 35});
  EXPECT_LT((euler_to_matrix("ZXY", matrix_to_euler_zxy(pole)) - pole).norm(), 1e-9);
  EXPECT_THROW(euler_to_matrix("ZQY", {0, 0, 0}), Error);
}

TEST(Rotation, SixDRoundTripsAndProjectsToARotation) {
  std::mt19937 rng(1);
  std::normal_distribution<double> n;
  for (int i = 0; i < 100; ++i) {
    Eigen::Matrix3d r = Eigen::Quaterniond(n(rng), n(rng), n(rng), n(rng)).normalized().toRotationMatrix();
    Eigen::Matrix<double, 6, 1> v = rotation_to_6d(r);
    EXPECT_LT((v.head<3>() - r * Eigen::Vector3d::UnitZ()).norm(), 1e-12);
    EXPECT_LT((rotation_from_6d(v) - r).norm(), 1e-12);
    Eigen::Matrix3d p = rotation_from_6d(v + 0.05 * Eigen::Matrix<double, 6, 1>::Random());
    EXPECT_LT((p.transpose() * p - Eigen::Matrix3d::Identity()).norm(), 1e-12);
    EXPECT_NEAR(p.determinant(), 1.0, 1e-12);
  }
}

// A CMU-style file: Hips, LowerBack, Spine, Spine1, Neck, Neck1 (extra), Head, shoulders...
// in centimetres with XYZ rotation channels.
std::string cmu_bvh(int frames, bool drop_left_hand = false) {
  std::ostringstream s;
  s << "HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Xrotation Yrotation "
       "Zrotation\n";
  auto leg = [&](const char* side, double x) {
    s << " JOINT " << side << "UpLeg\n {\n  OFFSET " << x << " -8 0\n  CHANNELS 3 Xrotation Yrotation Zrotation\n"
      << "  JOINT " << side << "Leg\n  {\n   OFFSET 0 -42 0\n   CHANNELS 3 Xrotation Yrotation Zrotation\n"
      << "   JOINT " << side << "Foot\n   {\n    OFFSET 0 -40 0\n    CHANNELS 3 Xrotation Yrotation Zrotation\n"
      << "    JOINT " << side << "ToeBase\n    {\n     OFFSET 0 -5 12\n     CHANNELS 3 Xrotation Yrotation Zrotation\n"
      << "     End Site\n     {\n      OFFSET 0 0 4\n     }\n    }\n   }\n  }\n }\n";
  };
  leg("Left", 9);
  leg("Right", -9);
  s << " JOINT LowerBack\n {\n  OFFSET 0 10 0\n  CHANNELS 3 Xrotation Yrotation Zrotation\n"
    << "  JOINT Spine\n  {\n   OFFSET 0 12 0\n   CHANNELS 3 Xrotation Yrotation Zrotation\n"
    << "   JOINT Spine1\n   {\n    OFFSET 0 12 0\n    CHANNELS 3 Xrotation Yrotation Zrotation\n"
    << "    JOINT Neck\n    {\n     OFFSET 0 14 0\n     CHANNELS 3 Xrotation Yrotation Zrotation\n"
    << "     JOINT Neck1\n     {\n      OFFSET 0 4 0\n      CHANNELS 3 Xrotation Yrotation Zrotation\n"
    << "      JOINT Head\n      {\n       OFFSET 0 6 0\n       CHANNELS 3 Xrotation Yrotation Zrotation\n"
    << "       End Site\n       {\n        OFFSET 0 10 0\n       }\n      }\n     }\n    }\n";
  auto arm = [&](const char* side, double x) {
    s << "    JOINT " << side << "Shoulder\n    {\n     OFFSET " << x
      << " 10 0\n     CHANNELS 3 Xrotation Yrotation Zrotation\n"
      << "     JOINT " << side << "Arm\n     {\n      OFFSET " << 2 * x
      << " 0 0\n      CHANNELS 3 Xrotation Yrotation Zrotation\n"
      << "      JOINT " << side << "ForeArm\n      {\n       OFFSET " << 3 * x
      << " 0 0\n       CHANNELS 3 Xrotation Yrotation Zrotation\n";
    if (!(drop_left_hand && x > 0))
      s << "       JOINT " << side << "Hand\n       {\n        OFFSET " << 3 * x
        << " 0 0\n        CHANNELS 3 Xrotation Yrotation Zrotation\n"
        << "        End Site\n        {\n         OFFSET " << x << " 0 0\n        }\n       }\n";
    else
      s << "       End Site\n       {\n        OFFSET " << x << " 0 0\n       }\n";
    s << "      }\n     }\n    }\n";
  };
  arm("Left", 5);
  arm("Right", -5);
  s << "   }\n  }\n }\n}\nMOTION\nFrames: " << frames << "\nFrame Time: 0.0083333\n";
  const int channels = 6 + 3 * (drop_left_hand ? 21 : 22);  // the root has 6
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> a(-40, 40);
  for (int f = 0; f < frames; ++f) {
    s << f * 1.0 << " 90 " << f * 2.0;
    for (int c = 3; c < channels; ++c) s << " " << a(rng);
    s << "\n";
  }
  return s.str();
}

TEST(Bvh, CmuNamesMapAndExtraJointsAreDroppedAndUnitsDetected) {
  BvhFile f = parse_bvh_text(cmu_bvh(5), "cmu.bvh");
  EXPECT_EQ(f.joints.size(), 23u);
  EXPECT_EQ(f.frames.size(), 5u);
  BvhImport im = bvh_to_clip(f, "cmu.bvh");
  EXPECT_EQ(im.naming, "names (cmu)");
  EXPECT_DOUBLE_EQ(im.unit_scale, 0.01);
  ASSERT_EQ(im.dropped.size(), 1u);
  EXPECT_EQ(im.dropped[0], "Neck1");
  EXPECT_NEAR(im.clip.fps, 120.0, 0.01);
  // Rest pose: the head (through Neck1) sits 10 cm above the neck.
  EXPECT_NEAR(im.clip.skeleton.offsets[kHead].y(), 0.10, 1e-12);
  // Global positions of mapped joints equal a direct FK of the file (written here from the
  // BVH definition: XYZ channels, cm) for joints whose chains have no dropped joint.
  std::vector<GlobalPose> g = forward_kinematics(im.clip);
  EXPECT_NEAR(g[0].position[kPelvis].y(), 0.90, 1e-12);
  EXPECT_NEAR(g[4].position[kPelvis].z(), 0.08, 1e-12);
  for (std::size_t frame : {0u, 3u}) {
    std::vector<Eigen::Matrix3d> R(f.joints.size());
    std::vector<Eigen::Vector3d> P(f.joints.size());
    const auto& row = f.frames[frame];
    for (std::size_t b = 0; b < f.joints.size(); ++b) {
      const BvhJoint& j = f.joints[b];
      const int c = j.first_channel + (j.parent < 0 ? 3 : 0);
      const Eigen::Matrix3d r = euler_to_matrix("XYZ", {row[c], row[c + 1], row[c + 2]});
      const Eigen::Vector3d t = j.parent < 0 ? Eigen::Vector3d(row[0], row[1], row[2]) : j.offset;
      R[b] = j.parent < 0 ? r : Eigen::Matrix3d(R[static_cast<std::size_t>(j.parent)] * r);
      P[b] = j.parent < 0
                 ? t
                 : Eigen::Vector3d(P[static_cast<std::size_t>(j.parent)] + R[static_cast<std::size_t>(j.parent)] * t);
    }
    auto file_joint = [&](const std::string& name) {
      for (std::size_t b = 0; b < f.joints.size(); ++b)
        if (f.joints[b].name == name) return b;
      return f.joints.size();
    };
    for (const auto& [ours, theirs] : {std::pair<int, std::string>{kLeftWrist, "LeftHand"},
                                       {kRightFoot, "RightToeBase"},
                                       {kRightElbow, "RightForeArm"}})
      EXPECT_LT((g[frame].position[static_cast<std::size_t>(ours)] - 0.01 * P[file_joint(theirs)]).norm(), 1e-9)
          << theirs;
  }
}

TEST(Bvh, MissingJointsAreNamed) {
  try {
    read_bvh_file("/nonexistent.bvh");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent.bvh"), std::string::npos);
  }
  BvhFile f = parse_bvh_text(cmu_bvh(2, true), "nohand.bvh");
  try {
    bvh_to_clip(f, "nohand.bvh");
    FAIL();
  } catch (const Error& e) {
    std::string m = e.what();
    EXPECT_NE(m.find("nohand.bvh"), std::string::npos) << m;
    EXPECT_NE(m.find("missing: left_wrist"), std::string::npos) << m;
  }
}

TEST(Bvh, SyntaxErrorsAndTruncationGiveTheLine) {
  std::string good = cmu_bvh(3);
  auto error_of = [](const std::string& text) {
    try {
      parse_bvh_text(text, "x.bvh");
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  std::string truncated = good.substr(0, good.size() - 40);
  std::string e = error_of(truncated);
  EXPECT_NE(e.find("x.bvh:"), std::string::npos) << e;
  EXPECT_NE(e.find("truncated"), std::string::npos) << e;
  std::string bad = good;
  bad.replace(bad.find("Xrotation"), 9, "Wrotation");
  e = error_of(bad);
  EXPECT_NE(e.find("x.bvh:5: unknown channel 'Wrotation'"), std::string::npos) << e;
  std::string nan = good;
  nan.replace(nan.rfind("\n", nan.size() - 2) + 1, 1, "nan");
  EXPECT_NE(error_of(nan).find("expected a number"), std::string::npos);
  EXPECT_NE(error_of("HIERARCHY\nROOT\n").find("x.bvh:2"), std::string::npos);
  EXPECT_NE(error_of(good + " 1.0").find("more values"), std::string::npos);
}

void expect_round_trip(const MotionClip& clip, LengthUnit units, double tol) {
  std::string text = write_bvh(clip, units);
  BvhImport back = bvh_to_clip(parse_bvh_text(text, "roundtrip.bvh"), "roundtrip.bvh");
  EXPECT_EQ(back.naming, "names (smplx)");
  EXPECT_TRUE(back.dropped.empty());
  ASSERT_EQ(back.clip.frames.size(), clip.frames.size());
  EXPECT_EQ(back.clip.fps, clip.fps);
  std::vector<GlobalPose> a = forward_kinematics(clip), b = forward_kinematics(back.clip);
  double worst = 0;
  for (std::size_t f = 0; f < a.size(); ++f)
    for (int j = 0; j < kJoints; ++j) worst = std::max(worst, (a[f].position[j] - b[f].position[j]).norm());
  EXPECT_LT(worst, tol);
}

TEST(Bvh, WriterRoundTripsACmuClipInMetresAndCentimetres) {
  BvhImport im = bvh_to_clip(parse_bvh_text(cmu_bvh(20), "cmu.bvh"), "cmu.bvh");
  expect_round_trip(im.clip, LengthUnit::Metres, 1e-5);
  expect_round_trip(im.clip, LengthUnit::Centimetres, 1e-5);
  std::string text = write_bvh(im.clip, LengthUnit::Centimetres);
  EXPECT_NE(text.find("CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation"), std::string::npos);
  EXPECT_NE(text.find("End Site"), std::string::npos);
}

TEST(Bvh, SampTakesRoundTripWithin10Micrometres) {
  if (!test::have_shared()) GTEST_SKIP() << "../shared/data is absent";
  const auto dir = test::shared_dir() / "data/samp/motions";
  std::vector<std::filesystem::path> files;
  for (const auto& e : std::filesystem::directory_iterator(dir))
    if (e.path().extension() == ".bvh") files.push_back(e.path());
  std::sort(files.begin(), files.end());
  ASSERT_GE(files.size(), 70u);
  for (std::size_t i = 0; i < files.size(); i += test::take_stride()) {
    const auto& p = files[i];
    SCOPED_TRACE(p.filename().string());
    BvhImport im = read_bvh(p);
    EXPECT_EQ(im.naming, "names (smplx)");
    EXPECT_EQ(im.unit_scale, 1.0);
    EXPECT_EQ(im.clip.fps, 30.0);
    expect_round_trip(im.clip, LengthUnit::Centimetres, 1e-5);
  }
}

TEST(Skeleton, ResamplingKeepsTimeAndInterpolates) {
  BvhImport im = bvh_to_clip(parse_bvh_text(cmu_bvh(121), "cmu.bvh"), "cmu.bvh");
  MotionClip r = resample(im.clip, 30.0);
  EXPECT_EQ(r.frames.size(), 31u);  // 121 frames at 120 fps (0.0083333 snaps to 120) last 1 s
  EXPECT_EQ(r.fps, 30.0);
  const double ratio = im.clip.fps / 30.0;
  EXPECT_NEAR(r.frames[10].root.z(), im.clip.frames[0].root.z() + 0.02 * 10 * ratio, 1e-9);
}

// Joints of a clip whose rotations disagree with its positions, as a network's θ can: the
// positions of a walking clip, each joint's world rotation turned away by `deg` about a
// random axis (the leaves' too).
std::vector<GlobalPose> disagreeing(const std::vector<GlobalPose>& truth, double deg, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  std::vector<GlobalPose> out = truth;
  for (GlobalPose& g : out)
    for (auto& R : g.rotation)
      R = Eigen::AngleAxisd(deg * M_PI / 180, Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized()).toRotationMatrix() * R;
  return out;
}

double worst_joint_error(const std::vector<GlobalPose>& a, const std::vector<GlobalPose>& b) {
  double e = 0;
  for (std::size_t f = 0; f < a.size(); ++f)
    for (int j = 0; j < kJoints; ++j)
      e = std::max(e, (a[f].position[static_cast<std::size_t>(j)] - b[f].position[static_cast<std::size_t>(j)]).norm());
  return e;
}

TEST(Skeleton, ClipFromConsistentJointsComesBackExactlyFittedOrNot) {
  const MotionClip walk = test::turning_walk(40, 3, 0.4);
  const std::vector<GlobalPose> joints = forward_kinematics(walk);
  for (RotationFit fit : {RotationFit::None, RotationFit::Legs, RotationFit::All}) {
    const MotionClip c = clip_from_joints(joints, 30.0, fit);
    ASSERT_EQ(c.frames.size(), joints.size());
    EXPECT_EQ(c.fps, 30.0);
    for (int j = 1; j < kJoints; ++j)
      EXPECT_LT((c.skeleton.offsets[static_cast<std::size_t>(j)] - walk.skeleton.offsets[static_cast<std::size_t>(j)]).norm(), 1e-9);
    const std::vector<GlobalPose> back = forward_kinematics(c);
    EXPECT_LT(worst_joint_error(back, joints), 1e-9) << "fit " << static_cast<int>(fit);
    for (std::size_t f = 0; f < joints.size(); ++f)
      EXPECT_LT((back[f].rotation[kLeftKnee] - joints[f].rotation[kLeftKnee]).norm(), 1e-9);
  }
}

TEST(Skeleton, FittedRotationsPutTheClipsJointsWhereThePositionsSay) {
  const MotionClip walk = test::turning_walk(40, 5, 0.4);
  const std::vector<GlobalPose> truth = forward_kinematics(walk);
  const std::vector<GlobalPose> joints = disagreeing(truth, 15.0, 11);
  // Rotations as given: the bones average short and the feet land centimetres off.
  const MotionClip predicted = clip_from_joints(joints, 30.0, RotationFit::None);
  const double off = worst_joint_error(forward_kinematics(predicted), truth);
  EXPECT_GT(off, 0.05);
  // Fitted: every joint where its position says, the bones at their lengths. (Not exactly:
  // the rest directions at the pelvis and spine3, averaged through the turned rotations, no
  // longer match the three children there all at once: 0.2 mm.)
  const MotionClip fitted = clip_from_joints(joints, 30.0, RotationFit::All);
  const std::vector<GlobalPose> back = forward_kinematics(fitted);
  EXPECT_LT(worst_joint_error(back, truth), 1e-3);
  for (int j = 1; j < kJoints; ++j)
    EXPECT_NEAR(fitted.skeleton.offsets[static_cast<std::size_t>(j)].norm(),
                walk.skeleton.offsets[static_cast<std::size_t>(j)].norm(), 1e-9);
  for (std::size_t f = 0; f < joints.size(); ++f) {
    // Leaves keep the rotation they were given; a one-child joint keeps its twist about the
    // bone: its fitted rotation differs from the given one by a turn about an axis normal to it.
    EXPECT_LT((back[f].rotation[kLeftFoot] - joints[f].rotation[kLeftFoot]).norm(), 1e-9);
    EXPECT_LT((back[f].rotation[kHead] - joints[f].rotation[kHead]).norm(), 1e-9);
    const Eigen::AngleAxisd turn(Eigen::Matrix3d(back[f].rotation[kLeftKnee] * joints[f].rotation[kLeftKnee].transpose()));
    const Eigen::Vector3d shin = (truth[f].position[kLeftAnkle] - truth[f].position[kLeftKnee]).normalized();
    if (std::abs(turn.angle()) > 1e-6) {
      EXPECT_LT(std::abs(turn.axis().dot(shin)), 1e-4);  // a lost twist: ~0.1 or more
    }
  }
}

TEST(Skeleton, FittingTheLegsPutsTheFeetWhereThePositionsSayAndKeepsTheUpperBody) {
  const MotionClip walk = test::turning_walk(40, 5, 0.4);
  const std::vector<GlobalPose> truth = forward_kinematics(walk);
  const std::vector<GlobalPose> joints = disagreeing(truth, 15.0, 13);
  const std::vector<GlobalPose> as_given = forward_kinematics(clip_from_joints(joints, 30.0, RotationFit::None));
  const std::vector<GlobalPose> back = forward_kinematics(clip_from_joints(joints, 30.0, RotationFit::Legs));
  double feet = 0, feet_given = 0;
  for (std::size_t f = 0; f < joints.size(); ++f) {
    for (int j : {kLeftKnee, kRightKnee, kLeftAnkle, kRightAnkle, kLeftFoot, kRightFoot}) {
      const auto ju = static_cast<std::size_t>(j);
      feet = std::max(feet, (back[f].position[ju] - truth[f].position[ju]).norm());
      feet_given = std::max(feet_given, (as_given[f].position[ju] - truth[f].position[ju]).norm());
    }
    for (int j : {kSpine1, kSpine3, kNeck, kHead, kLeftShoulder, kRightElbow, kLeftWrist})
      EXPECT_LT((back[f].rotation[static_cast<std::size_t>(j)] - joints[f].rotation[static_cast<std::size_t>(j)]).norm(), 1e-9);
  }
  EXPECT_LT(feet, 1e-3);
  EXPECT_GT(feet_given, 0.03);
}

TEST(Skeleton, FittedClipFollowsPositionsWhoseBonesChangeLength) {
  // A network's bones are not rigid: each frame's shins 2 cm longer or shorter. The fitted
  // clip's ankles stay within that of the positions; the clip's bones keep one length.
  const MotionClip walk = test::turning_walk(40, 7, 0.3);
  std::vector<GlobalPose> joints = forward_kinematics(walk);
  for (std::size_t f = 0; f < joints.size(); ++f)
    for (int a : {kLeftAnkle, kRightAnkle}) {
      const auto au = static_cast<std::size_t>(a), ku = static_cast<std::size_t>(a == kLeftAnkle ? kLeftKnee : kRightKnee);
      const Eigen::Vector3d shin = joints[f].position[au] - joints[f].position[ku];
      const Eigen::Vector3d moved = joints[f].position[ku] + shin * (1 + (f % 2 ? 0.05 : -0.05));
      const Eigen::Vector3d d = moved - joints[f].position[au];
      joints[f].position[au] += d;
      for (int c : {a == kLeftAnkle ? kLeftFoot : kRightFoot}) joints[f].position[static_cast<std::size_t>(c)] += d;
    }
  const std::vector<GlobalPose> back = forward_kinematics(clip_from_joints(joints, 30.0, RotationFit::Legs));
  double worst = 0;
  for (std::size_t f = 0; f < joints.size(); ++f)
    for (int a : {kLeftAnkle, kRightAnkle, kLeftFoot, kRightFoot})
      worst = std::max(worst, (back[f].position[static_cast<std::size_t>(a)] - joints[f].position[static_cast<std::size_t>(a)]).norm());
  EXPECT_LT(worst, 0.025);
  EXPECT_GT(worst, 0.01);  // the shins are rigid: the 2 cm cannot all be followed
}

}  // namespace
}  // namespace waymark
