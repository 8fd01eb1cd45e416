#include "diffusion/rng.h"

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

}  // namespace waymark
