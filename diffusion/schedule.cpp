#include "diffusion/schedule.h"

#include <algorithm>
#include <cmath>

#include "core/error.h"
#include "core/parallel.h"
#include "diffusion/rng.h"

namespace waymark {

NoiseSchedule NoiseSchedule::cosine(int steps, double s, double max_beta) {
  if (steps < 2) throw Error("noise schedule: need at least 2 steps");
  NoiseSchedule n;
  n.steps = steps;
  auto f = [&](double t) {
    const double c = std::cos((t / steps + s) / (1 + s) * M_PI / 2);
    return c * c;
  };
  double prev = 1.0;
  for (int t = 0; t < steps; ++t) {
    // β_t = 1 − ᾱ(t+1)/ᾱ(t) on the continuous curve, clipped; ᾱ from the clipped βs.
    const double beta = std::min(1.0 - f(t + 1) / f(t), max_beta);
    n.beta.push_back(beta);
    prev *= 1.0 - beta;
    n.alpha_bar.push_back(prev);
  }
  return n;
}

std::vector<int> ddim_timesteps(int train_steps, int sample_steps, double spacing) {
  if (sample_steps < 1 || sample_steps > train_steps)
    throw Error("DDIM steps must be between 1 and " + std::to_string(train_steps));
  if (!(spacing >= 1.0 && spacing <= 8.0)) throw Error("DDIM timestep spacing must be between 1 and 8");
  if (sample_steps == 1) return {train_steps - 1};
  std::vector<int> ts;
  for (int k = 0; k < sample_steps; ++k) {
    const double u = 1.0 - static_cast<double>(k) / (sample_steps - 1);
    ts.push_back(static_cast<int>(std::lround((train_steps - 1) * (spacing == 1.0 ? u : std::pow(u, spacing)))));
  }
  // Rounding can give equal neighbours near 0 when spacing > 1: each step at least one
  // above the next (the last is 0, the first T − 1 ≥ K − 1, so the order holds to the top).
  for (int k = sample_steps - 2; k >= 0; --k) ts[k] = std::max(ts[k], ts[k + 1] + 1);
  return ts;
}

RowMatrix ddim_sample(const Denoiser& model, const NoiseSchedule& sch, Eigen::Index rows, Eigen::Index cols,
                      const std::vector<std::uint64_t>& sample_ids, const DdimOptions& opt, const X0Hook& hook) {
  if (sample_ids.empty() || rows % static_cast<Eigen::Index>(sample_ids.size()) != 0)
    throw Error("ddim_sample: rows must be a multiple of the number of samples");
  const Eigen::Index per = rows / static_cast<Eigen::Index>(sample_ids.size());
  // Element i of a sample's block is value i of its stream (fill_normals); samples fill in
  // parallel, each writing its own rows, so the values never depend on threads.
  auto noise = [&](RowMatrix& z, std::uint64_t step) {
    const auto n = static_cast<std::uint64_t>(per * cols);
    parallel_interleaved(sample_ids.size(), sample_ids.size() > 1 ? opt.threads : 1, [&](std::size_t s, int) {
      fill_normals(opt.seed, noise_stream(sample_ids[s], step), z.data() + static_cast<Eigen::Index>(s) * per * cols, n);
    });
  };
  RowMatrix x(rows, cols), z(rows, cols);
  noise(x, 0);  // step 0 of the stream: the initial noise
  const std::vector<int> ts = ddim_timesteps(sch.steps, opt.steps, opt.spacing);
  for (std::size_t k = 0; k < ts.size(); ++k) {
    const int t = ts[k];
    RowMatrix x0 = model(x, t);
    if (x0.rows() != rows || x0.cols() != cols) throw Error("ddim_sample: the model returned the wrong shape");
    if (opt.clamp) x0 = x0.cwiseMax(-1.0f).cwiseMin(1.0f);
    const RowMatrix predicted = hook && opt.eps_from_prediction ? x0 : RowMatrix();
    if (hook) hook(x0, t);
    if (k + 1 == ts.size()) return x0;
    const int tp = ts[k + 1];
    const double ab = sch.alpha_bar[static_cast<std::size_t>(t)], abp = sch.alpha_bar[static_cast<std::size_t>(tp)];
    const double sigma = opt.eta * std::sqrt((1 - abp) / (1 - ab)) * std::sqrt(std::max(0.0, 1 - ab / abp));
    const double c_eps = std::sqrt(std::max(0.0, 1 - abp - sigma * sigma));
    // ε̂ from x_t and the network's x̂₀ (or the hooked one), then
    // x_{t'} = √ᾱ' x̂₀ + √(1 − ᾱ' − σ²) ε̂ + σ z with the hooked x̂₀.
    const RowMatrix& x0_eps = predicted.size() ? predicted : x0;
    const RowMatrix eps = (x - static_cast<float>(std::sqrt(ab)) * x0_eps) / static_cast<float>(std::sqrt(1 - ab));
    noise(z, static_cast<std::uint64_t>(k + 1));
    x = static_cast<float>(std::sqrt(abp)) * x0 + static_cast<float>(c_eps) * eps + static_cast<float>(sigma) * z;
  }
  return x;
}

void blend_towards(RowMatrix& x0, const RowMatrix& guide, const RowMatrix& mask, double s) {
  if (guide.rows() != x0.rows() || guide.cols() != x0.cols() || mask.rows() != x0.rows() || mask.cols() != x0.cols())
    throw Error("blend_towards: shapes differ");
  for (Eigen::Index i = 0; i < x0.size(); ++i)
    if (mask.data()[i] != 0) x0.data()[i] = static_cast<float>(s * x0.data()[i] + (1 - s) * guide.data()[i]);
}

}  // namespace waymark
