#pragma once
// Counter-based randomness: every value is a pure function of (seed, stream, counter), so
// results do not depend on thread count, batch order or how many values were drawn before.
// Streams are keyed by (sample, step); counters index the values inside a stream.
#include <cstdint>

namespace waymark {

// A 64-bit mix of the key (SplitMix64 finalizer applied to a combined key).
std::uint64_t counter_hash(std::uint64_t seed, std::uint64_t stream, std::uint64_t counter);
// Uniform in (0, 1) — never 0, so logs are safe.
double counter_uniform(std::uint64_t seed, std::uint64_t stream, std::uint64_t counter);
// Standard normal by Box–Muller on counters 2k and 2k + 1.
double counter_normal(std::uint64_t seed, std::uint64_t stream, std::uint64_t counter);
// Both values of the Box–Muller pair k (counters 2k and 2k + 1), for filling arrays.
void counter_normal_pair(std::uint64_t seed, std::uint64_t stream, std::uint64_t k, double& even, double& odd);
// out[i] for i in [0, n): standard normals of the stream, in float, for the diffusion noise.
// Box–Muller on 24-bit uniforms (|value| < 5.9) with Eigen's vectorized log / sin / cos, in
// fixed blocks of 64 values (the last padded), so out[i] depends only on (seed, stream, i):
// not on n. About 10× faster than counter_normal per value; not the same values.
void fill_normals(std::uint64_t seed, std::uint64_t stream, float* out, std::uint64_t n);

// The stream of diffusion noise for (sample, step).
inline std::uint64_t noise_stream(std::uint64_t sample, std::uint64_t step) { return (sample << 20) ^ step; }

}  // namespace waymark
