#include "diffusion/schedule.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include <cmath>
#include <set>

#include "core/error.h"
#include "diffusion/rng.h"

namespace waymark {
namespace {

TEST(Schedule, CosineMatchesItsFormulaAndClipsBeta) {
  NoiseSchedule s = NoiseSchedule::cosine(1000);
  ASSERT_EQ(s.beta.size(), 1000u);
  auto f = [](double t) {
    const double c = std::cos((t / 1000 + 0.008) / 1.008 * M_PI / 2);
    return c * c;
  };
  // Away from the clip, ᾱ_t = f(t + 1) / f(0).
  for (int t : {0, 10, 250, 500, 900})
    EXPECT_NEAR(s.alpha_bar[static_cast<std::size_t>(t)], f(t + 1) / f(0), 1e-9) << t;
  EXPECT_NEAR(s.beta.back(), 0.999, 1e-12);  // the last step is clipped
  for (std::size_t t = 1; t < s.alpha_bar.size(); ++t) EXPECT_LT(s.alpha_bar[t], s.alpha_bar[t - 1]);
  EXPECT_GT(s.alpha_bar[0], 0.9999);
  EXPECT_LT(s.alpha_bar.back(), 1e-6);
  EXPECT_THROW(NoiseSchedule::cosine(1), Error);
}

TEST(Schedule, DdimTimestepsSpanTheSchedule) {
  EXPECT_EQ(ddim_timesteps(1000, 4), (std::vector<int>{999, 666, 333, 0}));
  EXPECT_EQ(ddim_timesteps(1000, 1), (std::vector<int>{999}));
  std::vector<int> t = ddim_timesteps(1000, 250);
  EXPECT_EQ(t.size(), 250u);
  EXPECT_EQ(t.front(), 999);
  EXPECT_EQ(t.back(), 0);
  EXPECT_EQ(std::set<int>(t.begin(), t.end()).size(), 250u);
  EXPECT_THROW(ddim_timesteps(1000, 0), Error);
  EXPECT_THROW(ddim_timesteps(10, 11), Error);
}

TEST(Schedule, DdimTimestepSpacingPutsStepsAtLowNoiseAndKeepsThemDistinct) {
  EXPECT_EQ(ddim_timesteps(1000, 4, 1.0), ddim_timesteps(1000, 4));
  // 999 · (2/3)² = 444, 999 · (1/3)² = 111.
  EXPECT_EQ(ddim_timesteps(1000, 4, 2.0), (std::vector<int>{999, 444, 111, 0}));
  const std::vector<int> t = ddim_timesteps(1000, 10, 2.0);
  EXPECT_EQ(t, (std::vector<int>{999, 789, 604, 444, 308, 197, 111, 49, 12, 0}));
  // Near 0 rounding gives equal values (999 · (1/19)⁴ < 0.5): each step stays one above the next.
  for (double p : {3.0, 4.0, 8.0}) {
    const std::vector<int> u = ddim_timesteps(20, 20, p);
    ASSERT_EQ(u.size(), 20u) << p;
    EXPECT_EQ(u.front(), 19) << p;
    EXPECT_EQ(u.back(), 0) << p;
    for (std::size_t k = 1; k < u.size(); ++k) EXPECT_LT(u[k], u[k - 1]) << p << " step " << k;
  }
  EXPECT_THROW(ddim_timesteps(1000, 10, 0.5), Error);
  EXPECT_THROW(ddim_timesteps(1000, 10, 9.0), Error);
}

TEST(Rng, CounterNoiseIsDeterministicNormalAndOrderFree) {
  double sum = 0, sq = 0;
  const int n = 200000;
  for (int i = 0; i < n; ++i) {
    const double v = counter_normal(7, noise_stream(3, 1), static_cast<std::uint64_t>(i));
    sum += v;
    sq += v * v;
  }
  EXPECT_NEAR(sum / n, 0.0, 0.01);
  EXPECT_NEAR(sq / n, 1.0, 0.01);
  EXPECT_EQ(counter_normal(7, 11, 5), counter_normal(7, 11, 5));
  EXPECT_NE(counter_normal(7, 11, 5), counter_normal(8, 11, 5));
  EXPECT_NE(counter_normal(7, noise_stream(1, 0), 5), counter_normal(7, noise_stream(2, 0), 5));
  for (int i = 0; i < 1000; ++i) {
    const double u = counter_uniform(1, 2, static_cast<std::uint64_t>(i));
    ASSERT_GT(u, 0.0);
    ASSERT_LT(u, 1.0);
  }
}

TEST(Rng, FilledNoiseIsNormalAndEachValueDependsOnlyOnItsIndex) {
  const std::uint64_t n = 200001;  // odd, and not a multiple of the 64-value block
  std::vector<float> v(n);
  fill_normals(7, noise_stream(3, 1), v.data(), n);
  double sum = 0, sq = 0, fourth = 0, above2 = 0;
  for (float x : v) {
    ASSERT_TRUE(std::isfinite(x));
    ASSERT_LT(std::abs(x), 6.0f);
    sum += x;
    sq += static_cast<double>(x) * x;
    fourth += std::pow(static_cast<double>(x), 4);
    above2 += std::abs(x) > 2 ? 1 : 0;
  }
  EXPECT_NEAR(sum / n, 0.0, 0.01);
  EXPECT_NEAR(sq / n, 1.0, 0.01);
  EXPECT_NEAR(fourth / n, 3.0, 0.06);       // kurtosis of a normal
  EXPECT_NEAR(above2 / n, 0.0455, 0.002);  // P(|z| > 2)
  // Neighbours are not correlated (the pair's cos / sin halves included).
  double lag1 = 0;
  for (std::uint64_t i = 0; i + 1 < n; ++i) lag1 += static_cast<double>(v[i]) * v[i + 1];
  EXPECT_NEAR(lag1 / (n - 1), 0.0, 0.01);
  // A shorter fill gives the same first values; another stream or seed others.
  std::vector<float> head(77), other(77), seed(77);
  fill_normals(7, noise_stream(3, 1), head.data(), head.size());
  fill_normals(7, noise_stream(3, 2), other.data(), other.size());
  fill_normals(8, noise_stream(3, 1), seed.data(), seed.size());
  int same_other = 0, same_seed = 0;
  for (std::size_t i = 0; i < head.size(); ++i) {
    ASSERT_EQ(head[i], v[i]) << i;
    same_other += head[i] == other[i];
    same_seed += head[i] == seed[i];
  }
  EXPECT_LT(same_other, 3);
  EXPECT_LT(same_seed, 3);
}

TEST(Ddim, AnOracleDenoiserRecoversItsTargetForAnyEta) {
  NoiseSchedule s = NoiseSchedule::cosine(1000);
  RowMatrix target(6, 3);
  target << 0.1f, -0.5f, 0.9f, 0.3f, 0.0f, -0.2f, 0.7f, 0.7f, -0.9f, -0.1f, 0.4f, 0.2f, 0.5f, -0.6f, 0.05f, 0.8f, -0.3f,
      0.1f;
  Denoiser oracle = [&](const RowMatrix& x, int) {
    EXPECT_EQ(x.rows(), 6);
    return target;
  };
  for (double eta : {0.0, 1.0}) {
    DdimOptions o;
    o.steps = 10;
    o.eta = eta;
    o.seed = 5;
    RowMatrix out = ddim_sample(oracle, s, 6, 3, {0, 1}, o);
    EXPECT_LT((out - target).cwiseAbs().maxCoeff(), 1e-6) << eta;
  }
}

TEST(Ddim, NoiseDependsOnTheSampleNotTheBatch) {
  NoiseSchedule s = NoiseSchedule::cosine(1000);
  // A denoiser that echoes x_t (scaled into range): the result is a function of the noise.
  Denoiser echo = [](const RowMatrix& x, int) { return RowMatrix(0.3f * x); };
  DdimOptions o;
  o.steps = 5;
  o.seed = 9;
  RowMatrix both = ddim_sample(echo, s, 4, 2, {10, 20}, o);
  RowMatrix only20 = ddim_sample(echo, s, 2, 2, {20}, o);
  EXPECT_LT((both.bottomRows(2) - only20).cwiseAbs().maxCoeff(), 1e-7);
  RowMatrix again = ddim_sample(echo, s, 4, 2, {10, 20}, o);
  EXPECT_EQ((both - again).cwiseAbs().maxCoeff(), 0.0f);
  o.seed = 10;
  EXPECT_GT((ddim_sample(echo, s, 4, 2, {10, 20}, o) - both).cwiseAbs().maxCoeff(), 1e-3);
}

TEST(Ddim, TheGuidanceHookPullsMaskedEntriesToTheGuide) {
  NoiseSchedule s = NoiseSchedule::cosine(1000);
  Denoiser zero = [](const RowMatrix& x, int) { return RowMatrix::Zero(x.rows(), x.cols()).eval(); };
  RowMatrix guide = RowMatrix::Constant(3, 2, 0.8f), mask = RowMatrix::Zero(3, 2);
  mask.col(0).setOnes();
  int calls = 0;
  DdimOptions o;
  o.steps = 8;
  // s = 0 while t >= t_stop: x̂₀ is the guide on masked entries, the model's elsewhere.
  RowMatrix out = ddim_sample(zero, s, 3, 2, {0}, o, [&](RowMatrix& x0, int t) {
    if (t >= 100) {
      blend_towards(x0, guide, mask, 0.0);
      ++calls;
    }
  });
  EXPECT_EQ(calls, 7);  // 999 ... 142 of the 8 steps 999, 856, ..., 0 are >= 100
  // The last step (t = 0) is unguided: its x̂₀ is the model's (zero).
  EXPECT_EQ(out.cwiseAbs().maxCoeff(), 0.0f);
  RowMatrix x0 = RowMatrix::Constant(3, 2, 0.2f);
  blend_towards(x0, guide, mask, 0.5);
  EXPECT_NEAR(x0(0, 0), 0.5f, 1e-6);
  EXPECT_NEAR(x0(0, 1), 0.2f, 1e-6);
}

// What the hook changes reaches the next x_t in full: ε̂ comes from the network's own x̂₀
// (eps_from_prediction), not from the edited one, which with η = 0 would hand most of a
// guidance shift back through ε̂.
TEST(Ddim, TheHooksChangeMovesTheNextStateByRootAlphaBar) {
  NoiseSchedule s = NoiseSchedule::cosine(1000);
  const RowMatrix guide = RowMatrix::Constant(2, 3, 0.6f);
  std::vector<RowMatrix> last;
  for (bool from_prediction : {true, false}) {
    std::vector<RowMatrix> seen;  // x_t at each step
    Denoiser zero = [&](const RowMatrix& x, int) {
      seen.push_back(x);
      return RowMatrix::Zero(x.rows(), x.cols()).eval();
    };
    DdimOptions o;
    o.steps = 3;  // timesteps 999, 500, 0
    o.eta = 0;
    o.seed = 3;
    o.eps_from_prediction = from_prediction;
    const RowMatrix out = ddim_sample(zero, s, 2, 3, {0}, o, [&](RowMatrix& x0, int) { x0 = guide; });
    ASSERT_EQ(seen.size(), 3u);
    EXPECT_EQ((out - guide).cwiseAbs().maxCoeff(), 0.0f);  // the last x̂₀ is the hooked one
    const double ab = s.alpha_bar[500], abp = s.alpha_bar[0];
    // The step 500 → 0: x' = √ᾱ' g + √(1 − ᾱ') ε̂, ε̂ = (x − √ᾱ x̂₀) / √(1 − ᾱ), x̂₀ the network's (0) or g.
    const RowMatrix x0_eps = from_prediction ? RowMatrix::Zero(2, 3).eval() : guide;
    const RowMatrix eps = (seen[1] - static_cast<float>(std::sqrt(ab)) * x0_eps) / static_cast<float>(std::sqrt(1 - ab));
    const RowMatrix expected = static_cast<float>(std::sqrt(abp)) * guide + static_cast<float>(std::sqrt(1 - abp)) * eps;
    EXPECT_LT((seen[2] - expected).cwiseAbs().maxCoeff(), 1e-5) << from_prediction;
    last.push_back(seen[2]);
  }
  // The two rules differ by about √ᾱ₅₀₀ · 0.6 · √(1 − ᾱ₀) / √(1 − ᾱ₅₀₀) here: small but clear.
  EXPECT_GT((last[0] - last[1]).cwiseAbs().minCoeff(), 1e-3);
}

}  // namespace
}  // namespace waymark
