#pragma once
// A stage network of the hierarchy as the engine runs it, and its model file.
//
// Architecture (reference-implementation.md): tokens x_t (+ optional self-conditioning x̂₀,
// concatenated) -> input Linear (+ the embedded per-frame condition, summed) -> prefix
// condition tokens (one Linear per condition) in front -> + sinusoidal positions -> L post-LN
// decoder layers (self-attention, the projected diffusion-time embedding added after
// attention, feed-forward) -> FiLM residual head on [frame embedding, transformer output]
// of the frame tokens -> Linear.
//
// Optional length head (milestone points): the prefix with its first token replaced by a
// learned token, through the same layers with no time memory, its first output ->
// Linear(d -> classes). A causal network (the code GPT) masks attention to later tokens.
//
// Parameter names are the trainer's LibTorch module paths:
//   input.weight/bias, time.linear1.*, time.linear2.*,
//   layers.{i}.self_attn.in_proj_weight/in_proj_bias, layers.{i}.self_attn.out_proj.*,
//   layers.{i}.time_proj.*, layers.{i}.linear1.*, layers.{i}.linear2.*, layers.{i}.norm1.*,
//   layers.{i}.norm2.*, head.merge.*, head.film.*, head.out.*, cond.{j}.* (prefix
//   condition j), frame_cond.*, length.token, length.out.*
// Normalization statistics of the outputs, when the trainer stored them, are in
// `__metadata__["waymark_normalization"]` (mean, std, min, max: z-score, then min-max to
// [-1, 1]); the data hash and the training command in `waymark_data_hash`, `waymark_command`.
// The file is safetensors; `__metadata__["waymark_model"]` holds the architecture as JSON.
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "core/safetensors.h"
#include "diffusion/layers.h"

