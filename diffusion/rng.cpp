#include "diffusion/rng.h"

#include "core/quiet_intrinsics.h"  // before Eigen: GCC 12's false AVX-512 warning (see there)

#include <Eigen/Core>

#include <algorithm>
#include <cmath>

namespace waymark {

namespace {
std::uint64_t mix(std::uint64_t z) {
  z += 0x9E3779B97F4A7C15ull;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}
}  // namespace

std::uint64_t counter_hash(std::uint64_t seed, std::uint64_t stream, std::uint64_t counter) {
  return mix(mix(mix(seed) ^ stream) ^ counter);
}

double counter_uniform(std::uint64_t seed, std::uint64_t stream, std::uint64_t counter) {
  // 53 random bits, offset by half a step: strictly inside (0, 1).
  return (static_cast<double>(counter_hash(seed, stream, counter) >> 11) + 0.5) * (1.0 / 9007199254740992.0);
}

void counter_normal_pair(std::uint64_t seed, std::uint64_t stream, std::uint64_t k, double& even, double& odd) {
  const double u1 = counter_uniform(seed, stream, 2 * k), u2 = counter_uniform(seed, stream, 2 * k + 1);
  const double r = std::sqrt(-2.0 * std::log(u1)), a = 2.0 * M_PI * u2;
  even = r * std::cos(a);
  odd = r * std::sin(a);
}

double counter_normal(std::uint64_t seed, std::uint64_t stream, std::uint64_t counter) {
  double even = 0, odd = 0;
  counter_normal_pair(seed, stream, counter / 2, even, odd);
  return counter % 2 == 0 ? even : odd;
}

void fill_normals(std::uint64_t seed, std::uint64_t stream, float* out, std::uint64_t n) {
  constexpr int kPairs = 32;  // one block: 64 values
  using Block = Eigen::Array<float, kPairs, 1>;
  const std::uint64_t key = mix(mix(seed) ^ stream);  // counter_hash's key, once
  Block u1, u2;
  for (std::uint64_t first = 0; first < n; first += 2 * kPairs) {
    for (int j = 0; j < kPairs; ++j) {
      const std::uint64_t k = first / 2 + static_cast<std::uint64_t>(j);
      // 24 random bits each, offset by half a step: strictly inside (0, 1).
      u1[j] = (static_cast<float>(mix(key ^ (2 * k)) >> 40) + 0.5f) * (1.0f / 16777216.0f);
      u2[j] = (static_cast<float>(mix(key ^ (2 * k + 1)) >> 40) + 0.5f) * (1.0f / 16777216.0f);
    }
    const Block r = (-2.0f * u1.log()).sqrt(), a = static_cast<float>(2.0 * M_PI) * u2;
    const Block even = r * a.cos(), odd = r * a.sin();
    const std::uint64_t m = std::min<std::uint64_t>(2 * kPairs, n - first);
    for (std::uint64_t i = 0; i < m; ++i) out[first + i] = i % 2 == 0 ? even[static_cast<Eigen::Index>(i / 2)] : odd[static_cast<Eigen::Index>(i / 2)];
  }
}

}  // namespace waymark
