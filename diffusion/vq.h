#pragma once
// The part VQ-VAE of the goal-pose stage (reference-implementation.md): one MLP encoder per
// part (hidden, hidden) to a `latent`-dim vector, quantized to the nearest of `codes` entries
// of that part's codebook; the decoder maps the concatenated codes (parts × latent) through
// three hidden layers to the full vector. Which columns form a part is data (the pipeline
// passes the joint groups), so this file knows nothing of skeletons.
//
// Parameter names: encoders.{p}.l1/l2/l3.{weight,bias}, decoder.l1..l4.{weight,bias},
// codebooks [parts, codes, latent]. Metadata: `waymark_model` (stage, dims, parts as column
// lists), `waymark_normalization` as in model.h.
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "core/safetensors.h"
#include "diffusion/model.h"

namespace waymark {

struct VqArchitecture {
  std::string stage = "goal_pose_vq";
  int input_dim = 0;
  std::vector<std::vector<int>> parts;  // columns of the input per part
  int latent = 4, codes = 8, hidden = 256;
  Activation activation = Activation::Elu;
  int format_version = 1;
};
std::string vq_architecture_json(const VqArchitecture& a);
VqArchitecture parse_vq_architecture(const std::string& json_text, const std::string& source);

class PartVqVae {
 public:
  static PartVqVae load(const std::filesystem::path& path);
  static PartVqVae from_file(const SafetensorsFile& file, const std::string& source);
  static PartVqVae random(const VqArchitecture& arch, std::uint64_t seed);
  SafetensorsFile to_file(bool f16 = false) const;

  // Code indices [batch × parts] (row-major) of normalized inputs [batch, input_dim].
  std::vector<int> encode(const RowMatrix& x) const;
  // Normalized outputs [batch, input_dim] of code indices (row-major, parts per row).
  RowMatrix decode(const std::vector<int>& codes, int batch) const;

  const VqArchitecture& architecture() const { return arch_; }
  const Normalization& normalization() const { return norm_; }
  void set_normalization(Normalization n) { norm_ = std::move(n); }
  std::map<std::string, std::string> extra_metadata;

 private:
  VqArchitecture arch_;
  Normalization norm_;
  std::vector<std::vector<Linear>> encoders_;  // per part: l1, l2, l3
  std::vector<Linear> decoder_;                // l1 .. l4
  RowMatrix codebooks_;                        // [parts · codes, latent]
};

}  // namespace waymark
