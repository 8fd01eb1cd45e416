#pragma once
// Gaussian smoothing along a sequence: the one implementation the generation stages (seams,
// push-out fields) and the motion cleanup (the pelvis on its anchor) share.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <vector>

namespace waymark {

// Smooths the values get(0..n-1) with a Gaussian of `sigma` frames, cut at ±radius (kernel
// 2·radius + 1), the sequence's ends clamped (the first and last value repeat beyond them);
// writes each result with set(i, value). T needs + and scalar *.
template <class T, class Get, class Set>
void gaussian_smooth(std::size_t n, const Get& get, const Set& set, double sigma, int radius) {
  if (n < 3) return;
  std::vector<double> k(static_cast<std::size_t>(2 * radius + 1));
  double sum = 0;
  for (int i = -radius; i <= radius; ++i)
    sum += k[static_cast<std::size_t>(i + radius)] = std::exp(-0.5 * i * i / (sigma * sigma));
  for (double& v : k) v /= sum;
  std::vector<T> src(n);
  for (std::size_t i = 0; i < n; ++i) src[i] = get(i);
  for (std::size_t i = 0; i < n; ++i) {
    T acc = src[i] * 0.0;
    for (int d = -radius; d <= radius; ++d) {
      const long j = std::clamp(static_cast<long>(i) + d, 0L, static_cast<long>(n) - 1);
      acc = acc + src[static_cast<std::size_t>(j)] * k[static_cast<std::size_t>(d + radius)];
    }
    set(i, acc);
  }
}

}  // namespace waymark
