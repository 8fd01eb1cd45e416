#pragma once
// Autoregressive sampling of discrete codes with a causal StageNetwork (the goal-pose GPT):
// the condition tokens come first (prefix), then one token per code; token i's input is the
// one-hot of code i − 1 in its slot (slot · codes + code; token 0 is zeros) and its output
// (codes logits) predicts code i. The network runs at diffusion step 0 (its time path is a
// constant). Sampling draws from softmax(logits / temperature) with counter-based uniforms
// keyed by (seed, sample id, code index), so results do not depend on the batch.
#include <cstdint>
#include <vector>

#include "diffusion/model.h"

namespace waymark {

// The one-hot GPT inputs [batch · n, n · codes] of known codes (row-major [batch, n]); the
// trainer feeds the same layout.
RowMatrix code_inputs(const std::vector<int>& codes, int batch, int n, int codes_per_slot);

// Samples n codes per batch element. temperature <= 0 picks the most likely code.
std::vector<int> sample_codes(const StageNetwork& gpt, const Conditions& conditions, int batch, int n,
                              double temperature, std::uint64_t seed, const std::vector<std::uint64_t>& sample_ids,
                              int threads = 0);

}  // namespace waymark