namespace waymark {

enum class Activation { Elu, Silu };

struct Architecture {
  std::string stage = "test";
  int input_dim = 0, output_dim = 0;  // per token
  int d_model = 128, layers = 4, heads = 4, ff = 512;
  int max_tokens = 128;        // positional table size
  int train_steps = 1000;      // diffusion time table size
  bool self_condition = true;  // x̂₀ concatenated to the input
  Activation activation = Activation::Elu;
  std::vector<int> prefix;  // dims of the prefix condition tokens, in order
  int frame_cond = 0;       // dim of the per-frame condition summed into frame tokens (0: none)
  int length_classes = 0;   // length head classes (0: none); classes < length_min are masked
  int length_min = 0;
  bool causal = false;
  // > 0: the output is c_skip(t)·x_t + c_out(t)·F (Karras et al. 2022 preconditioning for
  // an x₀ predictor, data std skip_sigma in the normalized space, ᾱ of the cosine schedule):
  // at low noise the identity is built in, so the network cannot ignore x_t (and with it the
  // A* guidance and inpainting carried by x_t). 0: plain F (the code GPT).
  double skip_sigma = 0;
  // With skip_sigma: each output dimension's own data std in the normalized space instead —
  // 2 / (max − min) of its z-scores (unit std), from the model's normalization — so the skip
  // is the optimal linear denoiser of each dimension (narrow ones no longer pass on noise
  // that the network must cancel); skip_sigma for dimensions without a range.
  bool skip_per_dim = false;
  // With skip_sigma: the Gaussian posterior mean instead of Karras's c_out — F is the prior
  // mean of x₀ given the conditions and skip_sigma (or each dimension's σ) the spread around
  // it, so c_skip = √ᾱσ²/(ᾱσ² + 1 − ᾱ) and c_out = 1 − √ᾱ·c_skip. A network that predicts the
  // conditional mean (one that ignores x_t) keeps its output at high noise, and the skip's
  // noise is the optimal linear filter's, not Karras's unit-variance target that F must
  // cancel dimension by dimension through its d_model-wide tokens. σ is then the residual
  // spread given the conditions (e.g. 0.07), not the data's std.
  bool skip_posterior = false;
  // > 0: x_t enters the network scaled by √ᾱσ²/(ᾱσ² + 1 − ᾱ) with σ = input_gate (the Wiener gain
  // of data of that std; ≈1 at t = 0, ≈0 at pure noise), the self-condition as it is. Without it
  // the input layer is linear in x_t at every t, so over uniform t it mostly passes noise into
  // the tokens and training shrinks its x_t weights (the shipped models' x_t weights: below the
  // scale of the default initialization) until the network ignores x_t. 0: x_t as it is.
  double input_gate = 0;
  // > 0: a learned temporal posterior step after the head (an x₀ predictor that reads x_t at
  // full width, which its d_model-wide tokens cannot): x̂₀ = F + Σ_k K_t[k] ⊙ r[n + k − R] with
  // r = x_t − √ᾱ·F (0 outside the window and on padding), R = xt_kernel, so each output
  // dimension is F plus a filter of its own x_t residual over 2R + 1 frames. K_t interpolates
  // linearly between xt_kernel_buckets tables (head.xt_kernel, [buckets, 2R + 1, output_dim])
  // at steps (T − 1)·(b / (buckets − 1))², denser at low noise. Zero tables give F exactly, so a
  // plain model warm-starts into one (training/train_command.cpp). Needs input_dim == output_dim;
  // not with skip_sigma (both are ways to read x_t).
  int xt_kernel = 0;
  int xt_kernel_buckets = 8;
  // With xt_kernel: the residual is filtered in a learned basis instead of dimension by
  // dimension — z = r·Aᵀ (head.xt_kernel_in, [D, D]), the tables filter z, and the filtered z
  // comes back through head.xt_kernel_out ([D, D]): the Gaussian posterior mean of residuals
  // whose dimensions are correlated (a body's joints move together), which a per-dimension
  // filter treats as independent. Both start as the identity (the per-dimension kernel).
  bool xt_kernel_mix = false;
  // > 1: the head gives this many hypotheses of x̂₀ (head.out is [hypotheses · output_dim, d]),
  // trained winner-takes-all (each sample's loss on its nearest hypothesis, training/trainer.h),
  // so each is the mean of a part of the data's spread around the conditions rather than of all
  // of it — a network that ignores x_t still returns one committed motion per hypothesis, not
  // the average of all. A sampler draws one per batch element (EncodedConditions::hypothesis)
  // with the frequency it won in training (hypothesis_weights; empty: equal). Not with
  // skip_sigma or xt_kernel.
  int hypotheses = 1;
  std::vector<double> hypothesis_weights;
  int format_version = 1;

