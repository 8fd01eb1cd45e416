#pragma once
// The diffusion training step shared by every stage: sample t uniformly, noise x₀ with the
// cosine schedule, optionally self-condition (with probability 0.5 a first pass's x̂₀,
// detached, is fed back), predict x̂₀, L1 loss, Adam. A progress callback gets (step, loss,
// steps/s).
#include <functional>
#include <vector>

#include "training/torch_network.h"

namespace waymark {

struct TrainOptions {
  int steps = 1000;
  int batch = 64;
  double lr = 1e-4;
  std::uint64_t seed = 0;
  std::function<void(int step, double loss, double steps_per_s)> progress;
  int progress_every = 50;
};

// x0: [N, tokens, input_dim], normalized to [-1, 1]. Returns the loss of every step.
std::vector<double> train_denoiser(TorchStageNetwork& net, const torch::Tensor& x0, const TrainOptions& options);

}  // namespace waymark
