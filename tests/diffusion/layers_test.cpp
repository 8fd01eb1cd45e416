#include "diffusion/layers.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "core/error.h"

namespace waymark {
namespace {

RowMatrix random_matrix(int r, int c, std::mt19937& rng) {
  std::normal_distribution<float> n(0, 0.5f);
  RowMatrix m(r, c);
  for (int i = 0; i < m.size(); ++i) m.data()[i] = n(rng);
  return m;
}

TEST(Layers, LinearAndLayerNormMatchTheirDefinitions) {
  std::mt19937 rng(1);
  Linear l{random_matrix(3, 4, rng), Eigen::Vector3f(0.1f, -0.2f, 0.3f)};
  RowMatrix x = random_matrix(2, 4, rng);
  RowMatrix y = l.forward(x);
  for (int r = 0; r < 2; ++r)
    for (int o = 0; o < 3; ++o) {
      float want = l.bias[o];
      for (int i = 0; i < 4; ++i) want += x(r, i) * l.weight(o, i);
      EXPECT_NEAR(y(r, o), want, 1e-5f);
    }
  EXPECT_THROW(l.forward(random_matrix(2, 5, rng)), Error);
  LayerNorm ln{Eigen::VectorXf::Constant(4, 2.0f), Eigen::VectorXf::Constant(4, 1.0f)};
  RowMatrix z = ln.forward(x);
  for (int r = 0; r < 2; ++r) {
    // (z − 1) / 2 has mean 0 and variance var / (var + eps) ≈ 1.
    const Eigen::ArrayXf u = (z.row(r).array() - 1.0f) / 2.0f;
    EXPECT_NEAR(u.mean(), 0.0f, 1e-5f);
    EXPECT_NEAR((u - u.mean()).square().mean(), 1.0f, 1e-3f);
  }
}

TEST(Layers, ActivationsOnHandPickedValues) {
  RowMatrix x(1, 3);
  x << -1.0f, 0.0f, 2.0f;
  RowMatrix e = x;
  elu_inplace(e);
  EXPECT_NEAR(e(0, 0), std::exp(-1.0f) - 1.0f, 1e-6f);
  EXPECT_EQ(e(0, 2), 2.0f);
  RowMatrix s = x;
  silu_inplace(s);
  EXPECT_NEAR(s(0, 0), -1.0f / (1.0f + std::exp(1.0f)), 1e-6f);
  EXPECT_EQ(s(0, 1), 0.0f);
}

// A direct, loop-by-loop attention for comparison.
RowMatrix naive_attention(const MultiHeadAttention& m, const RowMatrix& x, int batch, int tokens,
                          const std::vector<std::uint8_t>* pad) {
  const int d = static_cast<int>(x.cols()), dh = d / m.heads;
  RowMatrix qkv = m.in_proj.forward(x), out(x.rows(), d);
  for (int b = 0; b < batch; ++b)
    for (int h = 0; h < m.heads; ++h)
      for (int i = 0; i < tokens; ++i) {
        std::vector<double> w(static_cast<std::size_t>(tokens));
        double mx = -1e300, sum = 0;
        for (int j = 0; j < tokens; ++j) {
          double s = 0;
          for (int c = 0; c < dh; ++c) s += qkv(b * tokens + i, h * dh + c) * qkv(b * tokens + j, d + h * dh + c);
          w[static_cast<std::size_t>(j)] = s / std::sqrt(static_cast<double>(dh));
          if (!(pad && (*pad)[static_cast<std::size_t>(b * tokens + j)]))
            mx = std::max(mx, w[static_cast<std::size_t>(j)]);
        }
        for (int j = 0; j < tokens; ++j) {
          const bool masked = pad && (*pad)[static_cast<std::size_t>(b * tokens + j)];
          w[static_cast<std::size_t>(j)] = masked ? 0 : std::exp(w[static_cast<std::size_t>(j)] - mx);
          sum += w[static_cast<std::size_t>(j)];
        }
        for (int c = 0; c < dh; ++c) {
          double acc = 0;
          for (int j = 0; j < tokens; ++j)
            acc += w[static_cast<std::size_t>(j)] / sum * qkv(b * tokens + j, 2 * d + h * dh + c);
          out(b * tokens + i, h * dh + c) = static_cast<float>(acc);
        }
      }
  return m.out_proj.forward(out);
}

TEST(Layers, AttentionMatchesANaiveImplementationAndHonoursPadding) {
  std::mt19937 rng(3);
  const int d = 16, batch = 3, tokens = 7;
  MultiHeadAttention m;
  m.heads = 4;
  m.in_proj = {random_matrix(3 * d, d, rng), random_matrix(3 * d, 1, rng).col(0)};
  m.out_proj = {random_matrix(d, d, rng), random_matrix(d, 1, rng).col(0)};
  RowMatrix x = random_matrix(batch * tokens, d, rng);
  std::vector<std::uint8_t> pad(batch * tokens, 0);
  pad[5] = pad[6] = pad[13] = 1;
  EXPECT_LT((m.forward(x, batch, tokens) - naive_attention(m, x, batch, tokens, nullptr)).cwiseAbs().maxCoeff(), 1e-5f);
  RowMatrix with_pad = m.forward(x, batch, tokens, &pad);
  EXPECT_LT((with_pad - naive_attention(m, x, batch, tokens, &pad)).cwiseAbs().maxCoeff(), 1e-5f);
  // Changing a padded token changes nothing for the others.
  RowMatrix x2 = x;
  x2.row(6).setConstant(9.0f);
  RowMatrix with_pad2 = m.forward(x2, batch, tokens, &pad);
  EXPECT_LT((with_pad2.topRows(6) - with_pad.topRows(6)).cwiseAbs().maxCoeff(), 1e-6f);
  EXPECT_THROW(m.forward(x, batch, tokens + 1), Error);
}

TEST(Layers, SinusoidTableFollowsTheFormula) {
  RowMatrix t = sinusoid_table(50, 8);
  EXPECT_EQ(t(0, 0), 0.0f);
  EXPECT_EQ(t(0, 1), 1.0f);
  EXPECT_NEAR(t(7, 2), std::sin(7 / std::pow(10000.0, 2.0 / 8)), 1e-6);
  EXPECT_NEAR(t(7, 3), std::cos(7 / std::pow(10000.0, 2.0 / 8)), 1e-6);
}

}  // namespace
}  // namespace waymark
