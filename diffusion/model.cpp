#include "diffusion/model.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>

#include "core/error.h"
#include "diffusion/model_io.h"
#include "diffusion/schedule.h"

namespace waymark {
using model_io::activate;
using nlohmann::json;

namespace {

json arch_json_object(const Architecture& a) {
  json j = {{"format_version", a.format_version},
          {"stage", a.stage},
          {"input_dim", a.input_dim},
          {"output_dim", a.output_dim},
          {"d_model", a.d_model},
          {"layers", a.layers},
          {"heads", a.heads},
          {"ff", a.ff},
          {"max_tokens", a.max_tokens},
          {"train_steps", a.train_steps},
          {"self_condition", a.self_condition},
          {"activation", a.activation == Activation::Elu ? "elu" : "silu"},
          {"prefix", a.prefix},
          {"frame_cond", a.frame_cond},
          {"length_classes", a.length_classes},
          {"length_min", a.length_min},
          {"causal", a.causal},
          {"skip_sigma", a.skip_sigma}};
  if (a.skip_per_dim) j["skip_per_dim"] = true;  // only when set: older files' text stays as it was
  if (a.skip_posterior) j["skip_posterior"] = true;
  if (a.input_gate > 0) j["input_gate"] = a.input_gate;
  if (a.xt_kernel > 0) {
    j["xt_kernel"] = a.xt_kernel;
    j["xt_kernel_buckets"] = a.xt_kernel_buckets;
    if (a.xt_kernel_mix) j["xt_kernel_mix"] = true;
  }
  if (a.hypotheses > 1) {
    j["hypotheses"] = a.hypotheses;
    if (!a.hypothesis_weights.empty()) j["hypothesis_weights"] = a.hypothesis_weights;
  }
  return j;
}

json vec_json(const Vecf& v) { return std::vector<float>(v.data(), v.data() + v.size()); }

}  // namespace

Architecture parse_architecture(const std::string& text, const std::string& source) {
  json j;
  try {
    j = json::parse(text);
  } catch (const json::exception& e) {
    throw Error(source + ": __metadata__.waymark_model is not valid JSON: " + e.what());
  }
  Architecture a;
  auto get = [&](const char* k, int& v) {
    if (!j.contains(k) || !j[k].is_number_integer() || j[k].get<long long>() <= 0 || j[k].get<long long>() > 1000000)
      throw Error(source + ": waymark_model." + k + " must be a positive integer");
    v = j[k].get<int>();
  };
  get("format_version", a.format_version);
  if (a.format_version != 1)
    throw Error(source + ": model format version " + std::to_string(a.format_version) +
                " is not supported (this build reads 1)");
  get("input_dim", a.input_dim);
  get("output_dim", a.output_dim);
  get("d_model", a.d_model);
  get("layers", a.layers);
  get("heads", a.heads);
  get("ff", a.ff);
  get("max_tokens", a.max_tokens);
  get("train_steps", a.train_steps);
  if (a.d_model % a.heads) throw Error(source + ": d_model is not divisible by heads");
  a.stage = j.value("stage", std::string("unknown"));
  try {
    a.self_condition = j.value("self_condition", true);
    a.prefix = j.value("prefix", std::vector<int>{});
    a.frame_cond = j.value("frame_cond", 0);
    a.length_classes = j.value("length_classes", 0);
    a.length_min = j.value("length_min", 0);
    a.causal = j.value("causal", false);
    a.skip_sigma = j.value("skip_sigma", 0.0);
    a.skip_per_dim = j.value("skip_per_dim", false);
    a.skip_posterior = j.value("skip_posterior", false);
    a.input_gate = j.value("input_gate", 0.0);
    a.xt_kernel = j.value("xt_kernel", 0);
    a.xt_kernel_buckets = j.value("xt_kernel_buckets", 8);
    a.xt_kernel_mix = j.value("xt_kernel_mix", false);
    a.hypotheses = j.value("hypotheses", 1);
    a.hypothesis_weights = j.value("hypothesis_weights", std::vector<double>{});
  } catch (const json::exception& e) {
    throw Error(source + ": waymark_model has a field of the wrong type: " + e.what());
  }
  for (int d : a.prefix)
    if (d <= 0 || d > 1000000) throw Error(source + ": waymark_model.prefix dims must be positive");
  if (a.frame_cond < 0 || a.length_classes < 0 || a.length_min < 0 ||
      (a.length_classes > 0 && a.length_min >= a.length_classes))
    throw Error(source + ": waymark_model frame_cond / length_classes / length_min out of range");
  if (a.length_classes > 0 && a.prefix.empty()) throw Error(source + ": a length head needs prefix condition tokens");
  if (!(a.skip_sigma >= 0 && a.skip_sigma < 100)) throw Error(source + ": waymark_model.skip_sigma out of range");
  if (a.skip_sigma > 0 && a.input_dim != a.output_dim)
    throw Error(source + ": waymark_model.skip_sigma needs equal input and output widths");
  if (a.skip_per_dim && !(a.skip_sigma > 0))
    throw Error(source + ": waymark_model.skip_per_dim needs skip_sigma > 0 (the value of dimensions without a range)");
  if (!(a.input_gate >= 0 && a.input_gate < 100)) throw Error(source + ": waymark_model.input_gate out of range");
  if (a.skip_posterior && !(a.skip_sigma > 0))
    throw Error(source + ": waymark_model.skip_posterior needs skip_sigma > 0 (the spread around the network's mean)");
  if (a.xt_kernel < 0 || a.xt_kernel > 32)
    throw Error(source + ": waymark_model.xt_kernel must lie in 0..32 (frames each side)");
  if (a.xt_kernel > 0 && (a.xt_kernel_buckets < 2 || a.xt_kernel_buckets > 64))
    throw Error(source + ": waymark_model.xt_kernel_buckets must lie in 2..64");
  if (a.xt_kernel > 0 && a.input_dim != a.output_dim)
    throw Error(source + ": waymark_model.xt_kernel needs equal input and output widths");
  if (a.xt_kernel_mix && a.xt_kernel == 0) throw Error(source + ": waymark_model.xt_kernel_mix needs xt_kernel > 0");
  if (a.xt_kernel > 0 && a.skip_sigma > 0)
    throw Error(source + ": waymark_model.xt_kernel and skip_sigma cannot be combined");
  if (a.hypotheses < 1 || a.hypotheses > 16) throw Error(source + ": waymark_model.hypotheses must lie in 1..16");
  if (a.hypotheses > 1 && (a.skip_sigma > 0 || a.xt_kernel > 0))
    throw Error(source + ": waymark_model.hypotheses cannot be combined with skip_sigma or xt_kernel");
  if (!a.hypothesis_weights.empty()) {
    double sum = 0;
    for (double w : a.hypothesis_weights) {
      if (!(w >= 0 && w <= 1)) throw Error(source + ": waymark_model.hypothesis_weights must lie in [0, 1]");
      sum += w;
    }
    if (static_cast<int>(a.hypothesis_weights.size()) != a.hypotheses || !(std::abs(sum - 1) < 1e-3))
      throw Error(source + ": waymark_model.hypothesis_weights must be one weight per hypothesis, summing to 1");
  }
  if (a.prefix_tokens() >= a.max_tokens) throw Error(source + ": max_tokens must exceed the prefix token count");
  const std::string act = j.value("activation", std::string("elu"));
  if (act == "elu")
    a.activation = Activation::Elu;
  else if (act == "silu")
    a.activation = Activation::Silu;
  else
    throw Error(source + ": unknown activation \"" + act + "\"");
  return a;
}

std::string architecture_json(const Architecture& a) { return arch_json_object(a).dump(); }

double wiener_gain(double alpha_bar, double sigma) {
  const double s2 = sigma * sigma;
  return std::sqrt(alpha_bar) * s2 / (alpha_bar * s2 + 1 - alpha_bar);
}

std::vector<double> xt_kernel_weights(const Architecture& a, int t) {
  const int nb = a.xt_kernel_buckets;
  std::vector<double> w(static_cast<std::size_t>(nb), 0.0);
  const double T1 = a.train_steps - 1;
  auto center = [&](int b) { return T1 * (static_cast<double>(b) / (nb - 1)) * (static_cast<double>(b) / (nb - 1)); };
  const double tt = std::clamp(static_cast<double>(t), 0.0, T1);
  int b = 0;
  while (b < nb - 2 && center(b + 1) < tt) ++b;
  const double c0 = center(b), c1 = center(b + 1);
  const double u = c1 > c0 ? std::clamp((tt - c0) / (c1 - c0), 0.0, 1.0) : 0.0;
  w[static_cast<std::size_t>(b)] = 1 - u;
  w[static_cast<std::size_t>(b + 1)] = u;
  return w;
}

int draw_hypothesis(const Architecture& a, double u) {
  const int K = a.hypotheses;
  if (K <= 1) return 0;
  double c = 0;
  for (int k = 0; k < K - 1; ++k) {
    c += a.hypothesis_weights.empty() ? 1.0 / K : a.hypothesis_weights[static_cast<std::size_t>(k)];
    if (u < c) return k;
  }
  return K - 1;
}

std::vector<double> skip_sigmas(const Architecture& a, const Normalization& n) {
  if (!a.skip_per_dim) return {};
  if (n.mean.size() != a.output_dim)
    throw Error("skip_per_dim: needs the normalization of the " + std::to_string(a.output_dim) + " outputs");
  std::vector<double> s(static_cast<std::size_t>(a.output_dim));
  for (int c = 0; c < a.output_dim; ++c) {
    const double range = static_cast<double>(n.max[c]) - n.min[c];
    s[static_cast<std::size_t>(c)] = range > 1e-8 ? 2.0 / range : a.skip_sigma;
  }
  return s;
}

RowMatrix Normalization::normalize(const RowMatrix& x) const {
  if (empty()) return x;
  RowMatrix y(x.rows(), x.cols());
  for (Eigen::Index c = 0; c < x.cols(); ++c) {
    const float range = max[c] - min[c] > 1e-8f ? max[c] - min[c] : 1.0f;
    y.col(c) = (((x.col(c).array() - mean[c]) / std[c] - min[c]) * (2.0f / range) - 1.0f).matrix();
  }
  return y;
}

RowMatrix Normalization::denormalize(const RowMatrix& x) const {
  if (empty()) return x;
  RowMatrix y(x.rows(), x.cols());
  for (Eigen::Index c = 0; c < x.cols(); ++c) {
    const float range = max[c] - min[c] > 1e-8f ? max[c] - min[c] : 1.0f;
    y.col(c) = (((x.col(c).array() + 1.0f) * (range / 2.0f) + min[c]) * std[c] + mean[c]).matrix();
  }
  return y;
}

std::string normalization_json(const Normalization& n) {
  return json{{"mean", vec_json(n.mean)}, {"std", vec_json(n.std)}, {"min", vec_json(n.min)}, {"max", vec_json(n.max)}}
      .dump();
}

Normalization parse_normalization(const std::string& text, int dim, const std::string& source) {
  Normalization n;
  try {
    const json j = json::parse(text);
    for (auto [key, v] :
         {std::pair<const char*, Vecf*>{"mean", &n.mean}, {"std", &n.std}, {"min", &n.min}, {"max", &n.max}}) {
      const std::vector<float> f = j.at(key).get<std::vector<float>>();
      if (static_cast<int>(f.size()) != dim)
        throw Error(source + ": waymark_normalization." + key + " has " + std::to_string(f.size()) +
                    " values, the model has " + std::to_string(dim) + " outputs");
      *v = Eigen::Map<const Vecf>(f.data(), dim);
    }
  } catch (const json::exception& e) {
    throw Error(source + ": __metadata__.waymark_normalization is malformed: " + e.what());
  }
  for (int i = 0; i < dim; ++i)
    if (!(n.std[i] > 0) || !std::isfinite(n.mean[i]) || !std::isfinite(n.min[i]) || !std::isfinite(n.max[i]))
      throw Error(source + ": waymark_normalization has a non-finite value or a std <= 0 at output " +
                  std::to_string(i));
  return n;
}

StageNetwork StageNetwork::from_file(const SafetensorsFile& file, const std::string& source) {
  auto it = file.metadata.find("waymark_model");
  if (it == file.metadata.end()) throw Error(source + ": not a Waymark model (no __metadata__.waymark_model)");
  StageNetwork n;
  n.arch_ = parse_architecture(it->second, source);
  const Architecture& a = n.arch_;
  model_io::Reader r(file, source);
  const int in = a.input_dim * (a.self_condition ? 2 : 1), d = a.d_model;
  n.input_ = r.linear("input", d, in);
  n.time1_ = r.linear("time.linear1", d, d);
  n.time2_ = r.linear("time.linear2", d, d);
  for (int l = 0; l < a.layers; ++l) {
    const std::string p = "layers." + std::to_string(l);
    DecoderLayer L;
    L.self_attn.heads = a.heads;
    L.self_attn.causal = a.causal;
    L.self_attn.in_proj = {r.tensor(p + ".self_attn.in_proj_weight", {3 * d, d}),
                           r.tensor(p + ".self_attn.in_proj_bias", {3 * d}).col(0)};
    L.self_attn.out_proj = r.linear(p + ".self_attn.out_proj", d, d);
    L.time_proj = r.linear(p + ".time_proj", d, d);
    L.linear1 = r.linear(p + ".linear1", a.ff, d);
    L.linear2 = r.linear(p + ".linear2", d, a.ff);
    L.norm1 = r.norm(p + ".norm1", d);
    L.norm2 = r.norm(p + ".norm2", d);
    n.layers_.push_back(std::move(L));
  }
  n.merge_ = r.linear("head.merge", d, 2 * d);
  n.film_ = r.linear("head.film", 2 * d, d);
  n.out_ = r.linear("head.out", a.output_dim * a.hypotheses, d);
  for (int k = 0; a.hypotheses > 1 && k < a.hypotheses; ++k)
    n.hypothesis_out_.push_back({n.out_.weight.middleRows(static_cast<Eigen::Index>(k) * a.output_dim, a.output_dim),
                                 n.out_.bias.segment(static_cast<Eigen::Index>(k) * a.output_dim, a.output_dim)});
  if (a.xt_kernel > 0) n.xt_kernel_ = r.tensor("head.xt_kernel", {a.xt_kernel_buckets, 2 * a.xt_kernel + 1, a.output_dim});
  if (a.xt_kernel_mix) {
    n.xt_kernel_in_ = r.tensor("head.xt_kernel_in", {a.output_dim, a.output_dim});
    n.xt_kernel_out_ = r.tensor("head.xt_kernel_out", {a.output_dim, a.output_dim});
  }
  for (int j = 0; j < a.prefix_tokens(); ++j)
    n.cond_.push_back(r.linear("cond." + std::to_string(j), d, a.prefix[static_cast<std::size_t>(j)]));
  if (a.frame_cond > 0) n.frame_cond_ = r.linear("frame_cond", d, a.frame_cond);
  if (a.length_classes > 0) {
    n.length_token_ = r.tensor("length.token", {d}).col(0);
    n.length_out_ = r.linear("length.out", a.length_classes, d);
  }
  r.reject_unexpected();
  r.metadata(a.output_dim, n.norm_, n.extra_metadata);
  n.positions_ = sinusoid_table(a.max_tokens, d);
  n.time_table_ = sinusoid_table(a.train_steps, d);
  n.alpha_bar_ = NoiseSchedule::cosine(a.train_steps).alpha_bar;
  if (a.skip_per_dim && n.norm_.empty())
    throw Error(source + ": waymark_model.skip_per_dim needs the file's waymark_normalization (its ranges)");
  n.set_normalization(n.norm_);
  return n;
}

StageNetwork StageNetwork::load(const std::filesystem::path& path) {
  return from_file(read_safetensors(path), path.string());
}

StageNetwork StageNetwork::random(const Architecture& a, std::uint64_t seed) {
  SafetensorsFile f;
  f.metadata["waymark_model"] = architecture_json(a);
  model_io::RandomWriter w(f, seed);
  const int in = a.input_dim * (a.self_condition ? 2 : 1), d = a.d_model;
  w.linear("input", d, in);
  w.linear("time.linear1", d, d);
  w.linear("time.linear2", d, d);
  for (int l = 0; l < a.layers; ++l) {
    const std::string p = "layers." + std::to_string(l);
    w.tensor(p + ".self_attn.in_proj_weight", {3 * d, d}, 1.0 / std::sqrt(static_cast<double>(d)));
    w.tensor(p + ".self_attn.in_proj_bias", {3 * d}, 0.02);
    w.linear(p + ".self_attn.out_proj", d, d);
    w.linear(p + ".time_proj", d, d);
    w.linear(p + ".linear1", a.ff, d);
    w.linear(p + ".linear2", d, a.ff);
    w.norm(p + ".norm1", d);
    w.norm(p + ".norm2", d);
  }
  w.linear("head.merge", d, 2 * d);
  w.linear("head.film", 2 * d, d);
  w.linear("head.out", a.output_dim * a.hypotheses, d);
  if (a.xt_kernel > 0) w.tensor("head.xt_kernel", {a.xt_kernel_buckets, 2 * a.xt_kernel + 1, a.output_dim}, 0.05);
  if (a.xt_kernel_mix) {
    w.tensor("head.xt_kernel_in", {a.output_dim, a.output_dim}, 1.0 / std::sqrt(static_cast<double>(a.output_dim)));
    w.tensor("head.xt_kernel_out", {a.output_dim, a.output_dim}, 1.0 / std::sqrt(static_cast<double>(a.output_dim)));
  }
  for (int j = 0; j < a.prefix_tokens(); ++j)
    w.linear("cond." + std::to_string(j), d, a.prefix[static_cast<std::size_t>(j)]);
  if (a.frame_cond > 0) w.linear("frame_cond", d, a.frame_cond);
  if (a.length_classes > 0) {
    w.tensor("length.token", {d}, 1.0);
    w.linear("length.out", a.length_classes, d);
  }
  if (a.skip_per_dim) {  // its σ come from a normalization: the identity one (σ 1) until one is set
    Normalization unit;
    unit.mean = Vecf::Zero(a.output_dim);
    unit.std = Vecf::Ones(a.output_dim);
    unit.min = Vecf::Constant(a.output_dim, -1.0f);
    unit.max = Vecf::Ones(a.output_dim);
    f.metadata["waymark_normalization"] = normalization_json(unit);
  }
  return from_file(f, "random model");
}

SafetensorsFile StageNetwork::to_file(bool f16) const {
  SafetensorsFile f;
  f.metadata["waymark_model"] = architecture_json(arch_);
  model_io::Writer w(f, f16);
  w.linear("input", input_);
  w.linear("time.linear1", time1_);
  w.linear("time.linear2", time2_);
  for (std::size_t l = 0; l < layers_.size(); ++l) {
    const std::string p = "layers." + std::to_string(l);
    const DecoderLayer& L = layers_[l];
    w.tensor(p + ".self_attn.in_proj_weight", L.self_attn.in_proj.weight.data(),
             {L.self_attn.in_proj.weight.rows(), L.self_attn.in_proj.weight.cols()});
    w.tensor(p + ".self_attn.in_proj_bias", L.self_attn.in_proj.bias.data(), {L.self_attn.in_proj.bias.size()});
    w.linear(p + ".self_attn.out_proj", L.self_attn.out_proj);
    w.linear(p + ".time_proj", L.time_proj);
    w.linear(p + ".linear1", L.linear1);
    w.linear(p + ".linear2", L.linear2);
    w.norm(p + ".norm1", L.norm1);
    w.norm(p + ".norm2", L.norm2);
  }
  w.linear("head.merge", merge_);
  w.linear("head.film", film_);
  w.linear("head.out", out_);
  if (arch_.xt_kernel > 0)
    w.tensor("head.xt_kernel", xt_kernel_.data(), {arch_.xt_kernel_buckets, 2 * arch_.xt_kernel + 1, arch_.output_dim});
  if (arch_.xt_kernel_mix) {
    w.tensor("head.xt_kernel_in", xt_kernel_in_.data(), {arch_.output_dim, arch_.output_dim});
    w.tensor("head.xt_kernel_out", xt_kernel_out_.data(), {arch_.output_dim, arch_.output_dim});
  }
  for (std::size_t j = 0; j < cond_.size(); ++j) w.linear("cond." + std::to_string(j), cond_[j]);
  if (arch_.frame_cond > 0) w.linear("frame_cond", frame_cond_);
  if (arch_.length_classes > 0) {
    w.tensor("length.token", length_token_.data(), {length_token_.size()});
    w.linear("length.out", length_out_);
  }
  w.metadata(norm_, extra_metadata);
  return f;
}

EncodedConditions StageNetwork::encode(const Conditions& c, int batch, int tokens, int threads) const {
  const Architecture& a = arch_;
  const std::string who = "model " + a.stage + ": ";
  if (static_cast<int>(c.prefix.size()) != a.prefix_tokens())
    throw Error(who + std::to_string(c.prefix.size()) + " prefix conditions given, the model has " +
                std::to_string(a.prefix_tokens()));
  EncodedConditions e;
  e.batch = batch;
  e.tokens = tokens;
  const int P = a.prefix_tokens();
  e.prefix.resize(static_cast<Eigen::Index>(batch) * P, a.d_model);
  for (int j = 0; j < P; ++j) {
    const RowMatrix& m = c.prefix[static_cast<std::size_t>(j)];
    if (m.rows() != batch || m.cols() != a.prefix[static_cast<std::size_t>(j)])
      throw Error(who + "prefix condition " + std::to_string(j) + " is " + std::to_string(m.rows()) + " x " +
                  std::to_string(m.cols()) + ", expected " + std::to_string(batch) + " x " +
                  std::to_string(a.prefix[static_cast<std::size_t>(j)]));
    const RowMatrix emb = cond_[static_cast<std::size_t>(j)].forward(m, threads);
    for (int b = 0; b < batch; ++b) e.prefix.row(static_cast<Eigen::Index>(b) * P + j) = emb.row(b);
  }
  if (a.frame_cond > 0) {
    if (c.frame.rows() != static_cast<Eigen::Index>(batch) * tokens || c.frame.cols() != a.frame_cond)
      throw Error(who + "the frame condition must be " + std::to_string(batch * tokens) + " x " +
                  std::to_string(a.frame_cond));
    e.frame = frame_cond_.forward(c.frame, threads);
  } else if (c.frame.size()) {
    throw Error(who + "this model takes no frame condition");
  }
  return e;
}

RowMatrix StageNetwork::run_layers(RowMatrix h, const RowMatrix* temb, int batch, int seq,
                                   const std::vector<std::uint8_t>* key_padding, int threads) const {
  for (const DecoderLayer& L : layers_) {
    RowMatrix att = L.self_attn.forward(h, batch, seq, key_padding, threads);
    if (temb) {
      const RowMatrix tp = L.time_proj.forward(*temb, threads);
      for (int b = 0; b < batch; ++b) att.middleRows(static_cast<Eigen::Index>(b) * seq, seq).rowwise() += tp.row(b);
    }
    h = L.norm1.forward(h + att);
    RowMatrix ff = L.linear1.forward(h, threads);
    activate(ff, arch_.activation);
    h = L.norm2.forward(h + L.linear2.forward(ff, threads));
  }
  return h;
}

RowMatrix StageNetwork::length_logits(const EncodedConditions& cond, int threads) const {
  const Architecture& a = arch_;
  if (a.length_classes == 0) throw Error("model " + a.stage + " has no length head");
  const int P = a.prefix_tokens(), batch = cond.batch;
  if (cond.prefix.rows() != static_cast<Eigen::Index>(batch) * P) throw Error("model: conditions of another model");
  RowMatrix h = cond.prefix;
  for (int b = 0; b < batch; ++b) {
    h.row(static_cast<Eigen::Index>(b) * P) = length_token_.transpose();
    h.middleRows(static_cast<Eigen::Index>(b) * P, P) += positions_.topRows(P);
  }
  h = run_layers(std::move(h), nullptr, batch, P, nullptr, threads);
  RowMatrix first(batch, a.d_model);
  for (int b = 0; b < batch; ++b) first.row(b) = h.row(static_cast<Eigen::Index>(b) * P);
  RowMatrix logits = length_out_.forward(first, threads);
  logits.leftCols(std::min(a.length_min, a.length_classes)).setConstant(-std::numeric_limits<float>::infinity());
  return logits;
}

RowMatrix StageNetwork::forward(const RowMatrix& x_t, const RowMatrix& self_cond, const std::vector<int>& t, int batch,
                                int tokens, const std::vector<std::uint8_t>* key_padding,
                                const EncodedConditions* cond, int threads) const {
  const Architecture& a = arch_;
  const int P = a.prefix_tokens(), S = P + tokens;
  if (x_t.cols() != a.input_dim)
    throw Error("model " + a.stage + ": input has " + std::to_string(x_t.cols()) +
                " features per token, the model expects " + std::to_string(a.input_dim));
  if (S > a.max_tokens) throw Error("model " + a.stage + ": too many tokens (" + std::to_string(S) + ")");
  if (static_cast<int>(t.size()) != batch) throw Error("model: one diffusion step per batch element is needed");
  if (x_t.rows() != static_cast<Eigen::Index>(batch) * tokens) throw Error("model: rows != batch x tokens");
  const bool conditioned = P > 0 || a.frame_cond > 0;
  if (conditioned && (!cond || cond->batch != batch || cond->tokens != tokens))
    throw Error("model " + a.stage + ": conditions for this batch are required");
  RowMatrix in = x_t;
  if (a.self_condition) {
    in.resize(x_t.rows(), 2 * a.input_dim);
    in << x_t, self_cond;
  }
  // Time embedding: sinusoid row t -> Linear -> SiLU -> Linear, computed once per call.
  RowMatrix temb(batch, a.d_model);
  for (int b = 0; b < batch; ++b) {
    if (t[static_cast<std::size_t>(b)] < 0 || t[static_cast<std::size_t>(b)] >= a.train_steps)
      throw Error("model: diffusion step out of range");
    temb.row(b) = time_table_.row(t[static_cast<std::size_t>(b)]);
  }
  temb = time1_.forward(temb, threads);
  silu_inplace(temb);
  temb = time2_.forward(temb, threads);
  if (a.input_gate > 0)  // t was checked above
    for (int b = 0; b < batch; ++b)
      in.block(static_cast<Eigen::Index>(b) * tokens, 0, tokens, a.input_dim) *= static_cast<float>(
          wiener_gain(alpha_bar_[static_cast<std::size_t>(t[static_cast<std::size_t>(b)])], a.input_gate));

  RowMatrix emb = input_.forward(in, threads);
  if (a.frame_cond > 0) emb += cond->frame;
  RowMatrix h(static_cast<Eigen::Index>(batch) * S, a.d_model);
  for (int b = 0; b < batch; ++b) {
    const Eigen::Index r = static_cast<Eigen::Index>(b) * S;
    if (P) h.middleRows(r, P) = cond->prefix.middleRows(static_cast<Eigen::Index>(b) * P, P);
    h.middleRows(r + P, tokens) = emb.middleRows(static_cast<Eigen::Index>(b) * tokens, tokens);
    h.middleRows(r, S) += positions_.topRows(S);
  }
  std::vector<std::uint8_t> pad;
  if (key_padding) {
    if (key_padding->size() != static_cast<std::size_t>(x_t.rows()))
      throw Error("model: key padding has the wrong size");
    pad.assign(static_cast<std::size_t>(batch) * static_cast<std::size_t>(S), 0);
    for (int b = 0; b < batch; ++b)
      for (int i = 0; i < tokens; ++i)
        pad[static_cast<std::size_t>(b * S + P + i)] = (*key_padding)[static_cast<std::size_t>(b * tokens + i)];
  }
  h = run_layers(std::move(h), &temb, batch, S, key_padding ? &pad : nullptr, threads);
  RowMatrix hf(static_cast<Eigen::Index>(batch) * tokens, a.d_model);
  for (int b = 0; b < batch; ++b)
    hf.middleRows(static_cast<Eigen::Index>(b) * tokens, tokens) =
        h.middleRows(static_cast<Eigen::Index>(b) * S + P, tokens);
  // FiLM residual head: merge [embedding, output], scale and shift from the time embedding.
  RowMatrix cat(hf.rows(), 2 * a.d_model);
  cat << emb, hf;
  RowMatrix m = merge_.forward(cat, threads);
  RowMatrix tt = temb;
  silu_inplace(tt);
  const RowMatrix ss = film_.forward(tt, threads);  // [batch, 2d]: scale, shift
  for (int b = 0; b < batch; ++b) {
    auto rows = m.middleRows(static_cast<Eigen::Index>(b) * tokens, tokens);
    const auto scale = ss.row(b).head(a.d_model), shift = ss.row(b).tail(a.d_model);
    for (Eigen::Index r = 0; r < rows.rows(); ++r)
      rows.row(r) = (rows.row(r).array() * (1.0f + scale.array()) + shift.array()).matrix();
  }
  activate(m, a.activation);
  RowMatrix y;
  if (a.hypotheses > 1) {
    // Each batch element through its own hypothesis' rows of the output layer: the elements of
    // one hypothesis in one product, so where all take the same one the product is the single
    // hypothesis model's, bit for bit.
    const bool given = cond && !cond->hypothesis.empty();
    if (given && cond->hypothesis.size() != static_cast<std::size_t>(batch))
      throw Error("model " + a.stage + ": one hypothesis per batch element is needed");
    const RowMatrix in_head = m + hf;
    y.resize(in_head.rows(), a.output_dim);
    for (int k = 0; k < a.hypotheses; ++k) {
      std::vector<int> mine;
      for (int b = 0; b < batch; ++b) {
        const int hk = given ? cond->hypothesis[static_cast<std::size_t>(b)] : 0;
        if (hk < 0 || hk >= a.hypotheses) throw Error("model " + a.stage + ": hypothesis out of range");
        if (hk == k) mine.push_back(b);
      }
      if (mine.empty()) continue;
      RowMatrix x(static_cast<Eigen::Index>(mine.size()) * tokens, a.d_model);
      for (std::size_t i = 0; i < mine.size(); ++i)
        x.middleRows(static_cast<Eigen::Index>(i) * tokens, tokens) =
            in_head.middleRows(static_cast<Eigen::Index>(mine[i]) * tokens, tokens);
      const RowMatrix out = hypothesis_out_[static_cast<std::size_t>(k)].forward(x, threads);
      for (std::size_t i = 0; i < mine.size(); ++i)
        y.middleRows(static_cast<Eigen::Index>(mine[i]) * tokens, tokens) =
            out.middleRows(static_cast<Eigen::Index>(i) * tokens, tokens);
    }
  } else {
    y = out_.forward(m + hf, threads);
  }
  if (a.skip_sigma > 0) {
    const Eigen::Index D = y.cols();
    Eigen::RowVectorXf c_skip(D), c_out(D);
    for (int b = 0; b < batch; ++b) {
      const double ab = alpha_bar_[static_cast<std::size_t>(t[static_cast<std::size_t>(b)])];
      for (Eigen::Index c = 0; c < D; ++c) {
        const double sd = skip_sd_.empty() ? a.skip_sigma : skip_sd_[static_cast<std::size_t>(c)];
        const double k = wiener_gain(ab, sd);
        c_skip[c] = static_cast<float>(k);
        // Posterior: 1 − √ᾱ·c_skip; Karras: σ√(1 − ᾱ)/√(ᾱσ² + 1 − ᾱ).
        c_out[c] = static_cast<float>(a.skip_posterior ? 1 - std::sqrt(ab) * k
                                                       : sd * std::sqrt(1 - ab) / std::sqrt(ab * sd * sd + 1 - ab));
      }
      const Eigen::Index r0 = static_cast<Eigen::Index>(b) * tokens;
      y.middleRows(r0, tokens) = (x_t.middleRows(r0, tokens).array().rowwise() * c_skip.array() +
                                  y.middleRows(r0, tokens).array().rowwise() * c_out.array())
                                     .matrix();
    }
  }
  if (a.xt_kernel > 0) {
    const int R = a.xt_kernel, taps = 2 * R + 1, nb = a.xt_kernel_buckets;
    const Eigen::Index D = y.cols();
    RowMatrix K(taps, D), r(tokens, D);
    for (int b = 0; b < batch; ++b) {
      const int tb = t[static_cast<std::size_t>(b)];
      const std::vector<double> w = xt_kernel_weights(a, tb);
      K.setZero();
      for (int k = 0; k < nb; ++k)
        if (w[static_cast<std::size_t>(k)] != 0)
          K += static_cast<float>(w[static_cast<std::size_t>(k)]) * xt_kernel_.middleRows(static_cast<Eigen::Index>(k) * taps, taps);
      const Eigen::Index r0 = static_cast<Eigen::Index>(b) * tokens;
      const float sab = static_cast<float>(std::sqrt(alpha_bar_[static_cast<std::size_t>(tb)]));
      r = x_t.middleRows(r0, tokens) - sab * y.middleRows(r0, tokens);
      if (key_padding)
        for (int i = 0; i < tokens; ++i)
          if ((*key_padding)[static_cast<std::size_t>(r0 + i)]) r.row(i).setZero();
      if (a.xt_kernel_mix) r = (r * xt_kernel_in_.transpose()).eval();  // z = r·Aᵀ
      RowMatrix f = RowMatrix::Zero(tokens, D);
      for (int i = 0; i < tokens; ++i)
        for (int k = 0; k < taps; ++k) {
          const int src = i + k - R;
          if (src >= 0 && src < tokens) f.row(i).array() += K.row(k).array() * r.row(src).array();
        }
      if (a.xt_kernel_mix)
        y.middleRows(r0, tokens) += f * xt_kernel_out_.transpose();
      else
        y.middleRows(r0, tokens) += f;
    }
  }
  return y;
}

}  // namespace waymark
