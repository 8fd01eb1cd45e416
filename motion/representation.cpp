#include "motion/representation.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cctype>
#include <cmath>

#include "core/heading.h"
#include "core/smoothing.h"
#include "motion/rotation.h"

namespace waymark {

const std::array<const char*, kActions> kActionNames = {"idle", "walk", "run", "sit", "lie"};
const std::array<int, kContacts> kContactJoints = {kPelvis, kLeftWrist, kRightWrist, kLeftAnkle, kRightAnkle};

int dominant_action(const ActionWeights& w) {
  return static_cast<int>(std::max_element(w.begin(), w.end()) - w.begin());
}

double Root::facing_deg() const { return facing_deg_of(facing); }

Root root_of(const GlobalPose& pose) {
  Root r;
  r.position = Eigen::Vector2d(pose.position[kPelvis].x(), pose.position[kPelvis].z());
  const Eigen::Vector3d across = (pose.position[kLeftHip] - pose.position[kRightHip]) +
                                 (pose.position[kLeftShoulder] - pose.position[kRightShoulder]);
  const Eigen::Vector3d f = across.cross(Eigen::Vector3d::UnitY());
  Eigen::Vector2d f2(f.x(), f.z());
  r.facing = f2.norm() > 1e-9 ? Eigen::Vector2d(f2.normalized()) : Eigen::Vector2d(0, 1);
  return r;
}

std::vector<Root> roots_of(const std::vector<GlobalPose>& poses) {
  std::vector<Root> out;
  out.reserve(poses.size());
  for (const auto& p : poses) out.push_back(root_of(p));
  return out;
}

void smooth_roots(std::vector<Root>& roots, double sigma) {
  if (!(sigma > 0)) return;
  std::vector<Eigen::Vector4d> v(roots.size());
  for (std::size_t i = 0; i < roots.size(); ++i) v[i] << roots[i].position, roots[i].facing;
  gaussian_smooth<Eigen::Vector4d>(
      v.size(), [&](std::size_t i) { return v[i]; }, [&](std::size_t i, const Eigen::Vector4d& s) { v[i] = s; },
      sigma, static_cast<int>(std::ceil(3 * sigma)));
  for (std::size_t i = 0; i < roots.size(); ++i) {
    roots[i].position = v[i].head<2>();
    if (v[i].tail<2>().norm() > 1e-9) roots[i].facing = v[i].tail<2>().normalized();
  }
}

namespace {
// Root-frame axes in the world floor plane: right = up × facing = (fz, -fx), forward = facing.
Eigen::Vector2d right_of(const Root& r) { return {r.facing.y(), -r.facing.x()}; }
}  // namespace

Eigen::Vector4d relative_root(const Root& ref, const Root& r) {
  const Eigen::Vector2d d = r.position - ref.position, right = right_of(ref);
  return {d.dot(right), d.dot(ref.facing), r.facing.dot(right), r.facing.dot(ref.facing)};
}

Eigen::Vector3d dir_to_root_frame(const Root& ref, const Eigen::Vector3d& d) {
  const Eigen::Vector2d right = right_of(ref);
  return {d.x() * right.x() + d.z() * right.y(), d.y(), d.x() * ref.facing.x() + d.z() * ref.facing.y()};
}

Eigen::Vector3d to_root_frame(const Root& ref, const Eigen::Vector3d& p) {
  return dir_to_root_frame(ref, p - Eigen::Vector3d(ref.position.x(), 0, ref.position.y()));
}

Eigen::Vector3d from_root_frame(const Root& ref, const Eigen::Vector3d& q) {
  const Eigen::Vector2d right = right_of(ref);
  const Eigen::Vector2d w = ref.position + q.x() * right + q.z() * ref.facing;
  return {w.x(), q.y(), w.y()};
}

Eigen::Vector3d dir_from_root_frame(const Root& ref, const Eigen::Vector3d& d) {
  const Eigen::Vector2d right = right_of(ref);
  const Eigen::Vector2d w = d.x() * right + d.z() * ref.facing;
  return {w.x(), d.y(), w.y()};
}

Root root_at(const Eigen::Vector2d& p, double facing_deg) {
  Root r;
  r.position = p;
  r.facing = facing_vector(facing_deg);
  return r;
}

Root compose_root(const Root& ref, const Eigen::Vector4d& rel) {
  const Eigen::Vector2d right = right_of(ref);
  Root o;
  o.position = ref.position + rel[0] * right + rel[1] * ref.facing;
  const Eigen::Vector2d f = rel[2] * right + rel[3] * ref.facing;
  o.facing = f.norm() > 1e-6 ? f.normalized() : ref.facing;
  return o;
}

Root blend_roots(const Root& a, const Root& b, double w) {
  Root o;
  o.position = (1 - w) * a.position + w * b.position;
  const Eigen::Vector2d f = (1 - w) * a.facing + w * b.facing;
  o.facing = f.norm() > 1e-6 ? f.normalized() : b.facing;
  return o;
}

Vec pose_vector(const std::vector<GlobalPose>& poses, const std::vector<Root>& roots, std::size_t t, double fps) {
  Vec v(kPoseDim);
  const Root& r = roots[t];
  const std::size_t a = t == 0 ? 0 : t - 1, b = t == 0 ? std::min<std::size_t>(1, poses.size() - 1) : t;
  for (int j = 0; j < kJoints; ++j) {
    const auto ju = static_cast<std::size_t>(j);
    const Eigen::Matrix3d& rot = poses[t].rotation[ju];
    v.segment<3>(pose_offset(j, kPosePosition)) = to_root_frame(r, poses[t].position[ju]);
    v.segment<3>(pose_offset(j, kPoseForward)) = dir_to_root_frame(r, rot.col(2));
    v.segment<3>(pose_offset(j, kPoseUp)) = dir_to_root_frame(r, rot.col(1));
    v.segment<3>(pose_offset(j, kPoseVelocity)) =
        dir_to_root_frame(r, (poses[b].position[ju] - poses[a].position[ju]) * fps);
  }
  return v;
}

Vec trajectory_window(const std::vector<Root>& roots, const std::vector<ActionWeights>& actions, std::size_t t) {
  Vec v(kWindowDim);
  const long n = static_cast<long>(roots.size());
  for (int k = 0; k < kWindowSamples; ++k) {
    const long s = std::clamp(static_cast<long>(t) + kWindowStep * (k - kWindowCentre), 0L, n - 1);
    const auto su = static_cast<std::size_t>(s);
    v.segment<4>(kWindowSampleDim * k) = relative_root(roots[t], roots[su]);
    for (int a = 0; a < kActions; ++a)
      v[kWindowSampleDim * k + kWindowActions + a] = actions[su][static_cast<std::size_t>(a)];
  }
  return v;
}

std::array<double, kContacts> contacts_at(const std::vector<GlobalPose>& poses, std::size_t t, double fps,
                                          const std::function<double(const Eigen::Vector3d&)>& distance,
                                          const ContactThresholds& th) {
  std::array<double, kContacts> c{};
  const std::size_t a = t == 0 ? 0 : t - 1, b = t == 0 ? std::min<std::size_t>(1, poses.size() - 1) : t;
  for (int k = 0; k < kContacts; ++k) {
    const auto j = static_cast<std::size_t>(kContactJoints[static_cast<std::size_t>(k)]);
    const double speed = (poses[b].position[j] - poses[a].position[j]).norm() * fps;
    const double d = distance(poses[t].position[j]);
    c[static_cast<std::size_t>(k)] =
        (d <= th.distance[static_cast<std::size_t>(k)] && speed <= th.speed[static_cast<std::size_t>(k)]) ? 1.0 : 0.0;
  }
  return c;
}

Vec state_vector(const Vec& window, const std::array<double, kContacts>& contacts) {
  Vec v(kStateDim);
  v.head<kWindowDim>() = window;
  for (int k = 0; k < kContacts; ++k) v[kStateContacts + k] = contacts[static_cast<std::size_t>(k)];
  return v;
}

Vec milestone_point(const Root& milestone, const Root& previous, const Root& start, const Root& goal,
                    const Vec& state) {
  Vec v(kMilestoneDim);
  v.segment<4>(kMilestoneFromPrevious) = relative_root(previous, milestone);
  v.segment<4>(kMilestoneFromStart) = relative_root(start, milestone);
  v.segment<4>(kMilestoneFromGoal) = relative_root(goal, milestone);
  v.tail<kStateDim>() = state;
  return v;
}

Vec fd_feature(const std::vector<GlobalPose>& poses, const std::vector<Root>& roots, std::size_t t) {
  Vec v(kFdDim);
  const long n = static_cast<long>(poses.size());
  const Root& r = roots[t];
  for (int k = 0; k < kWindowSamples; ++k) {
    const auto s = static_cast<std::size_t>(std::clamp(static_cast<long>(t) + kWindowStep * (k - kWindowCentre), 0L, n - 1));
    const int base = 135 * k;
    v.segment<3>(base) = to_root_frame(r, poses[s].position[kPelvis]);
    for (int j = 0; j < kJoints; ++j) {
      const Eigen::Matrix3d& rot = poses[s].rotation[static_cast<std::size_t>(j)];
      v.segment<3>(base + 3 + 6 * j) = dir_to_root_frame(r, rot.col(2));
      v.segment<3>(base + 6 + 6 * j) = dir_to_root_frame(r, rot.col(1));
    }
    v.segment<4>(135 * kWindowSamples + 4 * k) = relative_root(r, roots[s]);
  }
  return v;
}

int action_of_label(const std::string& name) {
  std::string l;
  for (char c : name)
    if (std::isalpha(static_cast<unsigned char>(c)))
      l += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (l == "idle" || l == "stand" || l == "standing") return kIdle;
  if (l == "walk" || l == "walking") return kWalk;
  if (l == "run" || l == "running") return kRun;
  if (l == "sit" || l == "sitting") return kSit;
  if (l == "liedown" || l == "lie" || l == "lying") return kLie;
  return -1;
}

}  // namespace waymark
