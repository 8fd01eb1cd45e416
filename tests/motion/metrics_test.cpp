// First, before any Eigen: its 8×8 double transposes at -O1 raise GCC 12's false AVX-512
// warning (core/quiet_intrinsics.h); built without the precompiled headers for it.
#include "core/quiet_intrinsics.h"

#include "motion/metrics.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <Eigen/QR>
#include <random>

#include "core/error.h"
#include "motion/rotation.h"

namespace waymark {
namespace {

ActionWeights only(int a) {
  ActionWeights w{};
  w[static_cast<std::size_t>(a)] = 1;
  return w;
}

// Walking frames come from the geometry: standing pelvis height and root speed, never labels.
TEST(Metrics, FootSlidingFollowsTheLowerFootOnFramesThatWalkByGeometry) {
  // 12 frames at 30 fps: 0–5 walk (pelvis at standing height 0.93 m, 3 cm per frame = 0.9
  // m/s), 6–8 stand still, 9–11 seated (pelvis at 0.45 m) but moving.
  std::vector<GlobalPose> poses(12);
  for (int t = 0; t < 12; ++t) {
    auto& p = poses[static_cast<std::size_t>(t)];
    for (auto& r : p.rotation) r.setIdentity();
    const double x = 0.03 * std::min(t, 5) + (t >= 9 ? 0.03 * (t - 8) : 0.0);
    p.position[kPelvis] = Eigen::Vector3d(x, t >= 9 ? 0.45 : 0.93, 0);
    p.position[kLeftFoot] = Eigen::Vector3d(0.03 * t, 0.05, 0.04 * t);  // lower: 5 cm per frame
    p.position[kRightFoot] = Eigen::Vector3d(0.5 * t, 0.20, 0);         // higher, fast: ignored
  }
  const std::vector<char> walk = walking_frames(poses, 30.0);
  const std::vector<char> expected = {0, 1, 1, 1, 1, 1, 0, 0, 0, 0, 0, 0};
  EXPECT_EQ(walk, expected);
  std::size_t n = 0;
  EXPECT_NEAR(foot_sliding_cm(poses, 30.0, &n), 5.0, 1e-9);
  EXPECT_EQ(n, 5u);
  EXPECT_NEAR(foot_slide_cm(poses, 7), 5.0, 1e-9);  // per frame, walking or not
  EXPECT_EQ(foot_slide_cm(poses, 0), 0.0);
  // Slow: 3 cm per frame at 3 fps is 0.09 m/s, below the threshold.
  EXPECT_EQ(foot_sliding_cm(poses, 3.0, &n), 0.0);
  EXPECT_EQ(n, 0u);
}

TEST(Metrics, GoalErrorsAtTheMiddleOfTheInteraction) {
  std::vector<ActionWeights> a(7, only(kWalk));
  const double sit[7] = {0, 0, 0.5, 1, 0.95, 0.92, 0.2};
  for (int t = 0; t < 7; ++t) {
    a[static_cast<std::size_t>(t)] = ActionWeights{};
    a[static_cast<std::size_t>(t)][kSit] = sit[t];
    a[static_cast<std::size_t>(t)][kWalk] = 1 - sit[t];
  }
  // Frames with weight >= 0.9: 3, 4, 5 -> the middle is 4.
  EXPECT_EQ(interaction_frame(a).value(), 4u);
  std::vector<Root> roots(7);
  roots[4].position = Eigen::Vector2d(1.0, 0.0);
  roots[4].facing = Eigen::Vector2d(1, 0);  // 90°
  GoalError e = goal_error(roots, a, Eigen::Vector2d(0, 0), 0.0).value();
  EXPECT_NEAR(e.pe_cm, 100.0, 1e-9);
  EXPECT_NEAR(e.re_deg, 90.0, 1e-9);
  EXPECT_NEAR(goal_error(roots, a, Eigen::Vector2d(1, 0), 300.0)->re_deg, 150.0, 1e-9);
  EXPECT_TRUE(interaction_succeeded(a));
  a.back()[kSit] = 0.5;
  EXPECT_FALSE(interaction_succeeded(a));
  EXPECT_FALSE(interaction_frame(std::vector<ActionWeights>(3, only(kWalk))).has_value());
}

// FD by phase splits a motion where the interaction weight (sit + lie) crosses half its peak.
TEST(Metrics, MotionPhasesSplitWhereTheInteractionWeightCrossesHalfItsPeak) {
  const double lie[9] = {0, 0.1, 0.3, 0.45, 0.9, 0.8, 0.46, 0.2, 0};
  std::vector<ActionWeights> a(9);
  for (int t = 0; t < 9; ++t) {
    a[static_cast<std::size_t>(t)][kLie] = lie[t];
    a[static_cast<std::size_t>(t)][kWalk] = 1 - lie[t];
  }
  using P = MotionPhase;
  // Peak 0.9, half 0.45: frame 3 (exactly half) to frame 6 (0.46) interact.
  EXPECT_EQ(motion_phases(a, 9), (std::vector<P>{P::Approach, P::Approach, P::Approach, P::Interaction,
                                                 P::Interaction, P::Interaction, P::Interaction, P::Leaving,
                                                 P::Leaving}));
  // A dip below half between two high stretches stays interaction; frames beyond the weights leave.
  a[5][kLie] = 0.1;
  const auto p = motion_phases(a, 11);
  EXPECT_EQ(p[5], P::Interaction);
  EXPECT_EQ(p[10], P::Leaving);
  // No interaction at all, or no weights: all approach.
  EXPECT_EQ(motion_phases(std::vector<ActionWeights>(4, only(kWalk)), 4), std::vector<P>(4, P::Approach));
  EXPECT_EQ(motion_phases({}, 3), std::vector<P>(3, P::Approach));
  EXPECT_STREQ(phase_name(P::Leaving), "leaving");
}

TEST(Metrics, FrechetGaussianDistanceMatchesClosedForms) {
  Gaussian a, b;
  a.mean = Eigen::VectorXd::Zero(1);
  a.cov = Eigen::MatrixXd::Constant(1, 1, 1.0);
  b.mean = Eigen::VectorXd::Constant(1, 3.0);
  b.cov = Eigen::MatrixXd::Constant(1, 1, 4.0);
  // 9 + 1 + 4 - 2 * sqrt(4) = 10
  EXPECT_NEAR(frechet_gaussian_distance(a, b), 10.0, 1e-12);
  // Diagonal, with zero variances (singular): sum (sqrt a - sqrt b)^2.
  a.mean = Eigen::VectorXd::Zero(3);
  b.mean = Eigen::VectorXd::Zero(3);
  a.cov = Eigen::Vector3d(4, 0, 1).asDiagonal();
  b.cov = Eigen::Vector3d(1, 0, 9).asDiagonal();
  EXPECT_NEAR(frechet_gaussian_distance(a, b), 1.0 + 0.0 + 4.0, 1e-9);
  // Covariances that share eigenvectors but are not diagonal, one of them singular:
  // tr sqrt(Σa Σb) = Σ sqrt(x_i y_i) in that basis (rotated by a random orthogonal Q).
  {
    std::mt19937 qr(5);
    std::normal_distribution<double> qn;
    Eigen::MatrixXd r(40, 40);
    for (int i = 0; i < r.size(); ++i) r(i) = qn(qr);
    const Eigen::MatrixXd q = Eigen::HouseholderQR<Eigen::MatrixXd>(r).householderQ();
    Eigen::VectorXd x(40), y(40);
    for (int i = 0; i < 40; ++i) {
      x[i] = i % 7 == 0 ? 0.0 : 0.5 + i * 0.1;
      y[i] = 2.0 + std::sin(i);
    }
    a.mean = Eigen::VectorXd::Zero(40);
    b.mean = Eigen::VectorXd::Constant(40, 0.5);
    a.cov = q * x.asDiagonal() * q.transpose();
    b.cov = q * y.asDiagonal() * q.transpose();
    const double expected = 40 * 0.25 + x.sum() + y.sum() - 2.0 * x.cwiseProduct(y).cwiseSqrt().sum();
    EXPECT_NEAR(frechet_gaussian_distance(a, b), expected, 1e-8 * expected);
    EXPECT_NEAR(frechet_gaussian_distance(b, a), expected, 1e-8 * expected);
  }
  // Rank-deficient sample covariances (2 samples in 50 dims) stay finite and >= 0, and a
  // set against itself is 0.
  std::mt19937 rng(2);
  std::normal_distribution<double> n;
  Eigen::MatrixXd rows(2, 50);
  for (int i = 0; i < rows.size(); ++i) rows(i) = n(rng);
  Gaussian g = fit_gaussian(rows);
  EXPECT_NEAR(frechet_gaussian_distance(g, g), 0.0, 1e-9);
  Eigen::MatrixXd big(400, 50);
  for (int i = 0; i < big.size(); ++i) big(i) = n(rng);
  const double d = frechet_gaussian_distance(g, fit_gaussian(big));
  EXPECT_TRUE(std::isfinite(d));
  EXPECT_GT(d, 0);
  EXPECT_THROW(fit_gaussian(Eigen::MatrixXd(1, 3)), Error);
}

TEST(Metrics, DiscreteFrechetAndApdOnHandComputedCases) {
  Eigen::MatrixXd a(3, 1), b(2, 1);
  a << 0, 1, 2;
  b << 0, 2;
  EXPECT_NEAR(discrete_frechet(a, b), 1.0, 1e-12);
  EXPECT_NEAR(discrete_frechet(a, a), 0.0, 1e-12);
  Eigen::MatrixXd c(2, 2), d(2, 2);
  c << 0, 0, 3, 0;
  d << 0, 4, 3, 4;
  EXPECT_NEAR(discrete_frechet(c, d), 4.0, 1e-12);
  std::vector<Eigen::VectorXd> v = {Eigen::VectorXd::Constant(1, 0), Eigen::VectorXd::Constant(1, 1),
                                    Eigen::VectorXd::Constant(1, 3)};
  EXPECT_NEAR(apd_vectors(v), 2.0, 1e-12);  // (1 + 3 + 2) / 3
  EXPECT_NEAR(apd_sequences({a, b, a}), (1.0 + 0.0 + 1.0) / 3, 1e-12);
  EXPECT_EQ(apd_vectors({v[0]}), 0.0);
}

}  // namespace
}  // namespace waymark

