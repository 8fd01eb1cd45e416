#include "diffusion/codes.h"

#include <cmath>

#include "core/error.h"
#include "diffusion/rng.h"

namespace waymark {

RowMatrix code_inputs(const std::vector<int>& codes, int batch, int n, int k) {
  RowMatrix in = RowMatrix::Zero(static_cast<Eigen::Index>(batch) * n, n * k);
  for (int b = 0; b < batch; ++b)
    for (int i = 1; i < n; ++i) {
      const int c = codes[static_cast<std::size_t>(b * n + i - 1)];
      if (c >= 0) in(static_cast<Eigen::Index>(b) * n + i, (i - 1) * k + c) = 1.0f;
    }
  return in;
}

std::vector<int> sample_codes(const StageNetwork& gpt, const Conditions& conditions, int batch, int n,
                              double temperature, std::uint64_t seed, const std::vector<std::uint64_t>& sample_ids,
                              int threads) {
  const Architecture& a = gpt.architecture();
  const int k = a.output_dim;
  if (!a.causal) throw Error("model " + a.stage + ": code sampling needs a causal network");
  if (a.input_dim != n * k)
    throw Error("model " + a.stage + ": input width " + std::to_string(a.input_dim) + " does not fit " +
                std::to_string(n) + " codes of " + std::to_string(k));
  if (sample_ids.size() != static_cast<std::size_t>(batch)) throw Error("sample_codes: one id per sample is needed");
  const EncodedConditions enc = gpt.encode(conditions, batch, n, threads);
  std::vector<int> codes(static_cast<std::size_t>(batch) * static_cast<std::size_t>(n), -1);
  const std::vector<int> t(static_cast<std::size_t>(batch), 0);
  for (int i = 0; i < n; ++i) {
    // Causal attention: later (still unknown) tokens do not change token i's output.
    const RowMatrix in = code_inputs(codes, batch, n, k);
    const RowMatrix logits = gpt.forward(in, RowMatrix(), t, batch, n, nullptr, &enc, threads);
    for (int b = 0; b < batch; ++b) {
      const auto row = logits.row(static_cast<Eigen::Index>(b) * n + i);
      int pick = 0;
      if (temperature <= 0) {
        row.maxCoeff(&pick);
      } else {
        const float mx = row.maxCoeff();
        std::vector<double> p(static_cast<std::size_t>(k));
        double sum = 0;
        for (int c = 0; c < k; ++c) sum += p[static_cast<std::size_t>(c)] = std::exp((row(c) - mx) / temperature);
        double u = counter_uniform(seed, noise_stream(sample_ids[static_cast<std::size_t>(b)], 5000 + i), 0) * sum;
        pick = k - 1;
        for (int c = 0; c < k; ++c) {
          u -= p[static_cast<std::size_t>(c)];
          if (u <= 0) {
            pick = c;
            break;
          }
        }
      }
      codes[static_cast<std::size_t>(b * n + i)] = pick;
    }
  }
  return codes;
}

}  // namespace waymark
