#include "training/torch_network.h"

#include <cmath>
#include <limits>

#include "core/error.h"
#include "diffusion/schedule.h"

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
                                             const torch::Tensor& key_padding, const torch::Tensor& attn_mask) {
  auto att = std::get<0>(self_attn->forward(h, h, h, key_padding, /*need_weights=*/false, attn_mask));
  if (time.defined()) att = att + time_proj->forward(time).unsqueeze(0);  // the time memory, after attention
  auto x = norm1->forward(h + dropout->forward(att));
  auto ff = linear2->forward(dropout->forward(act(linear1->forward(x), activation)));
  return norm2->forward(x + dropout->forward(ff));
}

TorchTimeEmbeddingImpl::TorchTimeEmbeddingImpl(int d) {
  linear1 = register_module("linear1", torch::nn::Linear(d, d));
  linear2 = register_module("linear2", torch::nn::Linear(d, d));
}

TorchHeadImpl::TorchHeadImpl(int d, int o, int buckets, int taps, bool mix) {
  merge = register_module("merge", torch::nn::Linear(2 * d, d));
  film = register_module("film", torch::nn::Linear(d, 2 * d));
  out = register_module("out", torch::nn::Linear(d, o));
  // Zero: the network starts as the plain x₀ predictor it may be warm-started from.
  if (buckets > 0) xt_kernel = register_parameter("xt_kernel", torch::zeros({buckets, taps, o}));
  if (buckets > 0 && mix) {
    xt_kernel_in = register_parameter("xt_kernel_in", torch::eye(o));
    xt_kernel_out = register_parameter("xt_kernel_out", torch::eye(o));
  }
}

TorchLengthHeadImpl::TorchLengthHeadImpl(int d, int classes) {
  token = register_parameter("token", torch::randn({d}));
  out = register_module("out", torch::nn::Linear(d, classes));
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
  head = register_module("head", TorchHead(a.d_model, a.output_dim * a.hypotheses, a.xt_kernel > 0 ? a.xt_kernel_buckets : 0,
                                           2 * a.xt_kernel + 1, a.xt_kernel_mix));
  cond = register_module("cond", torch::nn::ModuleList());
  for (int d : a.prefix) cond->push_back(torch::nn::Linear(d, a.d_model));
  if (a.frame_cond > 0) frame_cond = register_module("frame_cond", torch::nn::Linear(a.frame_cond, a.d_model));
  if (a.length_classes > 0) length = register_module("length", TorchLengthHead(a.d_model, a.length_classes));
  positions = register_buffer("positions", sinusoid(a.max_tokens, a.d_model));
  time_table = register_buffer("time_table", sinusoid(a.train_steps, a.d_model));
  const NoiseSchedule sch = NoiseSchedule::cosine(a.train_steps);
  alpha_bar = register_buffer("alpha_bar", torch::tensor(sch.alpha_bar, torch::kFloat64).to(torch::kFloat32));
  // Not a buffer: derived from the run's normalization (set_skip_sigmas), so checkpoints and
  // model files stay as they were.
  skip_sd = torch::full({a.output_dim}, a.skip_sigma, torch::kFloat64);
  if (a.hypotheses > 1)
    hypothesis_wins = register_buffer("hypothesis_wins", torch::full({a.hypotheses}, 1.0 / a.hypotheses));
}

void TorchStageNetworkImpl::set_skip_sigmas(const std::vector<double>& sd) {
  if (sd.empty()) return;
  TORCH_CHECK(static_cast<std::int64_t>(sd.size()) == skip_sd.numel(), "set_skip_sigmas: one σ per output");
  skip_sd = torch::tensor(sd, torch::kFloat64);
}

torch::Tensor TorchStageNetworkImpl::prefix_tokens(const TorchConditions& c) {
  TORCH_CHECK(static_cast<int>(c.prefix.size()) == arch.prefix_tokens(), "wrong number of prefix conditions");
  std::vector<torch::Tensor> toks;
  for (std::size_t j = 0; j < c.prefix.size(); ++j)
    toks.push_back(cond[j]->as<torch::nn::LinearImpl>()->forward(c.prefix[j]).unsqueeze(1));
  return torch::cat(toks, 1);  // [batch, P, d]
}

