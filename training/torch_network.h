#pragma once
// The LibTorch mirror of diffusion/model.h's StageNetwork: the same modules, the same
// parameter names, the same forward pass, so a trained model exported with
// `export_model_file` runs unchanged in the Eigen engine (tested for parity).
#include <torch/torch.h>

#include "core/safetensors.h"
#include "diffusion/model.h"

namespace waymark {

struct TorchDecoderLayerImpl : torch::nn::Module {
  TorchDecoderLayerImpl(const Architecture& a);
  // h: [tokens, batch, d]; time: [batch, d]; key_padding: [batch, tokens] (true = pad) or empty.
  torch::Tensor forward(const torch::Tensor& h, const torch::Tensor& time, const torch::Tensor& key_padding);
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
  TorchHeadImpl(int d, int out);
  torch::nn::Linear merge{nullptr}, film{nullptr}, out{nullptr};
};
TORCH_MODULE(TorchHead);

struct TorchStageNetworkImpl : torch::nn::Module {
  explicit TorchStageNetworkImpl(const Architecture& a, double dropout = 0.1);
  // x_t, self_cond: [batch, tokens, input_dim]; t: [batch] (int64); key_padding [batch,
  // tokens] bool or undefined. Returns x̂₀ [batch, tokens, output_dim].
  torch::Tensor forward(const torch::Tensor& x_t, const torch::Tensor& self_cond, const torch::Tensor& t,
                        const torch::Tensor& key_padding = {});

  Architecture arch;
  torch::nn::Linear input{nullptr};
  TorchTimeEmbedding time{nullptr};
  torch::nn::ModuleList layers;
  TorchHead head{nullptr};
  torch::Tensor positions, time_table;  // sinusoid tables (buffers, not exported)
};
TORCH_MODULE(TorchStageNetwork);

// Every parameter as F32 (or F16) under its module path, with the architecture metadata.
SafetensorsFile export_model_file(TorchStageNetwork& net, bool f16 = false);

}  // namespace waymark
