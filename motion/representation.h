#pragma once
// The per-frame vectors of `representation.md`, computed the same way for training data and
// for generated motion. Frames are 30 fps; "root frame" is the floor frame at the root:
// origin at the floor-projected pelvis, +z the facing, +y up, +x = up × facing.
#include <Eigen/Core>
#include <array>
#include <functional>
#include <vector>

#include "motion/skeleton.h"

namespace waymark {

constexpr int kActions = 5;  // idle, walk, run, sit, lie
enum ActionId : int { kIdle = 0, kWalk, kRun, kSit, kLie };
extern const std::array<const char*, kActions> kActionNames;
using ActionWeights = std::array<double, kActions>;
// The action with the largest weight (the first on ties).
int dominant_action(const ActionWeights& w);

constexpr int kContacts = 5;  // pelvis, left_wrist, right_wrist, left_ankle, right_ankle
extern const std::array<int, kContacts> kContactJoints;

constexpr int kPoseDim = 264;       // 22 × (position 3, forward 3, up 3, velocity 3)
constexpr int kWindowSamples = 13;  // offsets -30, -25, ..., +30 frames
constexpr int kWindowDim = 117;     // 13 × (x, z, fx, fz, 5 actions)
constexpr int kStateDim = 122;      // window + contacts
constexpr int kMilestoneDim = 134;  // 12 root-relative values + state
constexpr int kFdDim = 1807;        // 13 × (3 + 132) + 13 × 4

// Pose θ: joint j's 12 values start at kPoseJointDim · j, in this order (root frame).
constexpr int kPoseJointDim = 12;
constexpr int kPosePosition = 0, kPoseForward = 3, kPoseUp = 6, kPoseVelocity = 9;
constexpr int pose_offset(int joint, int field) { return kPoseJointDim * joint + field; }
// Trajectory window: sample k's 9 values (x, z, fx, fz, then the 5 action weights) start at
// kWindowSampleDim · k; sample kWindowCentre is the frame itself (offset 0).
constexpr int kWindowSampleDim = 9, kWindowCentre = 6, kWindowActions = 4;
constexpr int kWindowStep = 5;  // frames between window samples
// State: the window, then the contacts from kStateContacts.
constexpr int kStateContacts = kWindowDim;
// Milestone point: the milestone's root seen from the previous milestone, from the start
// root and from the goal root (x, z, fx, fz each), then the state.
constexpr int kMilestoneFromPrevious = 0, kMilestoneFromStart = 4, kMilestoneFromGoal = 8, kMilestoneState = 12;
// The action weights of the frame itself inside a milestone-point row.
constexpr int kMilestoneActions = kMilestoneState + kWindowSampleDim * kWindowCentre + kWindowActions;

struct Root {
  Eigen::Vector2d position = Eigen::Vector2d::Zero();  // x, z
  Eigen::Vector2d facing = Eigen::Vector2d(0, 1);      // unit (fx, fz)
  double facing_deg() const;
};

// The pelvis on the floor, facing the horizontal part of cross(across, up) with
// across = (left_hip − right_hip) + (left_shoulder − right_shoulder).
Root root_of(const GlobalPose& pose);
std::vector<Root> roots_of(const std::vector<GlobalPose>& poses);
// Roots smoothed along the frames by a Gaussian of `sigma` frames (cut at ±3σ, the ends
// clamped): positions, and facings renormalized (DatasetBuildOptions::root_smoothing).
void smooth_roots(std::vector<Root>& roots, double sigma);

// (x, z, fx, fz) of `r` seen from `ref`'s root frame.
Eigen::Vector4d relative_root(const Root& ref, const Root& r);
// A world point in the root frame of `ref` (3D: x, y, z).
Eigen::Vector3d to_root_frame(const Root& ref, const Eigen::Vector3d& p);
// World direction rotated into the root frame.
Eigen::Vector3d dir_to_root_frame(const Root& ref, const Eigen::Vector3d& d);
// The root-frame point q back to the world.
Eigen::Vector3d from_root_frame(const Root& ref, const Eigen::Vector3d& q);
// A root-frame direction back to the world (the inverse of dir_to_root_frame).
Eigen::Vector3d dir_from_root_frame(const Root& ref, const Eigen::Vector3d& d);
// The root at floor point p facing the yaw `facing_deg` (core/heading.h).
Root root_at(const Eigen::Vector2d& p, double facing_deg);
// The root whose coordinates seen from `ref` are rel (x, z, fx, fz): the inverse of
// relative_root; a zero facing keeps ref's.
Root compose_root(const Root& ref, const Eigen::Vector4d& rel);
// (1 − w) a + w b for positions and facings (the facing renormalized; b's when they cancel).
Root blend_roots(const Root& a, const Root& b, double w);

using Vec = Eigen::VectorXd;

// Pose θ (264) of frame t; velocities from frame t−1 (frame 0 uses frames 0 and 1).
Vec pose_vector(const std::vector<GlobalPose>& poses, const std::vector<Root>& roots, std::size_t t, double fps);
// Trajectory window (117) at frame t; indices beyond the clip are clamped to its ends.
Vec trajectory_window(const std::vector<Root>& roots, const std::vector<ActionWeights>& actions, std::size_t t);

// Contacts: a joint touches when it is within `distance` of a surface (the callback gives
// the distance in metres from a world point to the nearest scene surface, floor included)
// and moves slower than `speed` (m/s).
struct ContactThresholds {
  // pelvis, wrists, ankles. The seated pelvis is 4–19 cm above the seat (SAMP); the ankle
  // joint is ~8 cm above the sole.
  std::array<double, kContacts> distance = {0.22, 0.10, 0.10, 0.14, 0.14};
  std::array<double, kContacts> speed = {0.30, 0.30, 0.30, 0.25, 0.25};
};
std::array<double, kContacts> contacts_at(const std::vector<GlobalPose>& poses, std::size_t t, double fps,
                                          const std::function<double(const Eigen::Vector3d&)>& distance,
                                          const ContactThresholds& th = {});

// State (122) = window + contacts.
Vec state_vector(const Vec& window, const std::array<double, kContacts>& contacts);
// Milestone point (134): the root at the milestone relative to the previous milestone, to
// the start root and to the goal root (x, z, fx, fz each), then the state.
Vec milestone_point(const Root& milestone, const Root& previous, const Root& start, const Root& goal, const Vec& state);

// FD feature (1807) of frame t (metrics.md): 13 samples of [pelvis position, 22 global 6D
// rotations] in the root frame of t, then the 13-sample root trajectory (x, z, fx, fz).
Vec fd_feature(const std::vector<GlobalPose>& poses, const std::vector<Root>& roots, std::size_t t);

// Maps a dataset label name to an action (case-insensitive: Idle/Stand, Walk, Run, Sit,
// Liedown/Lie/LieDown); -1 when unknown.
int action_of_label(const std::string& name);

}  // namespace waymark
