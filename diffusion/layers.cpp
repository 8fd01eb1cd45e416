#include "diffusion/layers.h"

#include <cmath>
#include <limits>

#include "core/error.h"
#include "core/parallel.h"

namespace waymark {

namespace {
constexpr Eigen::Index kRowBlock = 64;
constexpr float kNegInf = -std::numeric_limits<float>::infinity();
}  // namespace

RowMatrix Linear::forward(const RowMatrix& x, int threads) const {
  if (x.cols() != weight.cols())
    throw Error("Linear: input has " + std::to_string(x.cols()) + " features, the layer expects " +
                std::to_string(weight.cols()));
  RowMatrix y(x.rows(), weight.rows());
  const Eigen::Index blocks = (x.rows() + kRowBlock - 1) / kRowBlock;
  const double flops = static_cast<double>(x.rows()) * static_cast<double>(x.cols() * weight.rows());
  // Every block is the same product whatever the thread count: bit-identical results.
  auto block = [&](std::size_t i, int) {
    const Eigen::Index r0 = static_cast<Eigen::Index>(i) * kRowBlock, n = std::min(kRowBlock, x.rows() - r0);
    y.middleRows(r0, n).noalias() = x.middleRows(r0, n) * weight.transpose();
  };
  parallel_interleaved(static_cast<std::size_t>(blocks), flops > 2e7 ? threads : 1, block);
  if (bias.size()) y.rowwise() += bias.transpose();
  return y;
}

RowMatrix LayerNorm::forward(const RowMatrix& x) const {
  if (x.cols() != weight.size()) throw Error("LayerNorm: feature size mismatch");
  RowMatrix y(x.rows(), x.cols());
  for (Eigen::Index r = 0; r < x.rows(); ++r) {
    const float mean = x.row(r).mean();
    const float var = (x.row(r).array() - mean).square().mean();
    const float inv = 1.0f / std::sqrt(var + eps);
    y.row(r) = ((x.row(r).array() - mean) * inv * weight.transpose().array() + bias.transpose().array()).matrix();
  }
  return y;
}

// Eigen's vectorized exp (AVX-512 with -march=native); exp(v) − 1 differs from expm1 by
// less than 1e-7 in absolute terms, far inside the engine/LibTorch parity bound.
void elu_inplace(RowMatrix& x) {
  // max(v, 0) + exp(min(v, 0)) − 1: the same function, in vectorizable form.
  auto a = x.array();
  a = a.max(0.0f) + (a.min(0.0f).exp() - 1.0f);
}

void silu_inplace(RowMatrix& x) {
  auto a = x.array();
  a = a / (1.0f + (-a).exp());
}

RowMatrix MultiHeadAttention::forward(const RowMatrix& x, int batch, int tokens,
                                      const std::vector<std::uint8_t>* key_padding, int threads) const {
  const Eigen::Index d = x.cols();
  if (x.rows() != static_cast<Eigen::Index>(batch) * tokens) throw Error("attention: rows != batch × tokens");
  if (heads <= 0 || d % heads != 0) throw Error("attention: model width is not divisible by the head count");
  if (key_padding && key_padding->size() != static_cast<std::size_t>(x.rows()))
    throw Error("attention: key padding mask has the wrong size");
  const Eigen::Index dh = d / heads;
  const RowMatrix qkv = in_proj.forward(x, threads);  // [rows, 3d]
  RowMatrix attended(x.rows(), d);
  const float scale = 1.0f / std::sqrt(static_cast<float>(dh));
  const bool is_causal = causal;
  parallel_interleaved(static_cast<std::size_t>(batch), batch > 1 ? threads : 1, [&](std::size_t bi, int) {
    const int b = static_cast<int>(bi);
    RowMatrix scores(tokens, tokens);
    const Eigen::Index r0 = static_cast<Eigen::Index>(b) * tokens;
    for (int h = 0; h < heads; ++h) {
      const auto q = qkv.block(r0, h * dh, tokens, dh);
      const auto k = qkv.block(r0, d + h * dh, tokens, dh);
      const auto v = qkv.block(r0, 2 * d + h * dh, tokens, dh);
      scores.noalias() = (q * k.transpose()) * scale;
      // Masked keys get −inf; exp(−inf) = 0 in Eigen's vectorized exp.
      for (int j = 0; j < tokens; ++j)
        if (key_padding && (*key_padding)[static_cast<std::size_t>(r0 + j)]) scores.col(j).setConstant(kNegInf);
      if (is_causal)
        for (int i = 0; i < tokens; ++i) scores.row(i).tail(tokens - 1 - i).setConstant(kNegInf);
      for (int i = 0; i < tokens; ++i) {
        auto row = scores.row(i).array();
        const float mx = row.maxCoeff();
        if (mx == kNegInf) {  // a query with every key padded attends to nothing
          row.setZero();
          continue;
        }
        row = (row - mx).exp();
        row /= row.sum();
      }
      attended.block(r0, h * dh, tokens, dh).noalias() = scores * v;
    }
  });
  return out_proj.forward(attended, threads);
}

RowMatrix sinusoid_table(int rows, int dim) {
  RowMatrix t(rows, dim);
  for (int p = 0; p < rows; ++p)
    for (int i = 0; i < dim; ++i) {
      const double freq = std::pow(10000.0, -static_cast<double>(2 * (i / 2)) / dim);
      t(p, i) = static_cast<float>(i % 2 == 0 ? std::sin(p * freq) : std::cos(p * freq));
    }
  return t;
}

}  // namespace waymark
