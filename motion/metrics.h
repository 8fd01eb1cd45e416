#pragma once
// Motion metrics of `metrics.md` (units: cm, degrees). Each function states its formula.
#include <Eigen/Core>
#include <optional>
#include <vector>

#include "motion/representation.h"

namespace waymark {

// Which frames walk, by the motion's geometry alone (metrics.md, "Foot sliding"; never by
// labels the motion carries): frame t ≥ 1 walks when the pelvis is within kWalkHeightBand of
// the motion's standing height (the 90th percentile of its pelvis height over all frames:
// people stand or walk for more than a tenth of any take) and moves faster than kWalkSpeed
// on the floor plane between t−1 and t.
constexpr double kWalkHeightBand = 0.10;  // m
constexpr double kWalkSpeed = 0.10;       // m/s
std::vector<char> walking_frames(const std::vector<GlobalPose>& poses, double fps);
// The horizontal displacement (cm) of the lower of left_foot / right_foot at t since t−1
// (0 at t = 0).
double foot_slide_cm(const std::vector<GlobalPose>& poses, std::size_t t);
// Mean of foot_slide_cm over the walking frames; 0 when none walks. `frames` (optional) gets
// how many walked.
// The pelvis height the motion stands at: the 90th percentile of its frames' pelvis heights.
double standing_pelvis_height(const std::vector<GlobalPose>& poses);
double foot_sliding_cm(const std::vector<GlobalPose>& poses, double fps, std::size_t* frames = nullptr);

// The frame in the middle of those whose interaction weight (sit + lie) is at least 0.9 of
// its maximum; nullopt when the weight never rises above 0.
std::optional<std::size_t> interaction_frame(const std::vector<ActionWeights>& actions);

struct GoalError {
  double pe_cm = 0;   // floor distance root ↔ anchor
  double re_deg = 0;  // |heading difference| in [0, 180]
  std::size_t frame = 0;
};
std::optional<GoalError> goal_error(const std::vector<Root>& roots, const std::vector<ActionWeights>& actions,
                                    const Eigen::Vector2d& anchor_xz, double anchor_facing_deg);

// Successful interaction by the weights alone: the weight peaks above 0.7 and ends below 0.3.
bool interaction_succeeded(const std::vector<ActionWeights>& actions);

// Success and goal errors of one motion (metrics.md, "Goal errors", "Success"), the one rule
// `generate`, `eval` and the benchmarks apply: the root (of the written motion: pelvis on
// the floor, facing from hips and shoulders) within kSuccessRadiusCm of the anchor at the
// middle of the interaction (goal_error), the interaction weight peaking above 0.7 and,
// when the motion leaves (`leaves`: the task has an end point), below 0.3 at its last frame.
// Without an anchor only the weights are judged.
constexpr double kSuccessRadiusCm = 30.0;
struct InteractionOutcome {
  std::optional<GoalError> goal;
  double peak = 0, last = 0;  // interaction weight (sit + lie): maximum and last frame
  bool success = false;
};
struct AnchorGoal {
  Eigen::Vector2d position;  // x, z
  double facing_deg = 0;
};
InteractionOutcome interaction_outcome(const std::vector<Root>& roots, const std::vector<ActionWeights>& actions,
                                       const std::optional<AnchorGoal>& anchor, bool leaves = true);

// The phase of each of `frames` frames (FD by phase, as the paper's evaluation splits it):
// approach before the interaction weight (sit + lie) first reaches half its maximum,
// interaction from there to the last frame at or above half, leaving after it. A motion
// whose weight never rises above 0, or that has no action weights, is all approach.
enum class MotionPhase { Approach, Interaction, Leaving };
constexpr int kMotionPhases = 3;
const char* phase_name(MotionPhase p);  // "approach", "interaction", "leaving"
std::vector<MotionPhase> motion_phases(const std::vector<ActionWeights>& actions, std::size_t frames);

struct Gaussian {
  Eigen::VectorXd mean;
  Eigen::MatrixXd cov;  // unbiased (n − 1)
  std::size_t count = 0;
};
Gaussian fit_gaussian(const Eigen::MatrixXd& rows);  // one sample per row
// ‖μ₁ − μ₂‖² + Tr(Σ₁ + Σ₂ − 2 (Σ₁^½ Σ₂ Σ₁^½)^½): symmetric square roots by
// eigen-decomposition with negative eigenvalues (round-off) clamped to 0, so near-singular
// covariances are fine.
double frechet_gaussian_distance(const Gaussian& a, const Gaussian& b);

// Discrete Fréchet distance (Eiter & Mannila) between two sequences of points (rows).
double discrete_frechet(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b);

// APD sequences of one motion (every `stride`-th frame):
//   motion: [pelvis height (m), 22 × 6D rotations in the root frame] (133 per frame);
//   trajectory: root x, z relative to the first frame's root, in cm.
Eigen::MatrixXd apd_motion_sequence(const std::vector<GlobalPose>& poses, const std::vector<Root>& roots,
                                    int stride = 30);
Eigen::MatrixXd apd_trajectory_sequence(const std::vector<Root>& roots, int stride = 30);
// The 132 6D rotations (root frame) of frame t.
Eigen::VectorXd pose_rotations_6d(const GlobalPose& pose, const Root& root);

// Mean of discrete_frechet over all pairs; 0 for fewer than two.
double apd_sequences(const std::vector<Eigen::MatrixXd>& sequences);
// Mean L2 distance over all pairs.
double apd_vectors(const std::vector<Eigen::VectorXd>& vectors);

}  // namespace waymark
