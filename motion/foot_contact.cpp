#include "motion/foot_contact.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

namespace waymark {

namespace {

struct Lock {
  int first = 0, last = 0;  // inclusive
  Eigen::Vector3d at;       // the ankle where the contact began
};

double smoothstep(double x) {
  x = std::clamp(x, 0.0, 1.0);
  return x * x * (3.0 - 2.0 * x);
}

constexpr int kAnkle[2] = {kLeftAnkle, kRightAnkle};
constexpr int kKnee[2] = {kLeftKnee, kRightKnee};
constexpr int kHip[2] = {kLeftHip, kRightHip};
constexpr int kAnkleContact[2] = {3, 4};  // kContactJoints: pelvis, wrists, then the ankles

}  // namespace

double solve_leg_ik(const Skeleton& skeleton, PoseFrame& pose, int hip, int knee, int ankle,
                    const Eigen::Vector3d& target) {
  const GlobalPose g = forward_kinematics(skeleton, pose);
  const auto h = static_cast<std::size_t>(hip), k = static_cast<std::size_t>(knee), a = static_cast<std::size_t>(ankle);
  const auto p = static_cast<std::size_t>(kJointParents[h]);
  const Eigen::Vector3d ph = g.position[h], pk = g.position[k], pa = g.position[a];
  const double l1 = (pk - ph).norm(), l2 = (pa - pk).norm();
  if (l1 < 1e-9 || l2 < 1e-9) return (pa - target).norm();
  Eigen::Vector3d to = target - ph;
  double d = to.norm();
  // Within reach, short of a straight knee (its bend direction would be undefined).
  const double reach_min = std::abs(l1 - l2) + 1e-6, reach_max = 0.999 * (l1 + l2);
  const Eigen::Vector3d u = d > 1e-9 ? Eigen::Vector3d(to / d) : Eigen::Vector3d(pa - ph).normalized();
  d = std::clamp(d, reach_min, reach_max);
  // The knee keeps its side: the bend plane holds the old knee (or, for a straight leg, the
  // pelvis's forward direction).
  Eigen::Vector3d v = (pk - ph) - (pk - ph).dot(u) * u;
  if (v.norm() < 1e-6) v = g.rotation[p] * Eigen::Vector3d::UnitZ() - (g.rotation[p] * Eigen::Vector3d::UnitZ()).dot(u) * u;
  v.normalize();
  const double x = (l1 * l1 - l2 * l2 + d * d) / (2.0 * d);
  const double y = std::sqrt(std::max(l1 * l1 - x * x, 0.0));
  const Eigen::Vector3d knee_new = ph + x * u + y * v, ankle_new = ph + d * u;
  const Eigen::Matrix3d q1 = Eigen::Quaterniond::FromTwoVectors(pk - ph, knee_new - ph).toRotationMatrix();
  const Eigen::Matrix3d rh = q1 * g.rotation[h];
  const Eigen::Matrix3d q2 = Eigen::Quaterniond::FromTwoVectors(q1 * (pa - pk), ankle_new - knee_new).toRotationMatrix();
  const Eigen::Matrix3d rk = q2 * q1 * g.rotation[k];
  pose.local[h] = g.rotation[p].transpose() * rh;
  pose.local[k] = rh.transpose() * rk;
  pose.local[a] = rk.transpose() * g.rotation[a];  // the foot keeps its world rotation
  return (ankle_new - target).norm();
}

std::size_t place_pelvis_on_anchor(MotionClip& clip, const std::vector<ActionWeights>& actions,
                                   const Eigen::Vector3d& anchor, double from, double full) {
  const std::size_t n = std::min(clip.frames.size(), actions.size());
  std::size_t changed = 0;
  for (std::size_t t = 0; t < n; ++t) {
    const double w = smoothstep((actions[t][kSit] + actions[t][kLie] - from) / (full - from));
    if (w <= 0) continue;
    ++changed;
    clip.frames[t].root += w * (anchor - clip.frames[t].root);  // the root is the pelvis
  }
  return changed;
}

std::size_t place_seated_feet(MotionClip& clip, const std::vector<ActionWeights>& actions, double floor,
                              const SeatedFeetOptions& o) {
  const std::size_t n = std::min(clip.frames.size(), actions.size());
  if (n == 0) return 0;
  // The ankle's standing height: its drop to the toe joint in the rest pose, plus the toe
  // joint's own height above the sole.
  PoseFrame rest;
  for (auto& r : rest.local) r.setIdentity();
  const GlobalPose rg = forward_kinematics(clip.skeleton, rest);
  const double ankle_height = std::max(0.06, rg.position[kLeftAnkle].y() - rg.position[kLeftFoot].y() + 0.03);
  const std::vector<GlobalPose> poses = forward_kinematics(clip);
  const std::vector<Root> roots = roots_of(poses);
  std::size_t changed = 0;
  for (std::size_t t = 0; t < n; ++t) {
    const double w = smoothstep((actions[t][kSit] - o.from) / (o.full - o.from));
    if (w <= 0) continue;
    ++changed;
    const Eigen::Vector2d f = roots[t].facing.normalized();
    for (int side = 0; side < 2; ++side) {
      const auto h = static_cast<std::size_t>(kHip[side]), k = static_cast<std::size_t>(kKnee[side]);
      const Eigen::Vector3d& hip = poses[t].position[h];
      const double thigh = (poses[t].position[k] - hip).norm();
      const Eigen::Vector3d seated(hip.x() + f.x() * (thigh + o.knee_ahead), floor + ankle_height,
                                   hip.z() + f.y() * (thigh + o.knee_ahead));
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
  // Per foot: the frames' targets and weights.
  std::array<std::vector<double>, 2> weight;
  std::array<std::vector<Eigen::Vector3d>, 2> target;
  std::array<std::vector<double>, 2> lift;
  auto speed = [&](int side, int t) {
    const auto ankle = static_cast<std::size_t>(kAnkle[side]);
    const int a = std::max(t - 1, 0), b = std::min(t + 1, n - 1);
    if (a == b) return 0.0;
    const Eigen::Vector3d d =
        poses[static_cast<std::size_t>(b)].position[ankle] - poses[static_cast<std::size_t>(a)].position[ankle];
    return std::hypot(d.x(), d.z()) * clip.fps / (b - a);
  };
  for (int side = 0; side < 2; ++side) {
    const auto ankle = static_cast<std::size_t>(kAnkle[side]);
    // Slow, or the slower of two low feet: a walking person always stands on one foot, and a
    // generated stance foot often drifts faster than any fixed threshold.
    auto in_contact = [&](int t) {
      const double other_height = poses[static_cast<std::size_t>(t)].position[static_cast<std::size_t>(kAnkle[1 - side])].y();
      const bool slower = speed(side, t) <= speed(1 - side, t) && other_height - floor <= o.max_height;
      return contacts[static_cast<std::size_t>(t)][static_cast<std::size_t>(kAnkleContact[side])] > 0.5 &&
             poses[static_cast<std::size_t>(t)].position[ankle].y() - floor <= o.max_height &&
             (speed(side, t) <= o.max_speed || slower);
    };
    std::vector<Lock> locks;
    for (int t = 0; t < n;) {
      if (!in_contact(t)) {
        ++t;
        continue;
      }
      Lock l;
      l.first = l.last = t;
      l.at = poses[static_cast<std::size_t>(t)].position[ankle];
      while (l.last + 1 < n && in_contact(l.last + 1)) {
        const Eigen::Vector3d& q = poses[static_cast<std::size_t>(l.last + 1)].position[ankle];
        if (std::hypot(q.x() - l.at.x(), q.z() - l.at.z()) > o.max_travel) break;  // a new step
        ++l.last;
      }
      t = l.last + 1;
      // Two plants of a foot are at least two blends apart, so the foot moves from one to the
      // next over the frames between them instead of jumping: a plant that would begin
      // sooner begins later (and where it began then).
      if (!locks.empty() && l.first <= locks.back().last + 2 * o.blend_frames) {
        l.first = locks.back().last + 2 * o.blend_frames + 1;
        if (l.first > l.last) continue;
        l.at = poses[static_cast<std::size_t>(l.first)].position[ankle];
      }
      if (l.last - l.first + 1 >= o.min_frames) locks.push_back(l);
    }
    weight[static_cast<std::size_t>(side)].assign(static_cast<std::size_t>(n), 0.0);
    target[static_cast<std::size_t>(side)].assign(static_cast<std::size_t>(n), Eigen::Vector3d::Zero());
    auto& w = weight[static_cast<std::size_t>(side)];
    auto& tg = target[static_cast<std::size_t>(side)];
    // Between two plants of this foot (a step: the swing), the ankle clears the floor: lifted
    // along half a sine to o.swing_lift above its path at mid-swing, so the swinging foot is
    // not the lower one while the other stands (generated swings often skim the floor).
    lift[static_cast<std::size_t>(side)].assign(static_cast<std::size_t>(n), 0.0);
    for (std::size_t i = 1; i < locks.size(); ++i) {
      const int a = locks[i - 1].last, b = locks[i].first;  // the swing is (a, b)
      if (b - a < 3 || b - a > o.max_swing_frames) continue;
      for (int t = a + 1; t < b; ++t)
        lift[static_cast<std::size_t>(side)][static_cast<std::size_t>(t)] =
            o.swing_lift * std::sin(M_PI * static_cast<double>(t - a) / static_cast<double>(b - a));
    }
    for (const Lock& l : locks) {
      ++rep.contacts;
      const int b = o.blend_frames;
      for (int t = std::max(0, l.first - b); t <= std::min(n - 1, l.last + b); ++t) {
        double wt = 1.0;
        if (t < l.first) wt = smoothstep(static_cast<double>(t - (l.first - b - 1)) / (b + 1));
        if (t > l.last) wt = smoothstep(static_cast<double>(l.last + b + 1 - t) / (b + 1));
        if (wt > w[static_cast<std::size_t>(t)]) {
          w[static_cast<std::size_t>(t)] = wt;
          tg[static_cast<std::size_t>(t)] = l.at;
        }
      }
    }
  }
  for (int t = 0; t < n; ++t) {
    const auto tu = static_cast<std::size_t>(t);
    for (int side = 0; side < 2; ++side) {
      const double w = weight[static_cast<std::size_t>(side)][tu];
      const double up = lift[static_cast<std::size_t>(side)][tu];
      if (w <= 0 && up <= 0) continue;
      rep.locked_frames += w >= 1.0;
      const Eigen::Vector3d& now = poses[tu].position[static_cast<std::size_t>(kAnkle[side])];
      Eigen::Vector3d goal = (1.0 - w) * now + w * target[static_cast<std::size_t>(side)][tu];
      goal.y() += (1.0 - w) * up;
      solve_leg_ik(clip.skeleton, clip.frames[tu], kHip[side], kKnee[side], kAnkle[side], goal);
    }
  }
  return rep;
}

}  // namespace waymark