torch::Tensor TorchStageNetworkImpl::run_layers(torch::Tensor h, const torch::Tensor& temb,
                                                const torch::Tensor& key_padding) {
  torch::Tensor mask;
  if (arch.causal) {
    const auto S = h.size(0);
    // Additive float mask: LibTorch 1.13's C++ attention adds attn_mask to the scores, so a
    // bool mask would add 1 instead of masking.
    const auto on = h.options();
    mask = torch::zeros({S, S}, on).masked_fill(torch::ones({S, S}, on.dtype(torch::kBool)).triu(1),
                                                -std::numeric_limits<float>::infinity());
  }
  for (const auto& m : *layers) h = m->as<TorchDecoderLayerImpl>()->forward(h, temb, key_padding, mask);
  return h;
}

torch::Tensor TorchStageNetworkImpl::length_logits(const TorchConditions& c) {
  auto toks = prefix_tokens(c);
  const auto batch = toks.size(0), P = toks.size(1);
  toks = torch::cat({length->token.view({1, 1, -1}).expand({batch, 1, arch.d_model}), toks.slice(1, 1, P)}, 1);
  auto h = (toks + positions.slice(0, 0, P).unsqueeze(0)).transpose(0, 1);
  h = run_layers(h, {}, {});
  auto logits = length->out->forward(h[0]);
  if (arch.length_min > 0) {
    auto m = torch::zeros({arch.length_classes}, logits.options().dtype(torch::kBool));
    m.slice(0, 0, arch.length_min).fill_(true);
    logits = logits.masked_fill(m, -std::numeric_limits<float>::infinity());
  }
  return logits;
}

torch::Tensor TorchStageNetworkImpl::forward(const torch::Tensor& x_t, const torch::Tensor& self_cond,
                                             const torch::Tensor& t, const torch::Tensor& key_padding,
                                             const TorchConditions& c) {
  const auto batch = x_t.size(0), tokens = x_t.size(1);
  const int P = arch.prefix_tokens();
  // ᾱ per sample [batch, 1, 1] (double) and the Wiener gain of diffusion/model.h on it.
  const auto ab = alpha_bar.index_select(0, t).to(torch::kFloat64).view({-1, 1, 1});
  const auto gain = [&](const torch::Tensor& sd) { return ab.sqrt() * sd * sd / (ab * sd * sd + 1 - ab); };
  const auto gated =
      arch.input_gate > 0 ? x_t * gain(torch::full({1}, arch.input_gate, torch::kFloat64)).to(torch::kFloat32) : x_t;
  auto in = arch.self_condition ? torch::cat({gated, self_cond}, -1) : gated;
  auto temb = time->linear2->forward(torch::silu(time->linear1->forward(time_table.index_select(0, t))));
  auto emb = input->forward(in);  // [batch, tokens, d]
  if (arch.frame_cond > 0) emb = emb + frame_cond->forward(c.frame);
  auto seq = P ? torch::cat({prefix_tokens(c), emb}, 1) : emb;
  const auto S = seq.size(1);
  auto h = (seq + positions.slice(0, 0, S).unsqueeze(0)).transpose(0, 1);  // [S, batch, d]
  torch::Tensor pad = key_padding;
  if (pad.defined() && P) pad = torch::cat({torch::zeros({batch, P}, key_padding.options()), key_padding}, 1);
  h = run_layers(h, temb, pad);
  h = h.transpose(0, 1).slice(1, P, P + tokens);  // [batch, tokens, d]
  auto merged = head->merge->forward(torch::cat({emb, h}, -1));
  auto ss = head->film->forward(torch::silu(temb)).unsqueeze(1);  // [batch, 1, 2d]
  auto scale = ss.slice(-1, 0, arch.d_model), shift = ss.slice(-1, arch.d_model, 2 * arch.d_model);
  merged = act(merged * (1 + scale) + shift, arch.activation);
  auto y = head->out->forward(merged + h);
  if (arch.skip_sigma > 0) {
    const auto sd = skip_sd.to(y.device()).view({1, 1, -1});  // [1, 1, D]: skip_sigma or per dimension
    const auto k = gain(sd);
    const auto c_out = arch.skip_posterior ? 1 - ab.sqrt() * k : sd * (1 - ab).sqrt() / (ab * sd * sd + 1 - ab).sqrt();
    y = k.to(torch::kFloat32) * x_t + c_out.to(torch::kFloat32) * y;
  }
  if (arch.xt_kernel > 0) {  // diffusion/model.cpp: F + Σ_k K_t[k] ⊙ r[n + k − R], r = x_t − √ᾱ·F
    const int R = arch.xt_kernel, taps = 2 * R + 1, nb = arch.xt_kernel_buckets;
    const auto tc = t.to(torch::kCPU).contiguous();
    std::vector<float> w;
    for (std::int64_t b = 0; b < batch; ++b)
      for (double v : xt_kernel_weights(arch, static_cast<int>(tc[b].item<std::int64_t>())))
        w.push_back(static_cast<float>(v));
    const auto lam = torch::tensor(w).view({batch, nb}).to(y.device());
    const auto K = lam.matmul(head->xt_kernel.view({nb, -1})).view({batch, taps, -1});  // [batch, taps, D]
    auto r = x_t - ab.sqrt().to(torch::kFloat32) * y;
    if (key_padding.defined()) r = r.masked_fill(key_padding.unsqueeze(-1), 0.0);
    if (arch.xt_kernel_mix) r = r.matmul(head->xt_kernel_in.t());
    const auto rp = torch::constant_pad_nd(r, {0, 0, R, R});  // [batch, tokens + 2R, D]
    auto corr = torch::zeros_like(y);
    for (int k = 0; k < taps; ++k) corr = corr + rp.slice(1, k, k + tokens) * K.select(1, k).unsqueeze(1);
    if (arch.xt_kernel_mix) corr = corr.matmul(head->xt_kernel_out.t());
    y = y + corr;
  }
  return y;
}

