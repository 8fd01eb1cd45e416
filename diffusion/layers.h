#pragma once
// Transformer building blocks on row-major Eigen matrices, mirroring the PyTorch modules the
// trainer uses (same parameter shapes: Linear.weight is [out, in]; MultiheadAttention packs
// q, k, v in in_proj_weight [3d, d]). Token matrices are [batch · tokens, d].
#include <Eigen/Core>
#include <cstdint>
#include <vector>

namespace waymark {

using RowMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using Vecf = Eigen::VectorXf;

struct Linear {
  RowMatrix weight;                             // [out, in]
  Vecf bias;                                    // [out]
  // x W^T + b. Large inputs run in fixed 64-row blocks on `threads` threads (0: all cores),
  // so the result is bit-identical for any thread count.
  RowMatrix forward(const RowMatrix& x, int threads = 0) const;
};

// Threads the engine's matrix products and attention use (0 = default_thread_count()).
// Work is split into fixed blocks whatever the count, so results are bit-identical for any.

struct LayerNorm {
  Vecf weight, bias;
  float eps = 1e-5f;
  RowMatrix forward(const RowMatrix& x) const;  // per row: (x − mean) / sqrt(var + eps) · w + b
};

void elu_inplace(RowMatrix& x);   // x > 0 ? x : exp(x) − 1
void silu_inplace(RowMatrix& x);  // x · sigmoid(x)

struct MultiHeadAttention {
  int heads = 4;
  bool causal = false;  // query i attends to keys j <= i only (the code GPT)
  Linear in_proj;       // [3d, d]
  Linear out_proj;      // [d, d]
  // Self-attention within each of `batch` blocks of `tokens` rows. `key_padding` (optional,
  // batch · tokens entries): nonzero marks a key that no query may attend to.
  RowMatrix forward(const RowMatrix& x, int batch, int tokens, const std::vector<std::uint8_t>* key_padding = nullptr,
                    int threads = 0) const;
};

// The sinusoid table of "Attention is all you need": row p, column 2i = sin(p / 10000^(2i/d)),
// column 2i + 1 = cos(·). Used for positions and, indexed by t, for diffusion time.
RowMatrix sinusoid_table(int rows, int dim);

}  // namespace waymark
