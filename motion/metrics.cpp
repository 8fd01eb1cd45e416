#include "motion/metrics.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>

#include "core/error.h"

namespace waymark {

double standing_pelvis_height(const std::vector<GlobalPose>& poses) {
  if (poses.empty()) return 0.0;
  std::vector<double> heights;
  heights.reserve(poses.size());
  for (const auto& p : poses) heights.push_back(p.position[kPelvis].y());
  const std::size_t k = (heights.size() - 1) * 9 / 10;
  std::nth_element(heights.begin(), heights.begin() + static_cast<std::ptrdiff_t>(k), heights.end());
  return heights[k];
}

std::vector<char> walking_frames(const std::vector<GlobalPose>& poses, double fps) {
  std::vector<char> walk(poses.size(), 0);
  if (poses.size() < 2) return walk;
  const double standing = standing_pelvis_height(poses);
  for (std::size_t t = 1; t < poses.size(); ++t) {
    const Eigen::Vector3d& a = poses[t - 1].position[kPelvis];
    const Eigen::Vector3d& b = poses[t].position[kPelvis];
    const double speed = std::hypot(b.x() - a.x(), b.z() - a.z()) * fps;
    walk[t] = std::abs(b.y() - standing) <= kWalkHeightBand && speed > kWalkSpeed;
  }
  return walk;
}

double foot_slide_cm(const std::vector<GlobalPose>& poses, std::size_t t) {
  if (t == 0 || t >= poses.size()) return 0.0;
  const std::size_t foot =
      poses[t].position[kLeftFoot].y() <= poses[t].position[kRightFoot].y() ? kLeftFoot : kRightFoot;
  const Eigen::Vector3d d = poses[t].position[foot] - poses[t - 1].position[foot];
  return std::hypot(d.x(), d.z()) * 100.0;
}

double foot_sliding_cm(const std::vector<GlobalPose>& poses, double fps, std::size_t* frames) {
  const std::vector<char> walk = walking_frames(poses, fps);
  double sum = 0;
  std::size_t n = 0;
  for (std::size_t t = 1; t < poses.size(); ++t) {
    if (!walk[t]) continue;
    sum += foot_slide_cm(poses, t);
    ++n;
  }
  if (frames) *frames = n;
  return n ? sum / static_cast<double>(n) : 0.0;
}

namespace {
double interaction_weight(const ActionWeights& w) { return w[kSit] + w[kLie]; }
}  // namespace

std::optional<std::size_t> interaction_frame(const std::vector<ActionWeights>& actions) {
  double mx = 0;
  for (const auto& w : actions) mx = std::max(mx, interaction_weight(w));
  if (mx <= 0) return std::nullopt;
  std::vector<std::size_t> frames;
  for (std::size_t t = 0; t < actions.size(); ++t)
    if (interaction_weight(actions[t]) >= 0.9 * mx) frames.push_back(t);
  return frames[frames.size() / 2];
}

std::optional<GoalError> goal_error(const std::vector<Root>& roots, const std::vector<ActionWeights>& actions,
                                    const Eigen::Vector2d& anchor_xz, double anchor_facing_deg) {
  auto t = interaction_frame(actions);
  if (!t || *t >= roots.size()) return std::nullopt;
  GoalError e;
  e.frame = *t;
  e.pe_cm = (roots[*t].position - anchor_xz).norm() * 100.0;
  double d = std::fmod(std::abs(roots[*t].facing_deg() - anchor_facing_deg), 360.0);
  e.re_deg = d > 180 ? 360 - d : d;
  return e;
}

bool interaction_succeeded(const std::vector<ActionWeights>& actions) {
  if (actions.empty()) return false;
  double mx = 0;
  for (const auto& w : actions) mx = std::max(mx, interaction_weight(w));
  return mx > 0.7 && interaction_weight(actions.back()) < 0.3;
}

InteractionOutcome interaction_outcome(const std::vector<Root>& roots, const std::vector<ActionWeights>& actions,
                                       const std::optional<AnchorGoal>& anchor, bool leaves) {
  InteractionOutcome o;
  for (const auto& w : actions) {
    o.peak = std::max(o.peak, interaction_weight(w));
    o.last = interaction_weight(w);
  }
  if (anchor) o.goal = goal_error(roots, actions, anchor->position, anchor->facing_deg);
  const bool weights = !actions.empty() && o.peak > 0.7 && (!leaves || o.last < 0.3);
  o.success = weights && (!anchor || (o.goal && o.goal->pe_cm < kSuccessRadiusCm));
  return o;
}

const char* phase_name(MotionPhase p) {
  switch (p) {
    case MotionPhase::Approach: return "approach";
    case MotionPhase::Interaction: return "interaction";
    case MotionPhase::Leaving: return "leaving";
  }
  return "";
}

std::vector<MotionPhase> motion_phases(const std::vector<ActionWeights>& actions, std::size_t frames) {
  std::vector<MotionPhase> out(frames, MotionPhase::Approach);
  const std::size_t n = std::min(frames, actions.size());
  double mx = 0;
  for (std::size_t t = 0; t < n; ++t) mx = std::max(mx, interaction_weight(actions[t]));
  if (mx <= 0) return out;
  std::size_t first = n, last = 0;
  for (std::size_t t = 0; t < n; ++t)
    if (interaction_weight(actions[t]) >= 0.5 * mx) {
      first = std::min(first, t);
      last = t;
    }
  for (std::size_t t = first; t < frames; ++t) out[t] = t <= last ? MotionPhase::Interaction : MotionPhase::Leaving;
  return out;
}

Gaussian fit_gaussian(const Eigen::MatrixXd& rows) {
  if (rows.rows() < 2) throw Error("fit_gaussian: need at least two samples");
  Gaussian g;
  g.count = static_cast<std::size_t>(rows.rows());
  g.mean = rows.colwise().mean().transpose();
  const Eigen::MatrixXd c = rows.rowwise() - g.mean.transpose();
  g.cov = (c.transpose() * c) / static_cast<double>(rows.rows() - 1);
  return g;
}

double frechet_gaussian_distance(const Gaussian& a, const Gaussian& b) {
  if (a.mean.size() != b.mean.size()) throw Error("frechet_gaussian_distance: dimensions differ");
  // tr sqrt(Σa Σb) is the sum of the square roots of the eigenvalues of Σa Σb, which are those
  // of the symmetric Wᵀ Σb W for any factor Σa = W Wᵀ. W from a pivoted LDLᵀ (Σa = Pᵀ L D Lᵀ P,
  // W = Pᵀ L D^½, D clamped at 0: Σa is only semidefinite where a feature never varies) instead
  // of sqrt(Σa) by a full eigendecomposition: one eigenvalue-only solve in all, 4.8 times
  // faster at FD's 1,807 dimensions (10.7 → 2.2 s for 2,500 rows each, 2-core AMD EPYC),
  // equal to 2e-12 relative (1e-8 where Σa is rank-deficient, closer to 0 for a set against
  // itself).
  const Eigen::LDLT<Eigen::MatrixXd> ldlt(0.5 * (a.cov + a.cov.transpose()));
  // Wᵀ Σb W = D^½ Lᵀ (P Σb Pᵀ) L D^½, the products by the triangular L.
  const Eigen::MatrixXd l = ldlt.matrixL();
  const Eigen::VectorXd d = ldlt.vectorD().cwiseMax(0.0).cwiseSqrt();
  const Eigen::MatrixXd rows = ldlt.transpositionsP() * b.cov;               // P Σb
  const Eigen::MatrixXd pb = ldlt.transpositionsP() * rows.transpose();      // P Σb Pᵀ (Σb symmetric)
  const Eigen::MatrixXd x = pb * l.triangularView<Eigen::Lower>();
  const Eigen::MatrixXd m = d.asDiagonal() * (l.transpose().triangularView<Eigen::Upper>() * x) * d.asDiagonal();
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(0.5 * (m + m.transpose()), Eigen::EigenvaluesOnly);
  const double tr_sqrt = es.eigenvalues().cwiseMax(0.0).cwiseSqrt().sum();
  const double dist = (a.mean - b.mean).squaredNorm() + a.cov.trace() + b.cov.trace() - 2.0 * tr_sqrt;
  return std::max(0.0, dist);
}

double discrete_frechet(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  const Eigen::Index n = a.rows(), m = b.rows();
  if (n == 0 || m == 0) throw Error("discrete_frechet: empty sequence");
  if (a.cols() != b.cols()) throw Error("discrete_frechet: point dimensions differ");
  std::vector<double> prev(static_cast<std::size_t>(m)), cur(static_cast<std::size_t>(m));
  for (Eigen::Index i = 0; i < n; ++i) {
    for (Eigen::Index j = 0; j < m; ++j) {
      const double d = (a.row(i) - b.row(j)).norm();
      double best;
      if (i == 0 && j == 0)
        best = d;
      else if (i == 0)
        best = std::max(cur[static_cast<std::size_t>(j - 1)], d);
      else if (j == 0)
        best = std::max(prev[0], d);
      else
        best = std::max(std::min({prev[static_cast<std::size_t>(j)], prev[static_cast<std::size_t>(j - 1)],
                                  cur[static_cast<std::size_t>(j - 1)]}),
                        d);
      cur[static_cast<std::size_t>(j)] = best;
    }
    std::swap(prev, cur);
  }
  return prev[static_cast<std::size_t>(m - 1)];
}

Eigen::VectorXd pose_rotations_6d(const GlobalPose& pose, const Root& root) {
  Eigen::VectorXd v(6 * kJoints);
  for (int j = 0; j < kJoints; ++j) {
    const Eigen::Matrix3d& r = pose.rotation[static_cast<std::size_t>(j)];
    v.segment<3>(6 * j) = dir_to_root_frame(root, r.col(2));
    v.segment<3>(6 * j + 3) = dir_to_root_frame(root, r.col(1));
  }
  return v;
}

Eigen::MatrixXd apd_motion_sequence(const std::vector<GlobalPose>& poses, const std::vector<Root>& roots, int stride) {
  const std::size_t n = (poses.size() + static_cast<std::size_t>(stride) - 1) / static_cast<std::size_t>(stride);
  Eigen::MatrixXd m(static_cast<Eigen::Index>(n), 1 + 6 * kJoints);
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t t = i * static_cast<std::size_t>(stride);
    m(static_cast<Eigen::Index>(i), 0) = poses[t].position[kPelvis].y();
    m.row(static_cast<Eigen::Index>(i)).tail(6 * kJoints) = pose_rotations_6d(poses[t], roots[t]).transpose();
  }
  return m;
}

