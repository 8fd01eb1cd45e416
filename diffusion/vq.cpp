#include "diffusion/vq.h"

#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>

#include "core/error.h"
#include "diffusion/model_io.h"

namespace waymark {
using model_io::activate;
using nlohmann::json;

namespace {

// The MLP layer sizes: encoder of part p: in_p -> h -> h -> latent; decoder: parts·latent -> h -> h -> h -> out.
std::vector<std::pair<int, int>> encoder_shapes(const VqArchitecture& a, std::size_t p) {
  const int in = static_cast<int>(a.parts[p].size());
  return {{a.hidden, in}, {a.hidden, a.hidden}, {a.latent, a.hidden}};
}
std::vector<std::pair<int, int>> decoder_shapes(const VqArchitecture& a) {
  const int in = static_cast<int>(a.parts.size()) * a.latent;
  return {{a.hidden, in}, {a.hidden, a.hidden}, {a.hidden, a.hidden}, {a.input_dim, a.hidden}};
}

RowMatrix mlp(const std::vector<Linear>& layers, RowMatrix x, Activation act) {
  for (std::size_t i = 0; i < layers.size(); ++i) {
    x = layers[i].forward(x);
    if (i + 1 < layers.size()) activate(x, act);
  }
  return x;
}

}  // namespace

std::string vq_architecture_json(const VqArchitecture& a) {
  return json{{"format_version", a.format_version},
              {"stage", a.stage},
              {"kind", "part_vqvae"},
              {"input_dim", a.input_dim},
              {"parts", a.parts},
              {"latent", a.latent},
              {"codes", a.codes},
              {"hidden", a.hidden},
              {"activation", a.activation == Activation::Elu ? "elu" : "silu"}}
      .dump();
}

VqArchitecture parse_vq_architecture(const std::string& text, const std::string& source) {
  VqArchitecture a;
  try {
    const json j = json::parse(text);
    if (j.value("kind", std::string()) != "part_vqvae")
      throw Error(source + ": not a part VQ-VAE model (waymark_model.kind is not \"part_vqvae\")");
    a.format_version = j.at("format_version").get<int>();
    if (a.format_version != 1)
      throw Error(source + ": model format version " + std::to_string(a.format_version) +
                  " is not supported (this build reads 1)");
    a.stage = j.value("stage", std::string("goal_pose_vq"));
    a.input_dim = j.at("input_dim").get<int>();
    a.parts = j.at("parts").get<std::vector<std::vector<int>>>();
    a.latent = j.at("latent").get<int>();
    a.codes = j.at("codes").get<int>();
    a.hidden = j.at("hidden").get<int>();
    const std::string act = j.value("activation", std::string("elu"));
    if (act != "elu" && act != "silu") throw Error(source + ": unknown activation \"" + act + "\"");
    a.activation = act == "elu" ? Activation::Elu : Activation::Silu;
  } catch (const json::exception& e) {
    throw Error(source + ": __metadata__.waymark_model is malformed: " + e.what());
  }
  auto bad = [](int v) { return v <= 0 || v > 100000; };
  if (bad(a.input_dim) || bad(a.latent) || bad(a.codes) || bad(a.hidden) || a.parts.empty())
    throw Error(source + ": waymark_model dims must be positive");
  for (const auto& p : a.parts) {
    if (p.empty()) throw Error(source + ": a VQ part has no columns");
    for (int c : p)
      if (c < 0 || c >= a.input_dim) throw Error(source + ": a VQ part column is outside the input");
  }
  return a;
}

PartVqVae PartVqVae::from_file(const SafetensorsFile& file, const std::string& source) {
  auto it = file.metadata.find("waymark_model");
  if (it == file.metadata.end()) throw Error(source + ": not a Waymark model (no __metadata__.waymark_model)");
  PartVqVae n;
  n.arch_ = parse_vq_architecture(it->second, source);
  const VqArchitecture& a = n.arch_;
  model_io::Reader r(file, source);
  for (std::size_t p = 0; p < a.parts.size(); ++p) {
    std::vector<Linear> e;
    const auto shapes = encoder_shapes(a, p);
    for (std::size_t l = 0; l < shapes.size(); ++l)
      e.push_back(
          r.linear("encoders." + std::to_string(p) + ".l" + std::to_string(l + 1), shapes[l].first, shapes[l].second));
    n.encoders_.push_back(std::move(e));
  }
  const auto ds = decoder_shapes(a);
  for (std::size_t l = 0; l < ds.size(); ++l)
    n.decoder_.push_back(r.linear("decoder.l" + std::to_string(l + 1), ds[l].first, ds[l].second));
  n.codebooks_ = r.tensor("codebooks", {static_cast<std::int64_t>(a.parts.size()), a.codes, a.latent});
  r.reject_unexpected();
  r.metadata(a.input_dim, n.norm_, n.extra_metadata);
  return n;
}

PartVqVae PartVqVae::load(const std::filesystem::path& path) {
  return from_file(read_safetensors(path), path.string());
}

PartVqVae PartVqVae::random(const VqArchitecture& a, std::uint64_t seed) {
  SafetensorsFile f;
  f.metadata["waymark_model"] = vq_architecture_json(a);
  model_io::RandomWriter w(f, seed);
  for (std::size_t p = 0; p < a.parts.size(); ++p) {
    const auto shapes = encoder_shapes(a, p);
    for (std::size_t l = 0; l < shapes.size(); ++l)
      w.linear("encoders." + std::to_string(p) + ".l" + std::to_string(l + 1), shapes[l].first, shapes[l].second);
  }
  const auto ds = decoder_shapes(a);
  for (std::size_t l = 0; l < ds.size(); ++l) w.linear("decoder.l" + std::to_string(l + 1), ds[l].first, ds[l].second);
  w.tensor("codebooks", {static_cast<std::int64_t>(a.parts.size()), a.codes, a.latent}, 1.0);
  return from_file(f, "random VQ-VAE");
}

SafetensorsFile PartVqVae::to_file(bool f16) const {
  SafetensorsFile f;
  f.metadata["waymark_model"] = vq_architecture_json(arch_);
  model_io::Writer w(f, f16);
  for (std::size_t p = 0; p < encoders_.size(); ++p)
    for (std::size_t l = 0; l < encoders_[p].size(); ++l)
      w.linear("encoders." + std::to_string(p) + ".l" + std::to_string(l + 1), encoders_[p][l]);
  for (std::size_t l = 0; l < decoder_.size(); ++l) w.linear("decoder.l" + std::to_string(l + 1), decoder_[l]);
  w.tensor("codebooks", codebooks_.data(), {static_cast<std::int64_t>(arch_.parts.size()), arch_.codes, arch_.latent});
  w.metadata(norm_, extra_metadata);
  return f;
}

std::vector<int> PartVqVae::encode(const RowMatrix& x) const {
  const VqArchitecture& a = arch_;
  if (x.cols() != a.input_dim) throw Error("VQ-VAE: input has the wrong width");
  const auto P = static_cast<int>(a.parts.size());
  std::vector<int> codes(static_cast<std::size_t>(x.rows()) * static_cast<std::size_t>(P));
  for (int p = 0; p < P; ++p) {
    const auto& cols = a.parts[static_cast<std::size_t>(p)];
    RowMatrix in(x.rows(), static_cast<Eigen::Index>(cols.size()));
    for (std::size_t c = 0; c < cols.size(); ++c) in.col(static_cast<Eigen::Index>(c)) = x.col(cols[c]);
    const RowMatrix z = mlp(encoders_[static_cast<std::size_t>(p)], in, a.activation);
    for (Eigen::Index r = 0; r < x.rows(); ++r) {
      int best = 0;
      float best_d = std::numeric_limits<float>::infinity();
      for (int k = 0; k < a.codes; ++k) {
        const float d = (z.row(r) - codebooks_.row(p * a.codes + k)).squaredNorm();
        if (d < best_d) best_d = d, best = k;
      }
      codes[static_cast<std::size_t>(r * P + p)] = best;
    }
  }
  return codes;
}

RowMatrix PartVqVae::decode(const std::vector<int>& codes, int batch) const {
  const VqArchitecture& a = arch_;
  const auto P = static_cast<int>(a.parts.size());
  if (codes.size() != static_cast<std::size_t>(batch) * static_cast<std::size_t>(P))
    throw Error("VQ-VAE: one code per part and sample is needed");
  RowMatrix z(batch, P * a.latent);
  for (int b = 0; b < batch; ++b)
    for (int p = 0; p < P; ++p) {
      const int k = codes[static_cast<std::size_t>(b * P + p)];
      if (k < 0 || k >= a.codes) throw Error("VQ-VAE: code index out of range");
      z.block(b, p * a.latent, 1, a.latent) = codebooks_.row(p * a.codes + k);
    }
  return mlp(decoder_, z, a.activation);
}

}  // namespace waymark
