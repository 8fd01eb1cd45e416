#include "training/trainer.h"

#include <chrono>

#include "core/error.h"
#include "diffusion/schedule.h"

namespace waymark {

std::vector<double> train_denoiser(TorchStageNetwork& net, const torch::Tensor& x0, const TrainOptions& opt) {
  if (x0.dim() != 3 || x0.size(2) != net->arch.input_dim)
    throw Error("train: data must be [samples, tokens, " + std::to_string(net->arch.input_dim) + "]");
  const NoiseSchedule sch = NoiseSchedule::cosine(net->arch.train_steps);
  auto alpha_bar = torch::tensor(std::vector<float>(sch.alpha_bar.begin(), sch.alpha_bar.end()));
  torch::manual_seed(static_cast<std::uint64_t>(opt.seed));
  torch::optim::Adam adam(net->parameters(), torch::optim::AdamOptions(opt.lr));
  net->train();
  std::vector<double> losses;
  const auto n = x0.size(0);
  const auto t0 = std::chrono::steady_clock::now();
  for (int step = 0; step < opt.steps; ++step) {
    auto idx = torch::randint(n, {opt.batch}, torch::kInt64);
    auto x = x0.index_select(0, idx);
    auto t = torch::randint(net->arch.train_steps, {opt.batch}, torch::kInt64);
    auto ab = alpha_bar.index_select(0, t).view({-1, 1, 1});
    auto noisy = ab.sqrt() * x + (1 - ab).sqrt() * torch::randn_like(x);
    auto cond = torch::zeros_like(x);
    if (net->arch.self_condition && torch::rand({1}).item<float>() < 0.5f) {
      torch::NoGradGuard ng;
      cond = net->forward(noisy, cond, t).clamp(-1, 1).detach();
    }
    auto loss = torch::l1_loss(net->forward(noisy, cond, t), x);
    adam.zero_grad();
    loss.backward();
    adam.step();
    losses.push_back(loss.item<double>());
    if (opt.progress && ((step + 1) % opt.progress_every == 0 || step + 1 == opt.steps)) {
      const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      opt.progress(step + 1, losses.back(), (step + 1) / std::max(secs, 1e-9));
    }
  }
  net->eval();
  return losses;
}

}  // namespace waymark