Eigen::MatrixXd apd_trajectory_sequence(const std::vector<Root>& roots, int stride) {
  const std::size_t n = (roots.size() + static_cast<std::size_t>(stride) - 1) / static_cast<std::size_t>(stride);
  Eigen::MatrixXd m(static_cast<Eigen::Index>(n), 2);
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector4d r = relative_root(roots.front(), roots[i * static_cast<std::size_t>(stride)]);
    m(static_cast<Eigen::Index>(i), 0) = r[0] * 100.0;
    m(static_cast<Eigen::Index>(i), 1) = r[1] * 100.0;
  }
  return m;
}

double apd_sequences(const std::vector<Eigen::MatrixXd>& s) {
  double sum = 0;
  std::size_t n = 0;
  for (std::size_t i = 0; i < s.size(); ++i)
    for (std::size_t j = i + 1; j < s.size(); ++j) {
      sum += discrete_frechet(s[i], s[j]);
      ++n;
    }
  return n ? sum / static_cast<double>(n) : 0.0;
}

double apd_vectors(const std::vector<Eigen::VectorXd>& v) {
  double sum = 0;
  std::size_t n = 0;
  for (std::size_t i = 0; i < v.size(); ++i)
    for (std::size_t j = i + 1; j < v.size(); ++j) {
      sum += (v[i] - v[j]).norm();
      ++n;
    }
  return n ? sum / static_cast<double>(n) : 0.0;
}

}  // namespace waymark