namespace waymark {
namespace {

// The one success rule (metrics.md): root within 30 cm of the anchor (floor plane) at the
// middle of the interaction, weight peaking above 0.7 and, when the motion leaves, back
// below 0.3 at the end.
TEST(Metrics, InteractionOutcomeIsTheSuccessRuleOfMetricsMd) {
  std::vector<Root> roots(90);
  std::vector<ActionWeights> actions(90, ActionWeights{0, 1, 0, 0, 0});
  for (int t = 30; t < 60; ++t) actions[static_cast<std::size_t>(t)] = {0, 0, 0, 1, 0};
  for (std::size_t t = 0; t < roots.size(); ++t) roots[t].position = {0.25, 0.0};  // 25 cm off at the seat
  const AnchorGoal anchor{Eigen::Vector2d(0, 0), 0.0};
  InteractionOutcome o = interaction_outcome(roots, actions, anchor);
  ASSERT_TRUE(o.goal.has_value());
  EXPECT_EQ(o.goal->frame, 45u);
  EXPECT_NEAR(o.goal->pe_cm, 25.0, 1e-9);
  EXPECT_DOUBLE_EQ(o.peak, 1.0);
  EXPECT_DOUBLE_EQ(o.last, 0.0);
  EXPECT_TRUE(o.success);
  // 35 cm off: not a success, though the weights are.
  for (auto& r : roots) r.position = {0.0, 0.35};
  EXPECT_FALSE(interaction_outcome(roots, actions, anchor).success);
  // Still seated at the end: fails when the task leaves, succeeds when it ends seated.
  for (auto& r : roots) r.position = {0.0, 0.1};
  for (int t = 60; t < 90; ++t) actions[static_cast<std::size_t>(t)] = {0, 0, 0, 1, 0};
  EXPECT_FALSE(interaction_outcome(roots, actions, anchor, true).success);
  EXPECT_TRUE(interaction_outcome(roots, actions, anchor, false).success);
  // No anchor: the weights alone; no interaction at all: no goal error and no success.
  EXPECT_TRUE(interaction_outcome(roots, actions, std::nullopt, false).success);
  const std::vector<ActionWeights> walking(90, ActionWeights{0, 1, 0, 0, 0});
  o = interaction_outcome(roots, walking, anchor);
  EXPECT_FALSE(o.goal.has_value());
  EXPECT_FALSE(o.success);
}

}  // namespace
}  // namespace waymark
