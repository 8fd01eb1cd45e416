#pragma once
// The LibTorch mirror of diffusion/model.h's StageNetwork: the same modules, the same
// parameter names, the same forward pass, so a trained model exported with
// `export_model_file` runs unchanged in the Eigen engine (tested for parity).
#include <torch/torch.h>

#include "core/safetensors.h"
#include "diffusion/model.h"
#include "diffusion/vq.h"

namespace waymark {

struct TorchDecoderLayerImpl : torch::nn::Module {
  TorchDecoderLayerImpl(const Architecture& a);
  // h: [tokens, batch, d]; time: [batch, d]; key_padding: [batch, tokens] (true = pad) or empty.
  // time may be undefined (the length head: no time memory); attn_mask [S, S] bool (true =
  // masked) or undefined.
  torch::Tensor forward(const torch::Tensor& h, const torch::Tensor& time, const torch::Tensor& key_padding,
                        const torch::Tensor& attn_mask = {});
  torch::nn::MultiheadAttention self_attn{nullptr};
  torch::nn::Linear time_proj{nullptr}, linear1{nullptr}, linear2{nullptr};
  torch::nn::LayerNorm norm1{nullptr}, norm2{nullptr};
  torch::nn::Dropout dropout{nullptr};
  Activation activation;
};
TORCH_MODULE(TorchDecoderLayer);

struct TorchTimeEmbeddingImpl : torch::nn::Module {
  explicit TorchTimeEmbeddingImpl(int d);
  torch::nn::Linear linear1{nullptr}, linear2{nullptr};
};
TORCH_MODULE(TorchTimeEmbedding);

struct TorchHeadImpl : torch::nn::Module {
  // kernel_rows > 0: Architecture::xt_kernel's tables [buckets, taps, out] as `xt_kernel`, zero.
  // mix: Architecture::xt_kernel_mix's `xt_kernel_in` and `xt_kernel_out` [out, out], identity.
  TorchHeadImpl(int d, int out, int buckets = 0, int taps = 0, bool mix = false);
  torch::nn::Linear merge{nullptr}, film{nullptr}, out{nullptr};
  torch::Tensor xt_kernel, xt_kernel_in, xt_kernel_out;
};
TORCH_MODULE(TorchHead);

struct TorchLengthHeadImpl : torch::nn::Module {
  TorchLengthHeadImpl(int d, int classes);
  torch::Tensor token;
  torch::nn::Linear out{nullptr};
};
TORCH_MODULE(TorchLengthHead);

// Conditions of a batch, as in diffusion/model.h: prefix[j] [batch, dim j]; frame [batch,
// tokens, frame_cond] or undefined.
struct TorchConditions {
  std::vector<torch::Tensor> prefix;
  torch::Tensor frame;
};

struct TorchStageNetworkImpl : torch::nn::Module {
  explicit TorchStageNetworkImpl(const Architecture& a, double dropout = 0.1);
  // x_t, self_cond: [batch, tokens, input_dim]; t: [batch] (int64); key_padding [batch,
  // tokens] bool or undefined. Returns x̂₀ [batch, tokens, output_dim]; with
  // Architecture::hypotheses K > 1 every hypothesis, [batch, tokens, K · output_dim] (hypothesis
  // k in columns k · output_dim …; training/trainer.h picks among them).
  torch::Tensor forward(const torch::Tensor& x_t, const torch::Tensor& self_cond, const torch::Tensor& t,
                        const torch::Tensor& key_padding = {}, const TorchConditions& cond = {});
  // Length logits [batch, classes] (masked classes −inf).
  torch::Tensor length_logits(const TorchConditions& cond);

  Architecture arch;
  torch::nn::Linear input{nullptr};
  TorchTimeEmbedding time{nullptr};
  torch::nn::ModuleList layers;
  TorchHead head{nullptr};
  torch::nn::ModuleList cond;
  torch::nn::Linear frame_cond{nullptr};
  TorchLengthHead length{nullptr};
  torch::Tensor positions, time_table;  // sinusoid tables (buffers, not exported)
  torch::Tensor alpha_bar;              // cosine schedule (buffer, not exported)
  torch::Tensor skip_sd;                // the skip preconditioning's σ per output (not a buffer, not exported)
  // Architecture::hypotheses > 1: how often each hypothesis won, a moving average over training
  // steps (buffer: kept by checkpoints; exported as the architecture's hypothesis_weights).
  torch::Tensor hypothesis_wins;
  // Architecture::skip_per_dim: the σ of skip_sigmas (diffusion/model.h) for the run's
  // normalization; empty leaves skip_sigma everywhere.
  void set_skip_sigmas(const std::vector<double>& sd);

 private:
  torch::Tensor prefix_tokens(const TorchConditions& c);
  torch::Tensor run_layers(torch::Tensor h, const torch::Tensor& temb, const torch::Tensor& key_padding);
};
TORCH_MODULE(TorchStageNetwork);

// A network trained on features normalized by `from` carried over to `to` (`waymark train
// --init-renormalize`): it then computes from inputs normalized by `to` what it computed from
// the same raw inputs normalized by `from`. Each dimension's normalized value is affine in the
// raw one (diffusion/model.h: n = A·raw + B), so n_to = r·n_from + c; the output rows of every
// hypothesis become r·w and r·b + c, and the input layer's columns (x_t and the
// self-conditioning x̂₀) w / r, its bias less Σ w·c / r. Exact without output preconditioning
// (skip_sigma 0) and x_t kernel; with them a start that training adapts. The statistics must
// have the network's width.
void renormalize(TorchStageNetworkImpl& net, const Normalization& from, const Normalization& to);

// Every parameter as F32 (or F16) under its module path, with the architecture metadata and
// the normalization statistics (when given).
SafetensorsFile export_model_file(TorchStageNetwork& net, bool f16 = false, const Normalization& norm = {});

// An MLP of Linear layers l1 .. ln with the activation between them.
struct TorchMlpImpl : torch::nn::Module {
  TorchMlpImpl(const std::vector<std::pair<int, int>>& in_out, Activation a);
  torch::Tensor forward(torch::Tensor x);
  std::vector<torch::nn::Linear> linears;
  Activation activation;
};
TORCH_MODULE(TorchMlp);

// The part VQ-VAE (diffusion/vq.h) with EMA codebooks (decay 0.99) for training.
struct TorchPartVqVaeImpl : torch::nn::Module {
  TorchPartVqVaeImpl(const VqArchitecture& a);
  // z_e [batch, parts, latent] of normalized inputs [batch, input_dim].
  torch::Tensor encode(const torch::Tensor& x);
  // Nearest code indices [batch, parts].
  torch::Tensor nearest(const torch::Tensor& z);
  torch::Tensor decode(const torch::Tensor& zq);  // [batch, parts, latent] -> [batch, input_dim]
  // EMA update of the codebooks from a batch of encodings and their codes; codes that no
  // longer get used are restarted at random encodings of the batch.
  void ema_update(const torch::Tensor& z, const torch::Tensor& codes, double decay = 0.99);

  VqArchitecture arch;
  torch::nn::ModuleList encoders;
  TorchMlp decoder{nullptr};
  torch::Tensor codebooks, cluster_size, embed_sum;  // buffers
};
TORCH_MODULE(TorchPartVqVae);

SafetensorsFile export_vq_file(TorchPartVqVae& vq, bool f16 = false, const Normalization& norm = {});

}  // namespace waymark
