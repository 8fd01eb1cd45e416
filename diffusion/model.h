#pragma once
// A stage network of the hierarchy as the engine runs it, and its model file.
//
// Architecture (reference-implementation.md): tokens x_t (+ optional self-conditioning x̂₀,
// concatenated) -> input Linear -> + sinusoidal positions -> L post-LN decoder layers
// (self-attention, the projected diffusion-time embedding added after attention, feed-
// forward) -> FiLM residual head on [input embedding, transformer output] -> Linear.
//
// Parameter names are the trainer's LibTorch module paths:
//   input.weight/bias, time.linear1.*, time.linear2.*,
//   layers.{i}.self_attn.in_proj_weight/in_proj_bias, layers.{i}.self_attn.out_proj.*,
//   layers.{i}.time_proj.*, layers.{i}.linear1.*, layers.{i}.linear2.*, layers.{i}.norm1.*,
//   layers.{i}.norm2.*, head.merge.*, head.film.*, head.out.*
// The file is safetensors; `__metadata__["waymark_model"]` holds the architecture as JSON.
#include <filesystem>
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
  int format_version = 1;
};

struct DecoderLayer {
  MultiHeadAttention self_attn;
  Linear time_proj, linear1, linear2;
  LayerNorm norm1, norm2;
};

// The architecture as the JSON stored in `__metadata__["waymark_model"]`, and back.
std::string architecture_json(const Architecture& a);
Architecture parse_architecture(const std::string& json_text, const std::string& source);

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
  // MultiHeadAttention.
  RowMatrix forward(const RowMatrix& x_t, const RowMatrix& self_cond, const std::vector<int>& t, int batch, int tokens,
                    const std::vector<std::uint8_t>* key_padding = nullptr) const;

  const Architecture& architecture() const { return arch_; }

 private:
  Architecture arch_;
  Linear input_, time1_, time2_, merge_, film_, out_;
  std::vector<DecoderLayer> layers_;
  RowMatrix positions_, time_table_;
};

}  // namespace waymark
