#include "training/torch_network.h"

#include <cmath>

namespace waymark {

namespace {
torch::Tensor act(const torch::Tensor& x, Activation a) {
  return a == Activation::Elu ? torch::elu(x) : torch::silu(x);
}

torch::Tensor sinusoid(int rows, int dim) {
  const RowMatrix t = sinusoid_table(rows, dim);
  return torch::from_blob(const_cast<float*>(t.data()), {rows, dim}, torch::kFloat32).clone();
}
}  // namespace

TorchDecoderLayerImpl::TorchDecoderLayerImpl(const Architecture& a) : activation(a.activation) {
  self_attn = register_module("self_attn",
                              torch::nn::MultiheadAttention(torch::nn::MultiheadAttentionOptions(a.d_model, a.heads)));
  time_proj = register_module("time_proj", torch::nn::Linear(a.d_model, a.d_model));
  linear1 = register_module("linear1", torch::nn::Linear(a.d_model, a.ff));
  linear2 = register_module("linear2", torch::nn::Linear(a.ff, a.d_model));
  norm1 = register_module("norm1", torch::nn::LayerNorm(torch::nn::LayerNormOptions({a.d_model}).eps(1e-5)));
  norm2 = register_module("norm2", torch::nn::LayerNorm(torch::nn::LayerNormOptions({a.d_model}).eps(1e-5)));
  dropout = register_module("dropout", torch::nn::Dropout(0.1));
}

torch::Tensor TorchDecoderLayerImpl::forward(const torch::Tensor& h, const torch::Tensor& time,
                                             const torch::Tensor& key_padding) {
  auto att = std::get<0>(self_attn->forward(h, h, h, key_padding));
  att = att + time_proj->forward(time).unsqueeze(0);  // the time memory, after attention
  auto x = norm1->forward(h + dropout->forward(att));
  auto ff = linear2->forward(dropout->forward(act(linear1->forward(x), activation)));
  return norm2->forward(x + dropout->forward(ff));
}

TorchTimeEmbeddingImpl::TorchTimeEmbeddingImpl(int d) {
  linear1 = register_module("linear1", torch::nn::Linear(d, d));
  linear2 = register_module("linear2", torch::nn::Linear(d, d));
}

TorchHeadImpl::TorchHeadImpl(int d, int o) {
  merge = register_module("merge", torch::nn::Linear(2 * d, d));
  film = register_module("film", torch::nn::Linear(d, 2 * d));
  out = register_module("out", torch::nn::Linear(d, o));
}

TorchStageNetworkImpl::TorchStageNetworkImpl(const Architecture& a, double dropout) : arch(a) {
  const int in = a.input_dim * (a.self_condition ? 2 : 1);
  input = register_module("input", torch::nn::Linear(in, a.d_model));
  time = register_module("time", TorchTimeEmbedding(a.d_model));
  layers = register_module("layers", torch::nn::ModuleList());
  for (int l = 0; l < a.layers; ++l) {
    TorchDecoderLayer layer(a);
    layer->dropout->options.p(dropout);
    layers->push_back(layer);
  }
  head = register_module("head", TorchHead(a.d_model, a.output_dim));
  positions = register_buffer("positions", sinusoid(a.max_tokens, a.d_model));
  time_table = register_buffer("time_table", sinusoid(a.train_steps, a.d_model));
}

torch::Tensor TorchStageNetworkImpl::forward(const torch::Tensor& x_t, const torch::Tensor& self_cond,
                                             const torch::Tensor& t, const torch::Tensor& key_padding) {
  const auto tokens = x_t.size(1);
  auto in = arch.self_condition ? torch::cat({x_t, self_cond}, -1) : x_t;
  auto temb = time->linear2->forward(torch::silu(time->linear1->forward(time_table.index_select(0, t))));
  auto emb = input->forward(in);                                                // [batch, tokens, d]
  auto h = (emb + positions.slice(0, 0, tokens).unsqueeze(0)).transpose(0, 1);  // [tokens, batch, d]
  for (const auto& m : *layers) h = m->as<TorchDecoderLayerImpl>()->forward(h, temb, key_padding);
  h = h.transpose(0, 1);  // [batch, tokens, d]
  auto merged = head->merge->forward(torch::cat({emb, h}, -1));
  auto ss = head->film->forward(torch::silu(temb)).unsqueeze(1);  // [batch, 1, 2d]
  auto scale = ss.slice(-1, 0, arch.d_model), shift = ss.slice(-1, arch.d_model, 2 * arch.d_model);
  merged = act(merged * (1 + scale) + shift, arch.activation);
  return head->out->forward(merged + h);
}

SafetensorsFile export_model_file(TorchStageNetwork& net, bool f16) {
  SafetensorsFile f;
  f.metadata["waymark_model"] = architecture_json(net->arch);
  torch::NoGradGuard ng;
  for (const auto& p : net->named_parameters()) {
    auto t = p.value().detach().to(torch::kCPU).to(torch::kFloat32).contiguous();
    std::vector<float> v(t.data_ptr<float>(), t.data_ptr<float>() + t.numel());
    std::vector<std::int64_t> shape(t.sizes().begin(), t.sizes().end());
    f.tensors[p.key()] = f16 ? make_f16(v, shape) : make_f32(v, shape);
  }
  return f;
}

}  // namespace waymark
