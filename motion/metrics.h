#pragma once
// Motion metrics of `metrics.md` (units: cm, degrees). Each function states its formula.
#include <Eigen/Core>
#include <optional>
#include <vector>

#include "motion/representation.h"

namespace waymark {

// Mean over frames t ≥ 1 whose dominant action is walk or idle of the horizontal
// displacement (cm) of the lower of left_foot / right_foot at t since t−1. 0 when no frame
// qualifies; `frames` (optional) gets how many did.
double foot_sliding_cm(const std::vector<GlobalPose>& poses, const std::vector<ActionWeights>& actions,
                       std::size_t* frames = nullptr);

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

// Successful interaction: the weight peaks above 0.7 and ends below 0.3.
bool interaction_succeeded(const std::vector<ActionWeights>& actions);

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
