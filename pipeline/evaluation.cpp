#include "pipeline/evaluation.h"

#include <functional>
#include <map>
#include <set>

#include "core/error.h"
#include "core/parallel.h"
#include "motion/bvh.h"
#include "motion/dataset.h"
#include "motion/metrics.h"
#include "motion/representation.h"
#include "motion/skeleton.h"

namespace waymark {
namespace fs = std::filesystem;

namespace {

struct TakeEval {
  std::string input;  // the input it answers, for APD: object name @ start (load_set)
  std::vector<GlobalPose> poses;
  std::vector<Root> roots;
  std::vector<ActionWeights> actions;
  std::optional<InteractionGoal> goal;
  double fps = 30;
};

struct SetData {
  std::vector<TakeEval> takes;
  Eigen::MatrixXd fd_rows;
  std::vector<int> fd_take;  // take of each FD row
  std::vector<MotionPhase> fd_phase;  // phase of each FD row
};

SetData load_set(const fs::path& dir, const EvalOptions& opt,
                 std::vector<std::pair<std::string, std::string>>* skipped) {
  DatasetRead r = read_dataset(dir, bvh_import_options(opt.bvh_units, opt.joint_map));
  for (auto& s : r.skipped) skipped->push_back(s);
  SetData set;
  set.takes.resize(r.takes.size());
  parallel_chunks(r.takes.size(), opt.threads, [&](std::size_t b, std::size_t e, int) {
    for (std::size_t i = b; i < e; ++i) {
      TakeEval& t = set.takes[i];
      t.input = r.takes[i].object ? r.takes[i].object->name : "";
      t.poses = forward_kinematics(r.takes[i].clip);
      t.fps = r.takes[i].clip.fps;
      t.roots = roots_of(t.poses);
      // The input a take answers, for APD: its object and where the motion starts (a generated
      // motion's first frame is the scene's start). Two scenes with an object of the same name
      // (a sofa in each) are two inputs.
      if (!t.roots.empty())
        t.input += "@" + std::to_string(std::lround(t.roots.front().position.x() * 100)) + "," +
                    std::to_string(std::lround(t.roots.front().position.y() * 100));
      t.actions = r.takes[i].actions;
      t.goal = r.takes[i].goal;
      // Evaluate the valid frames only.
      int vb = static_cast<int>(t.poses.size()), ve = 0;
      for (const auto& [a, bb] : r.takes[i].valid) {
        vb = std::min(vb, a);
        ve = std::max(ve, bb);
      }
      if (ve > vb) {
        auto cut = [&](auto& v) {
          v = std::vector<typename std::decay_t<decltype(v)>::value_type>(v.begin() + vb, v.begin() + ve);
        };
        cut(t.poses);
        cut(t.roots);
        cut(t.actions);
      }
    }
  });
  std::size_t rows = 0;
  for (const auto& t : set.takes)
    rows += (t.poses.size() + static_cast<std::size_t>(opt.fd_stride) - 1) / static_cast<std::size_t>(opt.fd_stride);
  set.fd_rows.resize(static_cast<Eigen::Index>(rows), kFdDim);
  Eigen::Index row = 0;
  for (std::size_t i = 0; i < set.takes.size(); ++i) {
    const auto& t = set.takes[i];
    const std::vector<MotionPhase> phases = motion_phases(t.actions, t.poses.size());
    for (std::size_t f = 0; f < t.poses.size(); f += static_cast<std::size_t>(opt.fd_stride)) {
      set.fd_rows.row(row++) = fd_feature(t.poses, t.roots, f).transpose();
      set.fd_take.push_back(static_cast<int>(i));
      set.fd_phase.push_back(phases[f]);
    }
  }
  return set;
}

// Everything but FD, which evaluate() computes with the others in parallel.
MotionSetMetrics metrics_of(const SetData& s) {
  MotionSetMetrics m;
  m.takes = s.takes.size();
  double slide_sum = 0;
  std::size_t success = 0;
  std::map<std::string, std::vector<const TakeEval*>> groups;
  for (const auto& t : s.takes) {
    m.frames += t.poses.size();
    std::size_t n = 0;
    const double fs_cm = foot_sliding_cm(t.poses, t.fps, &n);
    slide_sum += fs_cm * static_cast<double>(n);
    m.sliding_frames += n;
    std::optional<AnchorGoal> anchor;
    if (t.goal) anchor = AnchorGoal{Eigen::Vector2d(t.goal->position.x(), t.goal->position.z()), t.goal->facing_deg};
    const InteractionOutcome out = interaction_outcome(t.roots, t.actions, anchor);
    if (out.goal) {
      m.pe_cm += out.goal->pe_cm;
      m.re_deg += out.goal->re_deg;
      ++m.goal_takes;
    }
    if (out.success) {
      ++success;
      groups[t.input].push_back(&t);
    }
  }
  m.foot_sliding_cm = m.sliding_frames ? slide_sum / static_cast<double>(m.sliding_frames) : 0.0;
  if (m.goal_takes) {
    m.pe_cm /= static_cast<double>(m.goal_takes);
    m.re_deg /= static_cast<double>(m.goal_takes);
  }
  m.success_rate = m.takes ? static_cast<double>(success) / static_cast<double>(m.takes) : 0.0;
  // APD over successful takes of the same input (object and start), averaged over groups.
  double am = 0, at = 0, ap = 0;
  for (const auto& [obj, ts] : groups) {
    if (ts.size() < 2) continue;
    std::vector<Eigen::MatrixXd> ms, tr;
    std::vector<Eigen::VectorXd> ps;
    for (const TakeEval* t : ts) {
      ms.push_back(apd_motion_sequence(t->poses, t->roots));
      tr.push_back(apd_trajectory_sequence(t->roots));
      const std::size_t f = interaction_frame(t->actions).value_or(0);
      ps.push_back(pose_rotations_6d(t->poses[f], t->roots[f]));
    }
    am += apd_sequences(ms);
    at += apd_sequences(tr);
    ap += apd_vectors(ps);
    ++m.apd_groups;
  }
  if (m.apd_groups) {
    m.apd_motion = am / static_cast<double>(m.apd_groups);
    m.apd_trajectory = at / static_cast<double>(m.apd_groups);
    m.apd_pose = ap / static_cast<double>(m.apd_groups);
  }
  return m;
}

// Σ of the columns' unbiased variances: the trace of their covariance, without forming it.
double total_variance(const Eigen::MatrixXd& rows, const std::vector<Eigen::Index>& cols) {
  if (rows.rows() < 2) return 0;
  double s = 0;
  for (Eigen::Index c : cols) {
    const auto col = rows.col(c).array();
    s += (col - col.mean()).square().sum() / static_cast<double>(rows.rows() - 1);
  }
  return s;
}

// The feature columns of each FdPart (motion/representation.cpp, fd_feature).
std::vector<std::pair<std::string, std::vector<Eigen::Index>>> fd_part_columns() {
  std::vector<std::pair<std::string, std::vector<Eigen::Index>>> parts = {
      {"trajectory", {}}, {"pelvis", {}}, {"legs", {}}, {"upper body", {}}};
  const std::set<int> legs = {kLeftHip, kRightHip, kLeftKnee, kRightKnee, kLeftAnkle, kRightAnkle, kLeftFoot, kRightFoot};
  for (int k = 0; k < kWindowSamples; ++k) {
    const Eigen::Index base = 135 * k;
    for (int c = 0; c < 3; ++c) parts[1].second.push_back(base + c);
    for (int j = 0; j < kJoints; ++j)
      for (int c = 0; c < 6; ++c) parts[legs.count(j) ? 2 : 3].second.push_back(base + 3 + 6 * j + c);
    for (int c = 0; c < 4; ++c) parts[0].second.push_back(135 * kWindowSamples + 4 * k + c);
  }
  return parts;
}

// The rows of `rows` whose index satisfies `keep`.
Eigen::MatrixXd rows_where(const Eigen::MatrixXd& rows, const std::function<bool(Eigen::Index)>& keep) {
  std::vector<Eigen::Index> idx;
  for (Eigen::Index r = 0; r < rows.rows(); ++r)
    if (keep(r)) idx.push_back(r);
  Eigen::MatrixXd out(static_cast<Eigen::Index>(idx.size()), rows.cols());
  for (std::size_t i = 0; i < idx.size(); ++i) out.row(static_cast<Eigen::Index>(i)) = rows.row(idx[i]);
  return out;
}

Eigen::MatrixXd columns_of(const Eigen::MatrixXd& rows, const std::vector<Eigen::Index>& cols) {
  Eigen::MatrixXd out(rows.rows(), static_cast<Eigen::Index>(cols.size()));
  for (std::size_t c = 0; c < cols.size(); ++c) out.col(static_cast<Eigen::Index>(c)) = rows.col(cols[c]);
  return out;
}

}  // namespace

EvalReport evaluate(const fs::path& reference, const fs::path& generated, const EvalOptions& opt) {
  if (opt.fd_stride < 1) throw Error("eval: the FD stride must be at least 1");
  std::error_code ec;
  for (const fs::path& d : {reference, generated})
    if (!fs::is_directory(d, ec)) throw Error(d.string() + ": not a dataset folder");
  EvalReport rep;
  auto stage = [&](const std::string& l) {
    if (opt.progress) opt.progress("eval: " + l);
  };
  stage("reading the reference " + reference.string());
  SetData ref = load_set(reference, opt, &rep.skipped);
  if (ref.fd_rows.rows() < 2) throw Error(reference.string() + ": too few frames for FD statistics");
  const bool same = fs::equivalent(reference, generated, ec);
  if (!same) stage("reading the generated motions " + generated.string());
  SetData gen = same ? ref : load_set(generated, opt, &rep.skipped);
  stage("metrics of " + std::to_string(ref.takes.size()) + " + " + std::to_string(gen.takes.size()) + " takes");
  rep.reference = metrics_of(ref);
  rep.generated = same ? rep.reference : metrics_of(gen);
  // The FDs (each an O(n³) solve at up to 1,807 dimensions, most of eval's time), one task each
  // on the threads: each set against the reference, the floor (the even takes against the odd
  // takes of the reference) and both by part.
  std::vector<std::function<void()>> fds;
  // (The reference against itself is 0.)
  const Gaussian g = fit_gaussian(ref.fd_rows);
  rep.reference.fd = 0.0;
  if (!same)
    fds.push_back([&] {
      const Gaussian fit = fit_gaussian(gen.fd_rows);
      rep.generated.fd = frechet_gaussian_distance(fit, g);
      rep.generated.fd_mean = (fit.mean - g.mean).squaredNorm();
    });
  auto ref_take_odd = [&](Eigen::Index r) { return ref.fd_take[static_cast<std::size_t>(r)] % 2 == 1; };
  const Eigen::MatrixXd a = rows_where(ref.fd_rows, [&](Eigen::Index r) { return !ref_take_odd(r); }),
                        b = rows_where(ref.fd_rows, ref_take_odd);
  if (a.rows() > 1 && b.rows() > 1) {
    fds.push_back([&] { rep.fd_reference_halves = frechet_gaussian_distance(fit_gaussian(a), fit_gaussian(b)); });
    const auto parts = fd_part_columns();
    rep.fd_parts.resize(parts.size());
    for (std::size_t p = 0; p < parts.size(); ++p) {
      rep.fd_parts[p].name = parts[p].first;
      rep.fd_parts[p].dims = static_cast<int>(parts[p].second.size());
      const std::vector<Eigen::Index> cols = parts[p].second;
      rep.fd_parts[p].generated_variance = total_variance(gen.fd_rows, cols);
      rep.fd_parts[p].reference_variance = total_variance(ref.fd_rows, cols);
      if (!same)  // a set against itself: 0, as the whole
        fds.push_back([&, p, cols] {
          const Gaussian fit = fit_gaussian(columns_of(gen.fd_rows, cols)), r = fit_gaussian(columns_of(ref.fd_rows, cols));
          rep.fd_parts[p].generated = frechet_gaussian_distance(fit, r);
          rep.fd_parts[p].generated_mean = (fit.mean - r.mean).squaredNorm();
        });
      fds.push_back([&, p, cols] {
        rep.fd_parts[p].reference_halves =
            frechet_gaussian_distance(fit_gaussian(columns_of(a, cols)), fit_gaussian(columns_of(b, cols)));
      });
    }
  }
  // By phase: each set's rows of the phase against the reference's of the same phase.
  rep.fd_phases.resize(kMotionPhases);
  std::vector<Eigen::MatrixXd> gen_ph(kMotionPhases), ref_ph(kMotionPhases), even_ph(kMotionPhases),
      odd_ph(kMotionPhases);
  for (int p = 0; p < kMotionPhases; ++p) {
    const auto ph = static_cast<MotionPhase>(p);
    FdPhase& out = rep.fd_phases[static_cast<std::size_t>(p)];
    out.name = phase_name(ph);
    auto is = [ph](const SetData& s) {
      return [&s, ph](Eigen::Index r) { return s.fd_phase[static_cast<std::size_t>(r)] == ph; };
    };
    gen_ph[p] = rows_where(gen.fd_rows, is(gen));
    ref_ph[p] = rows_where(ref.fd_rows, is(ref));
    even_ph[p] = rows_where(ref.fd_rows, [&](Eigen::Index r) { return is(ref)(r) && !ref_take_odd(r); });
    odd_ph[p] = rows_where(ref.fd_rows, [&](Eigen::Index r) { return is(ref)(r) && ref_take_odd(r); });
    out.generated_rows = static_cast<std::size_t>(gen_ph[p].rows());
    out.reference_rows = static_cast<std::size_t>(ref_ph[p].rows());
    if (!same && gen_ph[p].rows() > 1 && ref_ph[p].rows() > 1)
      fds.push_back([&, p] {
        rep.fd_phases[static_cast<std::size_t>(p)].generated =
            frechet_gaussian_distance(fit_gaussian(gen_ph[p]), fit_gaussian(ref_ph[p]));
      });
    if (even_ph[p].rows() > 1 && odd_ph[p].rows() > 1)
      fds.push_back([&, p] {
        rep.fd_phases[static_cast<std::size_t>(p)].reference_halves =
            frechet_gaussian_distance(fit_gaussian(even_ph[p]), fit_gaussian(odd_ph[p]));
      });
  }
  stage("FD: " + std::to_string(fds.size()) + " distances between Gaussians of up to " + std::to_string(kFdDim) +
        " dimensions");
  parallel_interleaved(fds.size(), opt.threads, [&](std::size_t i, int) { fds[i](); });
  return rep;
}

}  // namespace waymark