void renormalize(TorchStageNetworkImpl& net, const Normalization& from, const Normalization& to) {
  const Eigen::Index D = net.arch.output_dim;
  if (net.arch.input_dim != D || from.mean.size() != D || to.mean.size() != D)
    throw Error("renormalize: the statistics have " + std::to_string(from.mean.size()) + " and " +
                std::to_string(to.mean.size()) + " dimensions, the network " + std::to_string(D));
  // Each statistics' A and B from the normalization itself: n(0) = B, n(1) − n(0) = A.
  RowMatrix raw(2, D);
  raw.row(0).setZero();
  raw.row(1).setOnes();
  const RowMatrix nf = from.normalize(raw), nt = to.normalize(raw);
  std::vector<double> r(static_cast<std::size_t>(D)), c(r.size());
  for (Eigen::Index d = 0; d < D; ++d) {
    const double a0 = static_cast<double>(nf(1, d)) - nf(0, d), b0 = nf(0, d);
    const double a1 = static_cast<double>(nt(1, d)) - nt(0, d), b1 = nt(0, d);
    r[static_cast<std::size_t>(d)] = a1 / a0;
    c[static_cast<std::size_t>(d)] = b1 - a1 / a0 * b0;
  }
  torch::NoGradGuard ng;
  torch::Tensor ow = net.head->out->weight, ob = net.head->out->bias, iw = net.input->weight, ib = net.input->bias;
  const auto rt = torch::tensor(r, torch::kFloat64).to(torch::kFloat32).to(ow.device());
  const auto ct = torch::tensor(c, torch::kFloat64).to(torch::kFloat32).to(ow.device());
  const std::int64_t H = ow.size(0) / D, inputs = iw.size(1) / D;
  const auto rh = rt.repeat({H}), ch = ct.repeat({H});
  ow.mul_(rh.unsqueeze(1));
  ob.mul_(rh).add_(ch);
  const auto ri = rt.repeat({inputs}), ci = ct.repeat({inputs});
  ib.sub_(iw.matmul(ci / ri));
  iw.div_(ri.unsqueeze(0));
}

namespace {
void put_parameters(SafetensorsFile& f, torch::nn::Module& m, bool f16, bool with_buffers_named_codebooks) {
  torch::NoGradGuard ng;
  auto put = [&](const std::string& name, const torch::Tensor& value) {
    auto t = value.detach().to(torch::kCPU).to(torch::kFloat32).contiguous();
    std::vector<float> v(t.data_ptr<float>(), t.data_ptr<float>() + t.numel());
    std::vector<std::int64_t> shape(t.sizes().begin(), t.sizes().end());
    f.tensors[name] = f16 ? make_f16(v, shape) : make_f32(v, shape);
  };
  for (const auto& p : m.named_parameters()) put(p.key(), p.value());
  if (with_buffers_named_codebooks)
    for (const auto& b : m.named_buffers())
      if (b.key() == "codebooks") put(b.key(), b.value());
}
}  // namespace

SafetensorsFile export_model_file(TorchStageNetwork& net, bool f16, const Normalization& norm) {
  SafetensorsFile f;
  f.metadata["waymark_model"] = architecture_json(net->arch);
  if (!norm.empty()) f.metadata["waymark_normalization"] = normalization_json(norm);
  put_parameters(f, *net, f16, false);
  return f;
}

