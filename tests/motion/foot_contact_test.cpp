#include "motion/foot_contact.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>

#include "motion/bvh.h"
#include "motion/metrics.h"
#include "test_util.h"


namespace waymark {
namespace {

Eigen::Matrix3d rot_x(double deg) { return Eigen::AngleAxisd(deg * M_PI / 180.0, Eigen::Vector3d::UnitX()).toRotationMatrix(); }

// The SAMP takes' BVH files, sorted (../shared/data must be there).
std::vector<std::filesystem::path> samp_takes() {
  std::vector<std::filesystem::path> files;
  for (const auto& e : std::filesystem::directory_iterator(test::shared_dir() / "data/samp/motions"))
    if (e.path().extension() == ".bvh") files.push_back(e.path());
  std::sort(files.begin(), files.end());
  return files;
}

// A standing pose with both knees a little bent (hips flexed forward, knees back), the feet
// flat with the toe joints where real standing feet have them (SAMP: 1.3 cm below the floor).
PoseFrame bent_pose(const Skeleton& sk) {
  PoseFrame p;
  for (auto& r : p.local) r.setIdentity();
  p.local[kLeftHip] = p.local[kRightHip] = rot_x(-20);
  p.local[kLeftKnee] = p.local[kRightKnee] = rot_x(35);
  p.local[kLeftAnkle] = p.local[kRightAnkle] = rot_x(-15);
  const GlobalPose g = forward_kinematics(sk, p);
  p.root.y() = -std::min(g.position[kLeftFoot].y(), g.position[kLeftAnkle].y()) - 0.013;
  return p;
}

TEST(FootContact, TwoBoneIkReachesTheTargetKeepsTheFootRotationTheKneeSideAndItsHinge) {
  const Skeleton sk = default_adult_skeleton();
  PoseFrame p = bent_pose(sk);
  const GlobalPose before = forward_kinematics(sk, p);
  const Eigen::Matrix3d before_local_knee = p.local[kLeftKnee];
  const Eigen::Vector3d target = before.position[kLeftAnkle] + Eigen::Vector3d(0.03, 0.05, 0.08);
  const double left = solve_leg_ik(sk, p, kLeftHip, kLeftKnee, kLeftAnkle, target);
  const GlobalPose after = forward_kinematics(sk, p);
  EXPECT_LT(left, 1e-9);
  EXPECT_LT((after.position[kLeftAnkle] - target).norm(), 1e-9);
  EXPECT_LT((after.rotation[kLeftAnkle] - before.rotation[kLeftAnkle]).norm(), 1e-9);  // toes point as before
  EXPECT_LT((after.position[kLeftFoot] - (before.position[kLeftFoot] + Eigen::Vector3d(0.03, 0.05, 0.08))).norm(), 1e-9);
  // The knee still bends forward (+z), and nothing else moved.
  const Eigen::Vector3d hip = after.position[kLeftHip];
  const Eigen::Vector3d axis = (target - hip).normalized();
  const Eigen::Vector3d side_before = (before.position[kLeftKnee] - hip) - (before.position[kLeftKnee] - hip).dot(axis) * axis;
  const Eigen::Vector3d side_after = (after.position[kLeftKnee] - hip) - (after.position[kLeftKnee] - hip).dot(axis) * axis;
  EXPECT_GT(side_after.dot(side_before), 0.0);
  EXPECT_GT(side_after.z(), 0.0);
  for (int j : {kPelvis, kSpine3, kHead, kRightAnkle, kRightFoot, kLeftWrist})
    EXPECT_LT((after.position[static_cast<std::size_t>(j)] - before.position[static_cast<std::size_t>(j)]).norm(), 1e-12) << j;
  // The knee turned only about its hinge: its local rotation changed by a rotation whose axis,
  // in the world of the pose before, is the normal of the thigh-shin plane.
  const Eigen::AngleAxisd knee_turn(before_local_knee.transpose() * p.local[kLeftKnee]);
  EXPECT_GT(knee_turn.angle(), 0.01);
  const Eigen::Vector3d hinge =
      (before.position[kLeftKnee] - before.position[kLeftHip]).cross(before.position[kLeftAnkle] - before.position[kLeftKnee]).normalized();
  EXPECT_GT(std::abs((before.rotation[kLeftKnee] * knee_turn.axis()).dot(hinge)), 1.0 - 1e-9);
  // Out of reach: the leg straightens toward the target and reports what is left.
  PoseFrame q = bent_pose(sk);
  const double far = solve_leg_ik(sk, q, kLeftHip, kLeftKnee, kLeftAnkle, before.position[kLeftHip] + Eigen::Vector3d(0, -2.0, 0));
  EXPECT_GT(far, 1.0);
}

// The left ankle drifts 1 cm per frame while its label says contact: locked, it stays where
// the contact began (after the blend in), and the body above the hips is untouched.
TEST(FootContact, ALabelledLowFootIsPinnedWhereItsContactBeganAndBlendsOut) {
  MotionClip clip;
  clip.skeleton = default_adult_skeleton();
  clip.fps = 30;
  const PoseFrame base = bent_pose(clip.skeleton);
  std::vector<std::array<double, kContacts>> contacts;
  for (int t = 0; t < 40; ++t) {
    PoseFrame p = base;
    p.root.z() += 0.01 * t;  // the whole body drifts: both feet slide 1 cm per frame
    clip.frames.push_back(p);
    std::array<double, kContacts> c{};
    c[3] = t >= 5 && t < 30 ? 1.0 : 0.0;  // left ankle in contact for frames 5..29
    contacts.push_back(c);
  }
  const MotionClip raw = clip;
  FootLockOptions o;
  o.max_speed = 0.5;     // 0.3 m/s drift: slow enough to be a plant
  o.max_pelvis_drop = 0;  // the root as generated (the leg stretches 25 cm: it would lower)
  const FootLockReport rep = lock_foot_contacts(clip, contacts, 0.0, o);
  EXPECT_EQ(rep.contacts, 1u);
  EXPECT_EQ(rep.locked_frames, 25u);
  const std::vector<GlobalPose> before = forward_kinematics(raw), after = forward_kinematics(clip);
  for (int t = 5; t < 30; ++t) {
    const auto tu = static_cast<std::size_t>(t);
    EXPECT_LT((after[tu].position[kLeftAnkle] - before[5].position[kLeftAnkle]).norm(), 1e-9) << t;
    EXPECT_LT((after[tu].position[kSpine3] - before[tu].position[kSpine3]).norm(), 1e-12) << t;
    EXPECT_LT((after[tu].position[kRightAnkle] - before[tu].position[kRightAnkle]).norm(), 1e-12) << t;
  }
  // Outside the lock and its blend the motion is as it was; within the blend it moves in
  // small steps (no jump).
  for (int t : {0, 35, 39})
    EXPECT_LT((after[static_cast<std::size_t>(t)].position[kLeftAnkle] - before[static_cast<std::size_t>(t)].position[kLeftAnkle]).norm(), 1e-12);
  for (int t = 1; t < 40; ++t)
    EXPECT_LT((after[static_cast<std::size_t>(t)].position[kLeftAnkle] - after[static_cast<std::size_t>(t - 1)].position[kLeftAnkle]).norm(), 0.12) << t;
  // The locked foot's toes no longer slide.
  EXPECT_LT((after[20].position[kLeftFoot] - after[19].position[kLeftFoot]).norm(), 1e-9);
  EXPECT_NEAR((before[20].position[kLeftFoot] - before[19].position[kLeftFoot]).norm(), 0.01, 1e-9);
}

// A plant rolls with the generated foot: the body stands still, the left foot is labelled in
// contact for frames 5..29, and from frame 15 its generated toes pitch down 2° a frame (the
// heel rising before a step), for frames 5..9 up 2.5° (the heel striking). Rolled about the toe,
// the toe stays where the plant put it while the ankle rises with the heel and turns as
// generated; rolled about the heel, the toes rise. With no roll the ankle stays put and flat.
TEST(FootContact, APlantRollsAboutItsToeAndHeelWithTheGeneratedFoot) {
  MotionClip clip;
  clip.skeleton = default_adult_skeleton();
  clip.fps = 30;
  const PoseFrame base = bent_pose(clip.skeleton);  // the feet flat (hip −20°, knee 35°, ankle −15°)
  std::vector<std::array<double, kContacts>> contacts;
  for (int t = 0; t < 40; ++t) {
    PoseFrame p = base;
    if (t >= 15 && t < 30) p.local[kLeftAnkle] = rot_x(-15 + 2.0 * (t - 14));
    if (t >= 5 && t < 10) p.local[kLeftAnkle] = rot_x(-15 - 2.5);
    clip.frames.push_back(p);
    std::array<double, kContacts> c{};
    c[3] = t >= 5 && t < 30 ? 1.0 : 0.0;
    contacts.push_back(c);
  }
  FootLockOptions flat;
  flat.max_toe_roll_deg = flat.max_heel_roll_deg = 0;
  MotionClip rolled = clip, kept_flat = clip;
  ASSERT_EQ(lock_foot_contacts(rolled, contacts, 0.0).locked_frames, 25u);
  ASSERT_EQ(lock_foot_contacts(kept_flat, contacts, 0.0, flat).locked_frames, 25u);
  const std::vector<GlobalPose> gen = forward_kinematics(clip), r = forward_kinematics(rolled),
                                f = forward_kinematics(kept_flat);
  const Eigen::Vector3d toe = f[12].position[kLeftFoot], ankle = f[12].position[kLeftAnkle];
  auto pitch_down = [](const GlobalPose& g) {  // of the ankle-to-toe direction, degrees
    const Eigen::Vector3d d = g.position[kLeftFoot] - g.position[kLeftAnkle];
    return std::atan2(-d.y(), std::hypot(d.x(), d.z())) * 180.0 / M_PI;
  };
  for (int t = 5; t < 30; ++t) {
    const auto tu = static_cast<std::size_t>(t);
    EXPECT_LT((f[tu].position[kLeftAnkle] - ankle).norm(), 1e-9) << t;   // flat: the ankle stays
    EXPECT_LT((f[tu].position[kLeftFoot] - toe).norm(), 1e-9) << t;
    if (t >= 10) {
      EXPECT_LT((r[tu].position[kLeftFoot] - toe).norm(), 1e-6) << t;  // the toe stays
    }
  }
  // Rolled about the toe: the ankle turns as generated (28° more pitch at frame 29) and rises.
  EXPECT_NEAR(pitch_down(r[29]) - pitch_down(r[12]), pitch_down(gen[29]) - pitch_down(gen[12]), 0.5);
  EXPECT_GT(pitch_down(r[29]) - pitch_down(r[12]), 25.0);
  EXPECT_GT(r[29].position[kLeftAnkle].y() - ankle.y(), 0.04);
  // Rolled about the heel: toes up by the generated 2.5° (under the 3° bound), the toes higher;
  // a larger pitch is bounded. The right foot and the upper body are as without the roll.
  EXPECT_NEAR(pitch_down(r[7]) - pitch_down(r[12]), -2.5, 0.3);
  EXPECT_GT(r[7].position[kLeftFoot].y() - toe.y(), 0.005);
  FootLockOptions bounded;
  bounded.max_heel_roll_deg = 1;
  MotionClip less = clip;
  lock_foot_contacts(less, contacts, 0.0, bounded);
  EXPECT_NEAR(pitch_down(forward_kinematics(less)[7]) - pitch_down(r[12]), -1.0, 0.3);
  for (int t : {7, 20, 29}) {
    const auto tu = static_cast<std::size_t>(t);
    EXPECT_LT((r[tu].position[kRightAnkle] - f[tu].position[kRightAnkle]).norm(), 1e-12) << t;
    EXPECT_LT((r[tu].position[kHead] - f[tu].position[kHead]).norm(), 1e-12) << t;
  }
}

TEST(FootContact, AHighOrFastFootIsNotLocked) {
  MotionClip clip;
  clip.skeleton = default_adult_skeleton();
  const PoseFrame base = bent_pose(clip.skeleton);
  std::vector<std::array<double, kContacts>> contacts;
  for (int t = 0; t < 20; ++t) {
    PoseFrame p = base;
    p.root.y() += 0.3;  // both feet 30 cm up
    clip.frames.push_back(p);
    std::array<double, kContacts> c{};
    c[3] = c[4] = 1.0;
    contacts.push_back(c);
  }
  EXPECT_EQ(lock_foot_contacts(clip, contacts, 0.0).contacts, 0u);
}

// The bent pose carried forward (+z) at 0.8 m/s for n frames, both feet gliding along with
// the body, the ankles' contact labels on.
MotionClip gliding_clip(int n, std::vector<std::array<double, kContacts>>& contacts) {
  MotionClip clip;
  clip.skeleton = default_adult_skeleton();
  const PoseFrame base = bent_pose(clip.skeleton);
  contacts.clear();
  for (int t = 0; t < n; ++t) {
    PoseFrame p = base;
    p.root.z() += 0.8 * t / 30.0;
    clip.frames.push_back(p);
    std::array<double, kContacts> c{};
    c[3] = c[4] = 1.0;
    contacts.push_back(c);
  }
  return clip;
}

// A generated gait at its worst: the body moves at 0.8 m/s and both feet glide along with it,
// low, at the same speed (no foot is ever slow). The cleanup still makes the person walk: the
// feet take turns standing (at most a few frames with no foot down), the standing foot does
// not move, the swinging one travels to its next plant above the floor, and the foot sliding
// of the metric (the lower foot on walking frames) drops from the glide's 2.7 cm/frame.
TEST(FootContact, GlidingFeetTakeTurnsStandingAndSwingAboveTheFloor) {
  const int n = 90;
  std::vector<std::array<double, kContacts>> contacts;
  MotionClip clip = gliding_clip(n, contacts);
  const std::vector<GlobalPose> before = forward_kinematics(clip);
  EXPECT_GT(foot_sliding_cm(before, 30.0), 2.5);
  const FootLockReport rep = lock_foot_contacts(clip, contacts, 0.0);
  const std::vector<GlobalPose> after = forward_kinematics(clip);
  EXPECT_LT(foot_sliding_cm(after, 30.0), 0.3);
  EXPECT_GE(rep.contacts, 6u);
  int nobody = 0, switches = 0, last = -1;
  for (int t = 1; t < n; ++t) {
    const auto tu = static_cast<std::size_t>(t);
    int standing = -1;
    for (int side = 0; side < 2; ++side) {
      const std::size_t j = side == 0 ? kLeftAnkle : kRightAnkle;
      const Eigen::Vector3d d = after[tu].position[j] - after[tu - 1].position[j];
      if (std::hypot(d.x(), d.z()) < 1e-3) standing = standing < 0 ? side : 2;
    }
    if (standing < 0) ++nobody;
    if (standing == 0 || standing == 1) {
      if (last >= 0 && standing != last) ++switches;
      last = standing;
    }
    // Feet stay on the floor: the toe joints at most 2 cm into it (the floor band of the
    // penetration report; real standing feet have them 1.3 cm below it).
    EXPECT_GT(std::min(after[tu].position[kLeftFoot].y(), after[tu].position[kRightFoot].y()), -0.02) << t;
  }
  EXPECT_LE(nobody, n / 10);
  EXPECT_GE(switches, 5);  // left, right, left, ...
}

// A slow step, as generated gaits have them: the left foot stands while the body moves on
// at 0.15 m/s, and the right foot takes 40 frames (1.3 s) to go 0.8 m forward, gliding
// along the floor a centimetre below the standing foot — so the moving foot is the lower
// one. The swing is made anew (up to max_swing_frames): the right foot clears the standing
// one and the foot sliding of the lower foot goes (lie_down_9 held out: 0.52 -> 0.37).
TEST(FootContact, ASlowStepSwingsAboveTheStandingFoot) {
  MotionClip clip;
  clip.skeleton = default_adult_skeleton();
  const PoseFrame base = bent_pose(clip.skeleton);
  const GlobalPose g0 = forward_kinematics(clip.skeleton, base);
  const Eigen::Vector3d left0 = g0.position[kLeftAnkle], right0 = g0.position[kRightAnkle];
  std::vector<std::array<double, kContacts>> contacts;
  const int n = 70, a = 10, b = 50;
  for (int t = 0; t < n; ++t) {
    const double u = std::clamp(static_cast<double>(t - a) / (b - a), 0.0, 1.0);
    PoseFrame p = base;
    p.root.z() += 0.2 * u;
    solve_leg_ik(clip.skeleton, p, kLeftHip, kLeftKnee, kLeftAnkle, left0);
    Eigen::Vector3d r = right0 + Eigen::Vector3d(0, 0, -0.3 + 0.8 * u);
    if (t > a && t < b) r.y() -= 0.01;  // gliding, lower than the standing foot
    solve_leg_ik(clip.skeleton, p, kRightHip, kRightKnee, kRightAnkle, r);
    clip.frames.push_back(p);
    std::array<double, kContacts> c{};
    c[3] = c[4] = 1.0;
    contacts.push_back(c);
  }
  const std::vector<GlobalPose> before = forward_kinematics(clip);
  const auto lower_is_left = [](const GlobalPose& g) { return g.position[kLeftFoot].y() < g.position[kRightFoot].y(); };
  for (int t = a + 5; t < b - 5; ++t) ASSERT_FALSE(lower_is_left(before[static_cast<std::size_t>(t)])) << t;
  lock_foot_contacts(clip, contacts, 0.0);
  const std::vector<GlobalPose> after = forward_kinematics(clip);
  for (int t = a + 5; t < b - 5; ++t) {
    const auto tu = static_cast<std::size_t>(t);
    EXPECT_TRUE(lower_is_left(after[tu])) << t;
    // The standing foot stands.
    EXPECT_LT((after[tu].position[kLeftAnkle] - after[tu - 1].position[kLeftAnkle]).norm(), 1e-3) << t;
  }
  // At mid-swing the right foot's toes are well above the floor.
  EXPECT_GT(after[30].position[kRightFoot].y(), after[30].position[kLeftFoot].y() + 0.02);
  // It lands where the generated step ended.
  EXPECT_LT((after[n - 1].position[kRightAnkle] - before[n - 1].position[kRightAnkle]).norm(), 0.05);
}

// A hop, as generated gaits have them: for a second both feet lift 15 cm (the knees bend up)
// while the pelvis stays at its standing height and the body walks on, so no foot is low
// enough to stand by the contact rule. A foot stands anyway (people do not hop while they
// walk), reached by lowering the pelvis a little where the leg is too short.
TEST(FootContact, AHopWhileWalkingStandsOnAFoot) {
  std::vector<std::array<double, kContacts>> contacts;
  MotionClip clip = gliding_clip(90, contacts);
  for (std::size_t t = 30; t < 60; ++t) {  // feet up, the pelvis as before
    PoseFrame& p = clip.frames[t];
    p.local[kLeftHip] = rot_x(-45);
    p.local[kRightHip] = rot_x(-50);  // the right foot a little higher
    p.local[kLeftKnee] = p.local[kRightKnee] = rot_x(80);
    p.local[kLeftAnkle] = p.local[kRightAnkle] = rot_x(-35);
    contacts[t][3] = contacts[t][4] = 0.0;  // and the labels say: no contact
  }
  const std::vector<GlobalPose> raw = forward_kinematics(clip);
  const double up = raw[45].position[kLeftAnkle].y() - raw[10].position[kLeftAnkle].y();
  ASSERT_GT(up, 0.12);
  ASSERT_LT(up, 0.25);
  FootLockOptions no_hops;
  no_hops.hop_max_height = 0;
  MotionClip without = clip;
  lock_foot_contacts(without, contacts, 0.0, no_hops);
  lock_foot_contacts(clip, contacts, 0.0);
  const std::vector<GlobalPose> a = forward_kinematics(clip), b = forward_kinematics(without);
  // Over the hop the lower foot's toes barely move with the hop rule, and glide without it.
  auto slide = [](const std::vector<GlobalPose>& g) {
    double s = 0;
    for (std::size_t t = 35; t < 58; ++t) s += foot_slide_cm(g, t);
    return s / 23.0;
  };
  EXPECT_LT(slide(a), 0.6);
  EXPECT_GT(slide(b), 2.0);
  // The standing foot is on the floor; the pelvis lowered by at most 6 cm, never raised.
  const double stand = a[10].position[kLeftAnkle].y();
  int on_floor = 0;
  for (std::size_t t = 35; t < 58; ++t) {
    const double low = std::min(a[t].position[kLeftAnkle].y(), a[t].position[kRightAnkle].y());
    on_floor += std::abs(low - stand) < 0.02 ? 1 : 0;
    const double drop = raw[t].position[kPelvis].y() - a[t].position[kPelvis].y();
    EXPECT_GE(drop, -1e-9) << t;
    EXPECT_LE(drop, 0.06 + 1e-9) << t;
  }
  EXPECT_GE(on_floor, 20);
}

// Seated: the pelvis goes onto the anchor and the feet onto the floor in front of the knees,
// blended by the sit weight; the pelvis's move is smoothed over time (kAnchorMoveSigma), so
// standing frames beyond its reach are left alone and getting on and off the seat stays slow.
TEST(FootContact, SeatedPelvisOnTheAnchorAndFeetOnTheFloor) {
  MotionClip clip;
  clip.skeleton = default_adult_skeleton();
  std::vector<ActionWeights> actions;
  // 60 standing frames, the sit weight up over 10, 150 seated, down over 10, 60 standing.
  std::vector<double> sit;
  for (int f = 0; f < 60; ++f) sit.push_back(0.0);
  for (int f = 0; f < 10; ++f) sit.push_back(0.1 * (f + 1));
  for (int f = 0; f < 150; ++f) sit.push_back(1.0);
  for (int f = 0; f < 10; ++f) sit.push_back(1.0 - 0.1 * (f + 1));
  for (int f = 0; f < 60; ++f) sit.push_back(0.0);
  for (double w : sit) {
    PoseFrame p = bent_pose(clip.skeleton);
    p.local[kLeftKnee] = p.local[kRightKnee] = rot_x(10);  // legs stretched far forward
    p.local[kLeftHip] = p.local[kRightHip] = rot_x(-80);
    p.root = Eigen::Vector3d(0.3, 0.5, 0.2);
    clip.frames.push_back(p);
    ActionWeights a{};
    a[kSit] = w;
    a[kIdle] = 1.0 - w;
    actions.push_back(a);
  }
  const MotionClip raw = clip;
  const Eigen::Vector3d anchor(0.0, 0.55, 0.0);
  const std::size_t changed = place_pelvis_on_anchor(clip, actions, anchor);
  const int reach = static_cast<int>(3 * kAnchorMoveSigma);
  // The weight passes 0.5 at frame 65 and falls below it at 225: the move reaches 3 σ beyond.
  EXPECT_GT(changed, 160u);
  EXPECT_LT(changed, 160u + 2 * static_cast<std::size_t>(reach) + 12);
  for (int f = 0; f < 65 - reach - 1; ++f) EXPECT_EQ(clip.frames[static_cast<std::size_t>(f)].root, raw.frames[0].root) << f;
  for (int f = 225 + reach + 1; f < 290; ++f) EXPECT_EQ(clip.frames[static_cast<std::size_t>(f)].root, raw.frames[0].root) << f;
  // Seated frames whose window holds only seated frames: on the anchor.
  for (int f = 80 + reach; f <= 220 - reach; ++f) EXPECT_LT((clip.frames[static_cast<std::size_t>(f)].root - anchor).norm(), 1e-9) << f;
  // Getting on and off: the 0.38 m move takes more than a second, under 0.5 m/s.
  double fastest = 0;
  for (std::size_t f = 1; f < clip.frames.size(); ++f)
    fastest = std::max(fastest, (clip.frames[f].root - clip.frames[f - 1].root).norm() * clip.fps);
  EXPECT_LT(fastest, 0.5);
  EXPECT_GT(fastest, 0.1);
  // One interaction of a chain: only frames first..last move.
  MotionClip part = raw;
  place_pelvis_on_anchor(part, actions, anchor, 0.5, 0.8, 100, 150);
  EXPECT_EQ(part.frames[99].root, raw.frames[99].root);
  EXPECT_EQ(part.frames[151].root, raw.frames[151].root);
  EXPECT_LT((part.frames[125].root - anchor).norm(), 1e-9);

  // Labelled seated but far from the seat (the network's mistake): the move fades with the
  // distance and stops at kInteractionFade; the body is not carried onto the seat.
  EXPECT_DOUBLE_EQ(interaction_reach(0.5), 1.0);
  EXPECT_DOUBLE_EQ(interaction_reach(kInteractionReach), 1.0);
  EXPECT_DOUBLE_EQ(interaction_reach(kInteractionFade), 0.0);
  EXPECT_GT(interaction_reach(1.2), 0.5);
  EXPECT_LT(interaction_reach(1.3), 0.5);
  for (double away : {0.9, 1.6, 3.0}) {
    MotionClip far = raw;
    for (auto& fr : far.frames) fr.root.x() += away;
    const MotionClip before = far;
    place_pelvis_on_anchor(far, actions, anchor);
    const Eigen::Vector3d wanted = anchor - before.frames[150].root;
    const double share = interaction_reach(std::hypot(wanted.x(), wanted.z()));
    const double moved = (far.frames[150].root - before.frames[150].root).norm();
    EXPECT_NEAR(moved, share * wanted.norm(), 1e-9) << away;  // mid-seat: every frame ±3 σ the same
    if (away > 1.5) {
      EXPECT_EQ(moved, 0.0) << away;
    }
    if (away < 1.0) {
      EXPECT_GT(moved, 0.3 * wanted.norm()) << away;
    }
  }

  // The network's seated pelvis drifting (here a 0.5 m jump mid-seat): the pelvis stays on
  // the anchor where the weight is full (smoothing the displacement instead of the weight left
  // it up to 0.25 m off around the jump).
  {
    MotionClip drift = raw;
    for (std::size_t f = 150; f < drift.frames.size(); ++f) drift.frames[f].root.x() += 0.5;
    place_pelvis_on_anchor(drift, actions, anchor);
    for (int f = 80 + reach; f <= 220 - reach; ++f)
      EXPECT_LT((drift.frames[static_cast<std::size_t>(f)].root - anchor).norm(), 1e-9) << f;
  }

  const std::size_t seated_frames = static_cast<std::size_t>(std::count_if(sit.begin(), sit.end(), [](double w) { return w > 0.5; }));
  EXPECT_EQ(place_seated_feet(clip, actions, 0.0), seated_frames);
  const std::vector<GlobalPose> g = forward_kinematics(clip);
  const std::size_t at = 150;
  for (int side : {kLeftAnkle, kRightAnkle}) {
    const auto s_ = static_cast<std::size_t>(side);
    EXPECT_LT(g[at].position[s_].y(), 0.12) << side;  // on the floor
    EXPECT_GT(g[at].position[s_].y(), 0.03) << side;
    const auto hip = static_cast<std::size_t>(side == kLeftAnkle ? kLeftHip : kRightHip);
    const double ahead = g[at].position[s_].z() - g[at].position[hip].z();  // the body faces +z
    EXPECT_GT(ahead, 0.3) << side;
    EXPECT_LT(ahead, 0.6) << side;
  }
  const std::vector<GlobalPose> g0 = forward_kinematics(raw);
  EXPECT_GT(g0[at].position[kLeftAnkle].z() - g0[at].position[kLeftHip].z(), 0.7);  // it was stretched

  // One interaction of a chain (generate places them per task): only frames first..last move,
  // and those as the whole-clip placement moves them.
  MotionClip whole = raw, some = raw;
  place_seated_feet(whole, actions, 0.0);
  SeatedFeetOptions range;
  range.first = 140;
  range.last = 160;
  EXPECT_EQ(place_seated_feet(some, actions, 0.0, range), 21u);  // all seated (sit > 0.5)
  for (std::size_t t : {139u, 161u}) EXPECT_EQ(some.frames[t].local[kLeftKnee], raw.frames[t].local[kLeftKnee]) << t;
  for (std::size_t t : {140u, 150u, 160u}) EXPECT_EQ(some.frames[t].local[kLeftKnee], whole.frames[t].local[kLeftKnee]) << t;
  EXPECT_NE(some.frames[150].local[kLeftKnee], raw.frames[150].local[kLeftKnee]);
}

// Real people need no cleanup: applied to SAMP's own takes (every label on, as the shipped
// models' labels are), the cleanup leaves a standing foot where it stood and the legs nearly
// as they were. Until 2026-12-20 every plant stood 4.5 cm higher than a real foot does and
// was turned about the vertical only: standing ankles moved 4.0 cm on average and the legs'
// joints turned 14.0° (now 1.8 cm, 8.2°); SAMP's FD against itself became 5.9 (now 3.0).
TEST(FootContact, RealMocapKeepsItsStandingFeetAndLegs) {
  if (!test::have_shared()) GTEST_SKIP() << "../shared/data is absent";
  const std::vector<std::filesystem::path> files = samp_takes();
  ASSERT_GE(files.size(), 70u);
  double ankle_moved = 0, leg_turned = 0;
  std::size_t standing = 0, leg_frames = 0;
  for (std::size_t i = 0; i < files.size(); i += 4) {  // 38 takes, every kind of object
    const MotionClip raw = read_bvh(files[i]).clip;
    MotionClip clean = raw;
    const std::vector<std::array<double, kContacts>> labels(raw.size(), {1, 1, 1, 1, 1});
    lock_foot_contacts(clean, labels, 0.0);
    const std::vector<GlobalPose> a = forward_kinematics(raw), b = forward_kinematics(clean);
    for (std::size_t t = 1; t + 1 < raw.size(); ++t) {
      for (int j : {kLeftHip, kRightHip, kLeftKnee, kRightKnee, kLeftAnkle, kRightAnkle}) {
        leg_turned += Eigen::AngleAxisd(Eigen::Quaterniond(raw.frames[t].local[static_cast<std::size_t>(j)]).inverse() *
                                        Eigen::Quaterniond(clean.frames[t].local[static_cast<std::size_t>(j)]))
                          .angle();
        ++leg_frames;
      }
      for (int j : {kLeftAnkle, kRightAnkle}) {
        const auto ju = static_cast<std::size_t>(j);
        const Eigen::Vector3d d = a[t + 1].position[ju] - a[t - 1].position[ju];
        const bool stands = std::hypot(d.x(), d.z()) * raw.fps / 2 < 0.1 && a[t].position[ju].y() < 0.14 &&
                            a[t].position[kPelvis].y() > 0.8;
        if (!stands) continue;
        ankle_moved += (b[t].position[ju] - a[t].position[ju]).norm();
        ++standing;
      }
    }
  }
  ASSERT_GT(standing, 5000u);
  ankle_moved /= static_cast<double>(standing);
  leg_turned = leg_turned / static_cast<double>(leg_frames) * 180.0 / M_PI;
  std::cout << "standing ankles moved " << ankle_moved * 100 << " cm on average over " << standing
            << " foot-frames; leg joints turned " << leg_turned << " deg on average\n";
  EXPECT_LT(ankle_moved, 0.025);
  EXPECT_LT(leg_turned, 11.0);
}

// A stride whose left ankle leads by 0.3 m cos(2π t / 46) (left strikes at 46, 92, …; right
// ones half a cycle later) while the root walks at 1 m/s, then stands still.
TEST(FootContact, StrideLabelsAlternateWithTheLeadingFootAndStandWhereTheRootStops) {
  const std::size_t n = 200, walk = 150;
  std::vector<Vec> poses(n, Vec::Zero(kPoseDim));
  std::vector<Root> roots(n);
  for (std::size_t t = 0; t < n; ++t) {
    const double lead = 0.3 * std::cos(2 * M_PI * static_cast<double>(t) / 46.0);
    poses[t][pose_offset(kLeftAnkle, kPosePosition + 2)] = 0.5 * lead;
    poses[t][pose_offset(kRightAnkle, kPosePosition + 2)] = -0.5 * lead;
    roots[t].position = {0.0, static_cast<double>(std::min(t, walk)) / 30.0};
    roots[t].facing = {0.0, 1.0};
  }
  const auto labels = stride_ankle_labels(poses, roots, 30.0);
  ASSERT_EQ(labels.size(), n);
  // Left strikes at 46 and stands until a fifth of the half cycle after the right strike (69).
  for (std::size_t t = 46; t < 69; ++t) EXPECT_EQ(labels[t][0], 1.0) << t;
  for (std::size_t t = 52; t < 69; ++t) EXPECT_EQ(labels[t][1], 0.0) << t;  // the right foot swings
  EXPECT_EQ(labels[47][1], 1.0);                                            // both stand just after the strike
  for (std::size_t t = 75; t < 92; ++t) {
    EXPECT_EQ(labels[t][0], 0.0) << t;
    EXPECT_EQ(labels[t][1], 1.0) << t;
  }
  // Before the first strike (the right foot's, at 23) that foot swings in.
  EXPECT_EQ(labels[10][1], 0.0);
  EXPECT_EQ(labels[10][0], 1.0);
  // Each foot stands about 60 % of the walk (half a cycle plus the double support), never
  // both off; where the root stands still, both stand.
  double left = 0, right = 0;
  for (std::size_t t = 46; t < 138; ++t) {  // two whole cycles
    left += labels[t][0], right += labels[t][1];
    EXPECT_GT(labels[t][0] + labels[t][1], 0.5) << t;
  }
  EXPECT_NEAR(left / 92, 0.6, 0.03);
  EXPECT_NEAR(right / 92, 0.6, 0.03);
  for (std::size_t t = walk + 2; t < n; ++t) EXPECT_EQ(labels[t][0] + labels[t][1], 2.0) << t;
  // Too small a stride (feet side by side) is standing, not walking: no foot swings.
  for (auto& p : poses) p *= 0.1;
  for (const auto& l : stride_ankle_labels(poses, roots, 30.0)) EXPECT_EQ(l[0] + l[1], 2.0);
}

// On real walking the stride's labels agree with the data's own (a low, slow ankle).
TEST(FootContact, StrideLabelsOfRealWalkingAgreeWithTheDataLabels) {
  if (!test::have_shared()) GTEST_SKIP() << "../shared/data is absent";
  const std::vector<std::filesystem::path> files = samp_takes();
  ASSERT_GE(files.size(), 70u);
  std::size_t agree = 0, frames = 0, all_on = 0, on = 0;
  for (std::size_t i = 0; i < files.size(); i += 5) {
    const MotionClip clip = read_bvh(files[i]).clip;
    const std::vector<GlobalPose> g = forward_kinematics(clip);
    const std::vector<Root> roots = roots_of(g);
    std::vector<Vec> rows;
    for (std::size_t t = 0; t < g.size(); ++t) rows.push_back(pose_vector(g, roots, t, clip.fps));
    const auto labels = stride_ankle_labels(rows, roots, clip.fps);
    const std::vector<char> walks = walking_frames(g, clip.fps);
    for (std::size_t t = 1; t + 1 < g.size(); ++t) {
      if (!walks[t]) continue;
      const auto data = contacts_at(g, t, clip.fps, [](const Eigen::Vector3d& p) { return std::max(0.0, p.y()); });
      for (int side = 0; side < 2; ++side) {
        agree += (data[3 + static_cast<std::size_t>(side)] > 0.5) == (labels[t][static_cast<std::size_t>(side)] > 0.5);
        on += data[3 + static_cast<std::size_t>(side)] > 0.5;
        ++frames;
      }
      all_on += data[3] > 0.5 && data[4] > 0.5;
    }
  }
  ASSERT_GT(frames, 4000u);
  const double rate = static_cast<double>(agree) / static_cast<double>(frames);
  std::cout << "stride labels agree with the data's on " << 100 * rate << " % of " << frames
            << " walking ankle-frames (both on in the data: " << 200.0 * static_cast<double>(all_on) / static_cast<double>(frames)
            << " %)\n";
  // Labels that are always on (the trajectory stage's) agree only where the data's are on.
  const double on_rate = static_cast<double>(on) / static_cast<double>(frames);
  std::cout << "labels always on would agree on " << 100 * on_rate << " %\n";
  EXPECT_GT(rate, 0.75);
  EXPECT_GT(rate, on_rate + 0.15);
}

}  // namespace
}  // namespace waymark
