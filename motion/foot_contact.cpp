#include "motion/foot_contact.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <tuple>
#include <utility>

#include "core/smoothing.h"
#include "motion/metrics.h"

namespace waymark {

namespace {

struct Lock {
  int first = 0, last = 0;  // inclusive
  Eigen::Vector3d at;       // the planted ankle: where it was at `first`, at standing height
};

double smoothstep(double x) {
  x = std::clamp(x, 0.0, 1.0);
  return x * x * (3.0 - 2.0 * x);
}

constexpr int kAnkle[2] = {kLeftAnkle, kRightAnkle};
constexpr int kKnee[2] = {kLeftKnee, kRightKnee};
constexpr int kHip[2] = {kLeftHip, kRightHip};
constexpr int kAnkleContact[2] = {3, 4};  // kContactJoints: pelvis, wrists, then the ankles
// A standing foot whose partner cannot take over yet stands on up to this times max_travel.
constexpr double kHardTravel = 1.6;
// A swinging foot is over its next plant at this fraction of the swing, then sets down.
constexpr double kSwingArrive = 0.8;
// A swinging foot's toes stay this far (m, at mid-swing) above those of a flat standing foot.
constexpr double kToeClearance = 0.03;
// A heel roll turns the foot about a point on the floor under the ankle, this far (m) behind it.
constexpr double kHeelBehindAnkle = 0.04;

// Joint positions of the rest pose (all rotations identity: the foot flat, toes forward).
GlobalPose rest_pose(const Skeleton& skeleton) {
  PoseFrame rest;
  for (auto& r : rest.local) r.setIdentity();
  return forward_kinematics(skeleton, rest);
}

// The toe joint's height above the floor where real feet stand (m): SAMP's standing feet
// (ankle slower than 0.1 m/s, at most 14 cm up, pelvis above 0.8 m; 54k foot-frames) have it
// at −1.3 cm (median; 10th–90th percentile −1.9 to +0.8 cm): the mocap's toe joint is at the
// sole, not above it. Until 2026-12-20 this was +3 cm, and every plant stood 4.5 cm higher
// than a real foot does (knees bent to reach): the cleanup applied to SAMP's own takes moved
// their FD by 5.9, legs 5.0 (docs/benchmark/history.md).
constexpr double kStandingToeHeight = -0.013;

// The ankle's height above the floor when the foot stands flat: its drop to the toe joint in
// the rest pose, plus the toe joint's height where real feet stand.
double standing_ankle_height(const GlobalPose& rest) {
  return std::max(0.03, rest.position[kLeftAnkle].y() - rest.position[kLeftFoot].y() + kStandingToeHeight);
}

// The ankle-to-toe direction of the rest pose (world).
Eigen::Vector3d rest_toe_direction(const GlobalPose& rest, int side) {
  const int toe = side == 0 ? kLeftFoot : kRightFoot;
  return rest.position[static_cast<std::size_t>(toe)] - rest.position[static_cast<std::size_t>(kAnkle[side])];
}

}  // namespace

double solve_leg_ik(const Skeleton& skeleton, PoseFrame& pose, int hip, int knee, int ankle,
                    const Eigen::Vector3d& target, const Eigen::Matrix3d* foot_rotation) {
  const GlobalPose g = forward_kinematics(skeleton, pose);
  const auto h = static_cast<std::size_t>(hip), k = static_cast<std::size_t>(knee), a = static_cast<std::size_t>(ankle);
  const auto p = static_cast<std::size_t>(kJointParents[h]);
  const Eigen::Vector3d ph = g.position[h], pk = g.position[k], pa = g.position[a];
  const double l1 = (pk - ph).norm(), l2 = (pa - pk).norm();
  if (l1 < 1e-9 || l2 < 1e-9) return (pa - target).norm();
  // Within reach, short of a straight knee (its bend axis would be undefined).
  const double d = std::clamp((target - ph).norm(), std::abs(l1 - l2) + 1e-6, 0.999 * (l1 + l2));
  // First the knee bends or straightens about its own hinge — the normal of the plane of
  // thigh and shin — until hip and ankle are d apart; then the whole leg swings about the hip
  // by the least rotation that points it at the target. The knee's rotation changes only
  // about its hinge (a generated knee turned about its other axes by the IK raised the legs'
  // FD), and the knee turns with the leg.
  Eigen::Vector3d hinge = (pk - ph).cross(pa - pk);
  if (hinge.norm() < 1e-9) hinge = g.rotation[h] * Eigen::Vector3d::UnitX();  // straight: the thigh's x axis
  hinge.normalize();
  const double now = std::acos(std::clamp((ph - pk).normalized().dot((pa - pk).normalized()), -1.0, 1.0));
  const double want = std::acos(std::clamp((l1 * l1 + l2 * l2 - d * d) / (2.0 * l1 * l2), -1.0, 1.0));
  // About the hinge a positive turn bends the knee further (the shin away from the thigh's line).
  const Eigen::Matrix3d qk = Eigen::AngleAxisd(now - want, hinge).toRotationMatrix();
  const Eigen::Vector3d ankle_bent = pk + qk * (pa - pk);
  const Eigen::Matrix3d qh = Eigen::Quaterniond::FromTwoVectors(ankle_bent - ph, target - ph).toRotationMatrix();
  const Eigen::Matrix3d rh = qh * g.rotation[h], rk = qh * qk * g.rotation[k];
  pose.local[h] = g.rotation[p].transpose() * rh;
  pose.local[k] = rh.transpose() * rk;
  // The foot keeps its world rotation (or takes the one asked for).
  pose.local[a] = rk.transpose() * (foot_rotation ? *foot_rotation : g.rotation[a]);
  return (ph + qh * (ankle_bent - ph) - target).norm();
}

std::vector<std::array<double, 2>> stride_ankle_labels(const std::vector<Vec>& poses, const std::vector<Root>& roots,
                                                       double fps, const StrideLabelOptions& options) {
  const std::size_t n = std::min(poses.size(), roots.size());
  std::vector<std::array<double, 2>> out(n, {1.0, 1.0});
  if (n < 3) return out;
  const int lz = pose_offset(kLeftAnkle, kPosePosition + 2), rz = pose_offset(kRightAnkle, kPosePosition + 2);
  std::vector<double> lead(n), smooth(n);
  for (std::size_t t = 0; t < n; ++t) lead[t] = poses[t][lz] - poses[t][rz];  // root frame: z is the facing
  for (std::size_t t = 0; t < n; ++t) {
    const std::size_t lo = t < 2 ? 0 : t - 2, hi = std::min(t + 2, n - 1);
    double sum = 0;
    for (std::size_t q = lo; q <= hi; ++q) sum += lead[q];
    smooth[t] = sum / static_cast<double>(hi - lo + 1);
  }
  // Strikes: (frame, side standing from there: 0 left, 1 right).
  std::vector<std::pair<std::size_t, int>> strikes;
  for (std::size_t t = 1; t + 1 < n; ++t) {
    if (smooth[t] >= smooth[t - 1] && smooth[t] > smooth[t + 1] && smooth[t] > options.min_lead) strikes.emplace_back(t, 0);
    if (smooth[t] <= smooth[t - 1] && smooth[t] < smooth[t + 1] && smooth[t] < -options.min_lead) strikes.emplace_back(t, 1);
  }
  for (std::size_t k = 0; k < strikes.size(); ++k) {
    const std::size_t a = strikes[k].first, b = k + 1 < strikes.size() ? strikes[k + 1].first : n;
    const auto overlap =
        k > 0 ? static_cast<std::size_t>(options.overlap * static_cast<double>(a - strikes[k - 1].first)) : 0;
    const auto swing = static_cast<std::size_t>(1 - strikes[k].second);
    for (std::size_t t = std::min(a + overlap, b); t < b; ++t) out[t][swing] = 0.0;
  }
  if (!strikes.empty())
    for (std::size_t t = 0; t < strikes[0].first; ++t) out[t][static_cast<std::size_t>(strikes[0].second)] = 0.0;
  for (std::size_t t = 0; t < n; ++t) {
    const std::size_t lo = t == 0 ? 0 : t - 1, hi = std::min(t + 1, n - 1);
    const double speed = (roots[hi].position - roots[lo].position).norm() * fps / static_cast<double>(hi - lo);
    if (speed < options.min_speed) out[t] = {1.0, 1.0};
  }
  return out;
}

double interaction_reach(double floor_distance) {
  return 1.0 - smoothstep((floor_distance - kInteractionReach) / (kInteractionFade - kInteractionReach));
}

std::size_t place_pelvis_on_anchor(MotionClip& clip, const std::vector<ActionWeights>& actions,
                                   const Eigen::Vector3d& anchor, double from, double full, std::size_t first,
                                   std::size_t last) {
  const std::size_t n = std::min({clip.frames.size(), actions.size(), last == static_cast<std::size_t>(-1) ? last : last + 1});
  if (first >= n) return 0;
  // The weight of the move onto the anchor (the root is the pelvis), smoothed over time: the
  // weight rises and falls within a few frames, and a move (15–50 cm) released that fast slid
  // the whole body at up to 8 m/s as the character got up. The move itself is not smoothed:
  // at full weight the pelvis is on the anchor even where the network's seated pelvis drifts
  // (smoothing the displacement left it up to 17 cm off where the drift was fast).
  std::vector<double> w(n - first, 0.0);
  for (std::size_t t = first; t < n; ++t) {
    const Eigen::Vector3d move = anchor - clip.frames[t].root;
    w[t - first] = interaction_reach(std::hypot(move.x(), move.z())) *
                   smoothstep((actions[t][kSit] + actions[t][kLie] - from) / (full - from));
  }
  gaussian_smooth<double>(
      w.size(), [&](std::size_t i) { return w[i]; }, [&](std::size_t i, double v) { w[i] = v; }, kAnchorMoveSigma,
      static_cast<int>(3 * kAnchorMoveSigma));
  std::size_t changed = 0;
  for (std::size_t t = first; t < n; ++t) {
    const double wt = std::min(1.0, w[t - first]);
    if (wt < 1e-9) continue;
    ++changed;
    clip.frames[t].root += wt * (anchor - clip.frames[t].root);
  }
  return changed;
}

std::size_t place_seated_feet(MotionClip& clip, const std::vector<ActionWeights>& actions, double floor,
                              const SeatedFeetOptions& o) {
  const std::size_t n = std::min({clip.frames.size(), actions.size(), o.last == static_cast<std::size_t>(-1) ? o.last : o.last + 1});
  if (o.first >= n) return 0;
  const double ankle_height = standing_ankle_height(rest_pose(clip.skeleton));
  const std::vector<GlobalPose> poses = forward_kinematics(clip);
  const std::vector<Root> roots = roots_of(poses);
  std::size_t changed = 0;
  for (std::size_t t = o.first; t < n; ++t) {
    const double w = smoothstep((actions[t][kSit] - o.from) / (o.full - o.from));
    if (w <= 0) continue;
    ++changed;
    const Eigen::Vector2d f = roots[t].facing.normalized();
    for (int side = 0; side < 2; ++side) {
      const auto h = static_cast<std::size_t>(kHip[side]), k = static_cast<std::size_t>(kKnee[side]);
      const Eigen::Vector3d& hip = poses[t].position[h];
      const double thigh = (poses[t].position[k] - hip).norm();
      const double reach = thigh + o.knee_ahead[static_cast<std::size_t>(side)];
      const Eigen::Vector3d seated(hip.x() + f.x() * reach, floor + ankle_height, hip.z() + f.y() * reach);
      const Eigen::Vector3d& now = poses[t].position[static_cast<std::size_t>(kAnkle[side])];
      solve_leg_ik(clip.skeleton, clip.frames[t], kHip[side], kKnee[side], kAnkle[side], (1.0 - w) * now + w * seated);
    }
  }
  return changed;
}

FootLockReport lock_foot_contacts(MotionClip& clip, const std::vector<std::array<double, kContacts>>& contacts,
                                  double floor, const FootLockOptions& o) {
  FootLockReport rep;
  const int n = static_cast<int>(std::min(clip.frames.size(), contacts.size()));
  if (n == 0) return rep;
  const std::vector<GlobalPose> poses = forward_kinematics(clip);
  auto ankle_at = [&](int side, int t) -> const Eigen::Vector3d& {
    return poses[static_cast<std::size_t>(t)].position[static_cast<std::size_t>(kAnkle[side])];
  };
  auto speed = [&](int side, int t) {
    const int a = std::max(t - 1, 0), b = std::min(t + 1, n - 1);
    if (a == b) return 0.0;
    const Eigen::Vector3d d = ankle_at(side, b) - ankle_at(side, a);
    return std::hypot(d.x(), d.z()) * clip.fps / (b - a);
  };
  // Per foot and frame: the IK target, the foot's world rotation, and how much of them to take.
  struct Track {
    std::vector<double> weight;
    std::vector<Eigen::Vector3d> target;
    std::vector<Eigen::Quaterniond> rotation;
  };
  std::array<Track, 2> track;
  // The plants of both feet, scheduled together frame by frame so that while the feet are
  // low someone stands: a foot that is low (label on, ankle at most max_height) and slow (at
  // most max_speed) plants where it is; while no foot stands, the slower low foot plants (a
  // generated gait often glides both feet); a plant ends when its foot lifts, or moves while
  // the other foot stands, or has been dragged farther than max_travel (the other foot then
  // takes over). A foot plants again only min_swing_frames after it lifted (a step needs time).
  std::array<std::vector<Lock>, 2> plants;
  std::array<bool, 2> open = {false, false};
  std::array<int, 2> lifted = {-1000000, -1000000};
  auto strictly_low = [&](int side, int t) {
    return contacts[static_cast<std::size_t>(t)][static_cast<std::size_t>(kAnkleContact[side])] > 0.5 &&
           ankle_at(side, t).y() - floor <= o.max_height;
  };
  const double standing = standing_pelvis_height(poses);  // as the walking frames find it
  auto low = [&](int side, int t) {
    if (strictly_low(side, t)) return true;
    // A hop: both feet above max_height while the pelvis is at its standing height (whatever
    // the labels say); a foot within hop_max_height may stand (the schedule picks the slower,
    // and the other takes over when the first has been dragged far enough).
    const double h = ankle_at(side, t).y() - floor, other = ankle_at(1 - side, t).y() - floor;
    if (std::min(h, other) <= o.max_height || std::abs(poses[static_cast<std::size_t>(t)].position[kPelvis].y() - standing) > o.hop_pelvis_band)
      return false;
    return h <= o.hop_max_height;
  };
  auto travel = [&](int side, int t) {
    const Eigen::Vector3d d = ankle_at(side, t) - plants[static_cast<std::size_t>(side)].back().at;
    return std::hypot(d.x(), d.z());
  };
  auto can_plant = [&](int side, int t) { return low(side, t) && t - lifted[static_cast<std::size_t>(side)] >= o.min_swing_frames; };
  // A plant is on the floor, the foot level: the ankle at a real standing foot's height, the
  // toe pitched as in the rest pose (generated stance feet float up to 10 cm and tilt).
  const GlobalPose rest = rest_pose(clip.skeleton);
  const double ankle_height = standing_ankle_height(rest);
  auto plant = [&](int side, int t) {
    Lock l;
    l.first = l.last = t;
    l.at = ankle_at(side, t);
    if (t > 0) l.at.y() = floor + ankle_height;  // the first frame is the start pose as given
    plants[static_cast<std::size_t>(side)].push_back(l);
    open[static_cast<std::size_t>(side)] = true;
  };
  // The leg's length (hip to ankle, rest pose).
  std::array<double, 2> leg_length{};
  for (int side = 0; side < 2; ++side)
    leg_length[static_cast<std::size_t>(side)] =
        (rest.position[static_cast<std::size_t>(kKnee[side])] - rest.position[static_cast<std::size_t>(kHip[side])]).norm() +
        (rest.position[static_cast<std::size_t>(kAnkle[side])] - rest.position[static_cast<std::size_t>(kKnee[side])]).norm();
  auto lift = [&](int side, int t) {
    open[static_cast<std::size_t>(side)] = false;
    lifted[static_cast<std::size_t>(side)] = t - 1;
  };
  for (int t = 0; t < n; ++t) {
    // Both feet stand only when both are still (standing, turning in place): a second foot
    // plants at half the speed the first may have. The motion begins standing on both feet.
    for (int side = 0; side < 2; ++side)
      if (!open[static_cast<std::size_t>(side)] && can_plant(side, t) &&
          (t == 0 || speed(side, t) <= (open[static_cast<std::size_t>(1 - side)] ? 0.5 : 1.0) * o.max_speed))
        plant(side, t);
    if (!open[0] && !open[1]) {
      int pick = speed(0, t) <= speed(1, t) ? 0 : 1;
      if (!can_plant(pick, t)) pick = 1 - pick;
      if (can_plant(pick, t)) plant(pick, t);
    }
    for (int side = 0; side < 2; ++side) {
      if (!open[static_cast<std::size_t>(side)]) continue;
      const int other = 1 - side;
      const bool other_stands = open[static_cast<std::size_t>(other)];
      bool end = !low(side, t);
      if (!end && other_stands && speed(side, t) > o.max_speed) end = true;
      // Dragged too far: the other foot takes over; until it can (it is still swinging), this
      // one stands on, up to kHardTravel times max_travel.
      if (!end && travel(side, t) > o.max_travel) {
        if (!other_stands && can_plant(other, t)) plant(other, t);
        end = open[static_cast<std::size_t>(other)] || travel(side, t) > kHardTravel * o.max_travel;
      }
      if (end)
        lift(side, t);
      else
        plants[static_cast<std::size_t>(side)].back().last = t;
    }
  }
  for (int side = 0; side < 2; ++side) {
    const std::vector<Lock>& locks = plants[static_cast<std::size_t>(side)];
    Track& tr = track[static_cast<std::size_t>(side)];
    tr.weight.assign(static_cast<std::size_t>(n), 0.0);
    tr.target.assign(static_cast<std::size_t>(n), Eigen::Vector3d::Zero());
    tr.rotation.assign(static_cast<std::size_t>(n), Eigen::Quaterniond::Identity());
    // The ankle-to-toe vector of the rest pose: a foot standing flat.
    const Eigen::Vector3d toe_rest = rest_toe_direction(rest, side);
    // How far (radians) an ankle-to-toe vector points below the floor plane.
    auto toe_pitch = [](const Eigen::Vector3d& d) { return std::atan2(-d.y(), std::hypot(d.x(), d.z())); };
    const double rest_pitch = toe_pitch(toe_rest);
    const bool roll = o.max_toe_roll_deg > 0 || o.max_heel_roll_deg > 0;
    const Eigen::Vector3d heel_rest =
        Eigen::Vector3d(0, -ankle_height, 0) - kHeelBehindAnkle * Eigen::Vector3d(toe_rest.x(), 0, toe_rest.z()).normalized();
    // A planted foot level: its toe pitched as in the rest pose (flat), its turn about the
    // vertical and its roll about its own length kept as generated. (Turned about the vertical
    // only, as until 2026-12-20, the cleanup of SAMP's own takes moved their legs' FD by 1.1 more.)
    auto level = [&](const Eigen::Quaterniond& q) {
      const Eigen::Vector3d d = q * toe_rest;
      const Eigen::Vector3d across = Eigen::Vector3d::UnitY().cross(d);
      if (across.norm() < 1e-6) return q;
      return Eigen::Quaterniond(Eigen::AngleAxisd(rest_pitch - toe_pitch(d), across.normalized())) * q;
    };
    auto raw_rotation = [&](int t) {
      return Eigen::Quaterniond(poses[static_cast<std::size_t>(t)].rotation[static_cast<std::size_t>(kAnkle[side])]);
    };
    // The plant: the foot level (flat in pitch, turned and rolled as it was when the plant
    // began; the first frame's foot exactly as the start pose has it). It rolls where the generated
    // foot pitches: toes down (the heel rising before a step) about its toe joint, so the toe
    // stays where it stands and the ankle rises with the heel; toes up (the heel striking)
    // about its heel (FootLockOptions::max_toe_roll_deg, max_heel_roll_deg).
    auto held_of = [&](const Lock& l) { return l.first > 0 ? level(raw_rotation(l.first)) : raw_rotation(0); };
    auto planted = [&](const Lock& l, const Eigen::Quaterniond& held, int t) {
      std::pair<Eigen::Vector3d, Eigen::Quaterniond> out{l.at, held};
      Eigen::Vector3d across = Eigen::Vector3d::UnitY().cross(held * toe_rest);
      if (!roll || l.first == 0 || across.norm() < 1e-9) return out;
      across.normalize();
      const double pitch = toe_pitch(raw_rotation(t) * toe_rest) - rest_pitch;
      if (pitch > 0) {
        out.second = Eigen::Quaterniond(Eigen::AngleAxisd(std::min(pitch, o.max_toe_roll_deg * M_PI / 180.0), across)) * held;
        out.first = l.at + held * toe_rest - out.second * toe_rest;
      } else {
        out.second = Eigen::Quaterniond(Eigen::AngleAxisd(std::max(pitch, -o.max_heel_roll_deg * M_PI / 180.0), across)) * held;
        out.first = l.at + held * heel_rest - out.second * heel_rest;
      }
      return out;
    };
    for (std::size_t i = 0; i < locks.size(); ++i) {
      const Lock& l = locks[i];
      ++rep.contacts;
      const Eigen::Quaterniond held = held_of(l);
      Eigen::Vector3d end_at = l.at;
      Eigen::Quaterniond end_rot = held;
      for (int t = l.first; t <= l.last; ++t) {
        const auto tu = static_cast<std::size_t>(t);
        std::tie(end_at, end_rot) = planted(l, held, t);
        tr.weight[tu] = 1.0;
        tr.target[tu] = end_at;
        tr.rotation[tu] = end_rot;
        ++rep.locked_frames;
      }
      const bool step_follows = i + 1 < locks.size() && locks[i + 1].first - l.last - 1 <= o.max_swing_frames;
      if (step_follows) {
        // The swing to the next plant: along the floor plane by a smoothstep (the foot leaves
        // and lands at rest), lifted by the square root of half a sine (or the generated
        // swing's own lift) so it clears the floor and stays above the standing foot; the foot's rotation turns from one plant's to the next's, with the
        // generated swing's own roll and pitch at mid-swing.
        const Lock& m = locks[i + 1];
        const auto [land_at, next] = planted(m, held_of(m), m.first);
        const int a = l.last, b = m.first;
        for (int t = a + 1; t < b; ++t) {
          const auto tu = static_cast<std::size_t>(t);
          // The foot is over its next plant at kSwingArrive of the swing and then sets down.
          const double u = static_cast<double>(t - a) / (b - a), e = smoothstep(u / kSwingArrive);
          Eigen::Vector3d p = (1 - e) * end_at + e * land_at;
          const double base = (1 - u) * end_at.y() + u * land_at.y();
          const double raw_lift = std::max(0.0, ankle_at(side, t).y() - base);
          const double bump = std::sqrt(std::sin(M_PI * u));
          p.y() = base + std::max(raw_lift, o.swing_lift * bump);
          const Eigen::Quaterniond rot = end_rot.slerp(e, next).slerp(std::sin(M_PI * u), raw_rotation(t));
          // The toes clear the floor too (a pitched-down swinging foot would drag them, and be
          // the lower foot): at least kToeClearance × bump above a flat foot's toes.
          const double toe_flat = floor + ankle_height + toe_rest.y();
          p.y() = std::max(p.y(), toe_flat + kToeClearance * bump - (rot * toe_rest).y());
          tr.weight[tu] = 1.0;
          tr.target[tu] = p;
          tr.rotation[tu] = rot;
        }
      } else {
        // No step follows (the foot stays down, or the motion sits, lies or ends): blend
        // out of the plant over blend_frames.
        for (int t = l.last + 1; t <= std::min(n - 1, l.last + o.blend_frames); ++t) {
          const auto tu = static_cast<std::size_t>(t);
          tr.weight[tu] = smoothstep(static_cast<double>(l.last + o.blend_frames + 1 - t) / (o.blend_frames + 1));
          tr.target[tu] = end_at;
          tr.rotation[tu] = end_rot;
        }
      }
      const bool step_precedes = i > 0 && l.first - locks[i - 1].last - 1 <= o.max_swing_frames;
      if (!step_precedes)
        for (int t = std::max(0, l.first - o.blend_frames); t < l.first; ++t) {
          const auto tu = static_cast<std::size_t>(t);
          const double w = smoothstep(static_cast<double>(t - (l.first - o.blend_frames - 1)) / (o.blend_frames + 1));
          if (w <= tr.weight[tu]) continue;
          tr.weight[tu] = w;
          std::tie(tr.target[tu], tr.rotation[tu]) = planted(l, held, l.first);
        }
    }
  }
  // The pelvis lowers where a leg cannot reach its target (the generated body outruns a
  // planted foot, or a swing's lift asks for more than the leg has): by the height that brings
  // the target within 99 % of the leg's length, at most max_pelvis_drop, as a running maximum
  // over ±3 frames averaged over ±3 frames (no pops). Without it the IK stops short and the
  // planted foot hangs above its plant, dragged along.
  const double max_drop = o.max_pelvis_drop;
  std::vector<double> lowered(static_cast<std::size_t>(n), 0.0);
  if (max_drop > 0) {
    std::vector<double> drop(static_cast<std::size_t>(n), 0.0);
    for (int t = 0; t < n; ++t) {
      const auto tu = static_cast<std::size_t>(t);
      for (int side = 0; side < 2; ++side) {
        const Track& tr = track[static_cast<std::size_t>(side)];
        const double w = tr.weight[tu];
        if (w <= 0) continue;
        const Eigen::Vector3d goal = (1.0 - w) * ankle_at(side, t) + w * tr.target[tu];
        const Eigen::Vector3d& hip = poses[tu].position[static_cast<std::size_t>(kHip[side])];
        const double R = 0.99 * leg_length[static_cast<std::size_t>(side)];
        const double h2 = std::pow(hip.x() - goal.x(), 2) + std::pow(hip.z() - goal.z(), 2);
        const double need = (hip.y() - goal.y()) - std::sqrt(std::max(0.0, R * R - h2));
        drop[tu] = std::max(drop[tu], std::clamp(need, 0.0, max_drop));
      }
    }
    // A running maximum over ±3 frames, then a ±3-frame average: no pops.
    std::vector<double> mx(drop.size());
    for (int t = 0; t < n; ++t) {
      double m = 0;
      for (int k = std::max(0, t - 3); k <= std::min(n - 1, t + 3); ++k) m = std::max(m, drop[static_cast<std::size_t>(k)]);
      mx[static_cast<std::size_t>(t)] = m;
    }
    for (int t = 0; t < n; ++t) {
      double a = 0;
      int c = 0;
      for (int k = std::max(0, t - 3); k <= std::min(n - 1, t + 3); ++k, ++c) a += mx[static_cast<std::size_t>(k)];
      // The first frame is the start pose as given: the drop ramps in over 4 frames.
      const double v = a / c * std::min(1.0, t / 4.0);
      lowered[static_cast<std::size_t>(t)] = v;
      clip.frames[static_cast<std::size_t>(t)].root.y() -= v;
    }
  }
  for (int t = 0; t < n; ++t) {
    const auto tu = static_cast<std::size_t>(t);
    for (int side = 0; side < 2; ++side) {
      const Track& tr = track[static_cast<std::size_t>(side)];
      const double w = tr.weight[tu];
      // A free foot keeps its generated place where the pelvis was lowered (else it would
      // sink with it, below the standing foot).
      if (w <= 0 && lowered[tu] <= 0) continue;
      const Eigen::Vector3d& now = ankle_at(side, t);
      const Eigen::Vector3d goal = (1.0 - w) * now + w * tr.target[tu];
      const Eigen::Matrix3d rot =
          Eigen::Quaterniond(poses[tu].rotation[static_cast<std::size_t>(kAnkle[side])]).slerp(w, tr.rotation[tu]).toRotationMatrix();
      solve_leg_ik(clip.skeleton, clip.frames[tu], kHip[side], kKnee[side], kAnkle[side], goal, &rot);
    }
  }
  return rep;
}

}  // namespace waymark