TorchMlpImpl::TorchMlpImpl(const std::vector<std::pair<int, int>>& io, Activation a) : activation(a) {
  for (std::size_t i = 0; i < io.size(); ++i)
    linears.push_back(register_module("l" + std::to_string(i + 1), torch::nn::Linear(io[i].first, io[i].second)));
}

torch::Tensor TorchMlpImpl::forward(torch::Tensor x) {
  for (std::size_t i = 0; i < linears.size(); ++i) {
    x = linears[i]->forward(x);
    if (i + 1 < linears.size()) x = act(x, activation);
  }
  return x;
}

TorchPartVqVaeImpl::TorchPartVqVaeImpl(const VqArchitecture& a) : arch(a) {
  encoders = register_module("encoders", torch::nn::ModuleList());
  for (const auto& cols : a.parts)
    encoders->push_back(TorchMlp(
        std::vector<std::pair<int, int>>{
            {static_cast<int>(cols.size()), a.hidden}, {a.hidden, a.hidden}, {a.hidden, a.latent}},
        a.activation));
  const int P = static_cast<int>(a.parts.size());
  decoder = register_module(
      "decoder", TorchMlp(
                     std::vector<std::pair<int, int>>{
                         {P * a.latent, a.hidden}, {a.hidden, a.hidden}, {a.hidden, a.hidden}, {a.hidden, a.input_dim}},
                     a.activation));
  codebooks = register_buffer("codebooks", torch::randn({P, a.codes, a.latent}) * 0.1);
  cluster_size = register_buffer("cluster_size", torch::ones({P, a.codes}));
  embed_sum = register_buffer("embed_sum", codebooks.clone());
}

torch::Tensor TorchPartVqVaeImpl::encode(const torch::Tensor& x) {
  std::vector<torch::Tensor> z;
  for (std::size_t p = 0; p < arch.parts.size(); ++p) {
    auto cols =
        torch::tensor(std::vector<std::int64_t>(arch.parts[p].begin(), arch.parts[p].end())).to(x.device());
    z.push_back(encoders[p]->as<TorchMlpImpl>()->forward(x.index_select(1, cols)).unsqueeze(1));
  }
  return torch::cat(z, 1);
}

torch::Tensor TorchPartVqVaeImpl::nearest(const torch::Tensor& z) {
  // [batch, P, 1, L] − [1, P, K, L] -> squared distances [batch, P, K]
  auto d = (z.unsqueeze(2) - codebooks.unsqueeze(0)).pow(2).sum(-1);
  return d.argmin(-1);
}

torch::Tensor TorchPartVqVaeImpl::decode(const torch::Tensor& zq) { return decoder->forward(zq.flatten(1)); }

void TorchPartVqVaeImpl::ema_update(const torch::Tensor& z, const torch::Tensor& codes, double decay) {
  torch::NoGradGuard ng;
  const auto P = codebooks.size(0), K = codebooks.size(1);
  auto onehot = torch::one_hot(codes, K).to(torch::kFloat32);  // [batch, P, K]
  auto count = onehot.sum(0);                                  // [P, K]
  auto sum = torch::einsum("bpk,bpl->pkl", {onehot, z.detach()});
  cluster_size.mul_(decay).add_(count, 1 - decay);
  embed_sum.mul_(decay).add_(sum, 1 - decay);
  auto n = cluster_size.sum(1, true);
  auto smoothed = (cluster_size + 1e-5) / (n + K * 1e-5) * n;
  codebooks.copy_(embed_sum / smoothed.unsqueeze(-1));
  // Restart dead codes at random encodings of this batch.
  // (The mask is read on the CPU: one transfer, not one per code, on a GPU.)
  auto dead = (cluster_size < 1e-3).to(torch::kCPU);
  if (dead.any().item<bool>()) {
    auto pick = torch::randint(z.size(0), {P, K}, torch::kInt64);
    auto is_dead = dead.accessor<bool, 2>();
    for (std::int64_t p = 0; p < P; ++p)
      for (std::int64_t k = 0; k < K; ++k)
        if (is_dead[p][k]) {
          codebooks[p][k].copy_(z[pick[p][k].item<std::int64_t>()][p]);
          embed_sum[p][k].copy_(codebooks[p][k]);
          cluster_size[p][k].fill_(1.0);
        }
  }
}

SafetensorsFile export_vq_file(TorchPartVqVae& vq, bool f16, const Normalization& norm) {
  SafetensorsFile f;
  f.metadata["waymark_model"] = vq_architecture_json(vq->arch);
  if (!norm.empty()) f.metadata["waymark_normalization"] = normalization_json(norm);
  put_parameters(f, *vq, f16, true);
  return f;
}

}  // namespace waymark