  int prefix_tokens() const { return static_cast<int>(prefix.size()); }
};

// Output statistics: x_norm = 2 (z − min) / (max − min) − 1 with z = (x − mean) / std.
struct Normalization {
  Vecf mean, std, min, max;
  bool empty() const { return mean.size() == 0; }
  RowMatrix normalize(const RowMatrix& x) const;
  RowMatrix denormalize(const RowMatrix& x) const;
};
std::string normalization_json(const Normalization& n);
Normalization parse_normalization(const std::string& json_text, int dim, const std::string& source);

// Conditions of a batch: prefix[j] is [batch, prefix dim j]; frame is [batch · tokens,
// frame_cond] (empty when the architecture has none). Embedded once per sampling run.
struct Conditions {
  std::vector<RowMatrix> prefix;
  RowMatrix frame;
};
struct EncodedConditions {
  int batch = 0, tokens = 0;
  RowMatrix prefix;  // [batch · P, d], batch-major
  RowMatrix frame;   // [batch · tokens, d] or empty
  // Architecture::hypotheses > 1: the hypothesis each batch element takes (empty: the first).
  std::vector<int> hypothesis;
};

struct DecoderLayer {
  MultiHeadAttention self_attn;
  Linear time_proj, linear1, linear2;
  LayerNorm norm1, norm2;
};

// The architecture as the JSON stored in `__metadata__["waymark_model"]`, and back.
std::string architecture_json(const Architecture& a);
Architecture parse_architecture(const std::string& json_text, const std::string& source);
// Architecture::skip_per_dim: each output dimension's σ from the normalization (2 / range,
// skip_sigma where a dimension has none); empty without skip_per_dim.
std::vector<double> skip_sigmas(const Architecture& a, const Normalization& n);
// √ᾱσ²/(ᾱσ² + 1 − ᾱ): the Wiener gain on x_t for data of std σ — the skip preconditioning's c_skip
// and the input gate's factor (training/torch_network.cpp computes the same on tensors).
double wiener_gain(double alpha_bar, double sigma);
// Architecture::xt_kernel: the weight of each of the xt_kernel_buckets tables at step t (two
// neighbours non-zero, summing to 1); the trainer computes the same through this function.
std::vector<double> xt_kernel_weights(const Architecture& a, int t);
// Architecture::hypotheses: the hypothesis a uniform u in [0, 1) picks, with the probabilities
// of hypothesis_weights (equal when empty); 0 for a single-hypothesis model.
int draw_hypothesis(const Architecture& a, double u);

class StageNetwork {
 public:
  // Reads and validates a model file: every tensor present with the shape the architecture
  // implies; errors name the file, the tensor, and the expected and found shapes.
  static StageNetwork load(const std::filesystem::path& path);
  static StageNetwork from_file(const SafetensorsFile& file, const std::string& source);
  // Random weights (tests, and an initial file for the trainer's parity checks).
  static StageNetwork random(const Architecture& arch, std::uint64_t seed);
  SafetensorsFile to_file(bool f16 = false) const;

  // x̂₀ for `batch` blocks of `tokens` rows of x_t at diffusion steps t (one per block).
  // `self_cond` (same shape as x_t) is the previous x̂₀ or zeros; `key_padding` as in
  // MultiHeadAttention. `threads`: workers of the matrix products (0: all cores); the result
  // is bit-identical for any count.
  // `cond` is required when the architecture has conditions (it is validated against it).
  RowMatrix forward(const RowMatrix& x_t, const RowMatrix& self_cond, const std::vector<int>& t, int batch, int tokens,
                    const std::vector<std::uint8_t>* key_padding = nullptr, const EncodedConditions* cond = nullptr,
                    int threads = 0) const;

  // The condition embeddings of a batch (checks every shape).
  EncodedConditions encode(const Conditions& c, int batch, int tokens, int threads = 0) const;
  // Length-head logits [batch, classes] (masked classes are −inf).
  RowMatrix length_logits(const EncodedConditions& cond, int threads = 0) const;

  const Architecture& architecture() const { return arch_; }
  const Normalization& normalization() const { return norm_; }
  void set_normalization(Normalization n) {
    norm_ = std::move(n);
    skip_sd_ = norm_.empty() ? std::vector<double>{} : skip_sigmas(arch_, norm_);
  }
  // Further `__metadata__` entries (data hash, training command), kept through to_file.
  std::map<std::string, std::string> extra_metadata;

 private:
  RowMatrix run_layers(RowMatrix h, const RowMatrix* temb, int batch, int seq,
                       const std::vector<std::uint8_t>* key_padding, int threads) const;

  Architecture arch_;
  Normalization norm_;
  Linear input_, time1_, time2_, merge_, film_, out_, frame_cond_, length_out_;
  std::vector<Linear> hypothesis_out_;  // Architecture::hypotheses > 1: out_'s rows of each (else empty)
  RowMatrix xt_kernel_;  // Architecture::xt_kernel: [buckets · (2R + 1), output_dim] (else empty)
  RowMatrix xt_kernel_in_, xt_kernel_out_;  // Architecture::xt_kernel_mix: [D, D] each (else empty)
  std::vector<Linear> cond_;
  Vecf length_token_;
  std::vector<DecoderLayer> layers_;
  RowMatrix positions_, time_table_;
  std::vector<double> alpha_bar_;
  std::vector<double> skip_sd_;  // Architecture::skip_per_dim: the per-dimension σ (else empty)
};

}  // namespace waymark
