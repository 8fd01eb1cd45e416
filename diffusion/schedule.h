#pragma once
// The DDPM noise schedule and the DDIM sampler (representation.md, "Diffusion"): T = 1000
// training steps, cosine schedule (Nichol & Dhariwal 2021, s = 0.008, β clipped at 0.999);
// the network predicts x₀; DDIM with K steps and η, x̂₀ clamped to [−1, 1]; an x̂₀ hook
// for masked blending (A* guidance, inpainting of fixed frames).
#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <vector>

#include "diffusion/layers.h"

namespace waymark {

struct NoiseSchedule {
  int steps = 1000;
  std::vector<double> beta, alpha_bar;  // index t = 0 .. steps-1 (t = 0 is the least noisy)

  static NoiseSchedule cosine(int steps = 1000, double s = 0.008, double max_beta = 0.999);
};

// K timesteps from T−1 down to 0 (both ends included; K = 1 gives T−1 only): step k at
// (T−1)·(1 − k/(K−1))^spacing, rounded, then made strictly decreasing. spacing 1 spaces them
// evenly (T = 1000, K = 4: 999, 666, 333, 0); spacing > 1 puts more of them at low noise
// (spacing 2: 999, 444, 111, 0), where a network that reads x_t decides the fine detail.
std::vector<int> ddim_timesteps(int train_steps, int sample_steps, double spacing = 1.0);

struct DdimOptions {
  int steps = 50;
  double eta = 1.0;
  std::uint64_t seed = 0;
  bool clamp = true;  // x̂₀ to [−1, 1]
  int threads = 0;     // for drawing the noise (0: all cores); values never depend on it
  // The step's ε̂ from the network's own x̂₀ (before the hook), so what the hook changes
  // (guidance, inpainting) moves the next x_t by √ᾱ' times the change. False: ε̂ from the
  // hooked x̂₀, as the reference's DDIM — which hands most of the change back through ε̂ when
  // η is small (with η = 0, a guidance shift Δ moves x_t' by (√ᾱ' − √(1 − ᾱ')·√ᾱ / √(1 − ᾱ))·Δ).
  bool eps_from_prediction = true;
  double spacing = 1.0;  // of the timesteps (ddim_timesteps); 1 = evenly spaced
};

// Predicts x̂₀ for a batch at timestep t: x_t (rows = samples × tokens) -> x̂₀ (same shape).
using Denoiser = std::function<RowMatrix(const RowMatrix& x_t, int t)>;
// Edits x̂₀ in place at timestep t (after clamping), e.g. x̂₀ ← s·x̂₀ + (1−s)·guide on masked
// entries while t ≥ t_stop.
using X0Hook = std::function<void(RowMatrix& x0, int t)>;

// DDIM sampling from pure noise. `sample_ids` (one per row block of `rows_per_sample` rows)
// key the noise, so a sample's result does not depend on what else is in the batch.
RowMatrix ddim_sample(const Denoiser& model, const NoiseSchedule& schedule, Eigen::Index rows, Eigen::Index cols,
                      const std::vector<std::uint64_t>& sample_ids, const DdimOptions& options,
                      const X0Hook& hook = nullptr);

// The guidance blend of eq. 3 of the supplement on the entries where mask != 0.
void blend_towards(RowMatrix& x0, const RowMatrix& guide, const RowMatrix& mask, double s);

}  // namespace waymark
