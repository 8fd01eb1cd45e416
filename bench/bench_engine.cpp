// The Eigen engine against LibTorch on the same weights, side by side in one run: one forward
// of each stage network (4 layers, 4 heads, FF 4d, its conditions) at the batch the pipeline
// uses for a 721-frame motion (2 legs of 7 milestones, 12 segments /
// infilling windows), at d = 128 (the shipped size) and d = 256 (the paper's). Both use two
// threads. Goal: the engine ≥ 2× faster. Built with -DWAYMARK_TRAINING=ON.
// One forward is one DDIM step, so 1000 / time(ms) is the stage's DDIM steps per second.
// Run: build/bench/bench_engine --benchmark_repetitions=3 --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>

#include "diffusion/model.h"
#include "motion/stage_layout.h"
#include "training/torch_network.h"
#include "training/train_command.h"

namespace waymark {
namespace {

const std::vector<std::string> kStages = {"milestone_points", "trajectory", "milestone_poses", "infilling"};
int batch_of(const std::string& s) { return s == "trajectory" || s == "infilling" ? 12 : 2; }

struct Pair {
  TorchStageNetwork torch_net{nullptr};
  StageNetwork engine;
  int batch = 0, tokens = 0;
  torch::Tensor x, sc, t;
  TorchConditions tc;
  RowMatrix ex, es;
  EncodedConditions enc;
  Pair(const std::string& stage, int d) {
    torch::manual_seed(0);
    const Architecture a = stage_architecture(stage, d, 4, 4);
    torch_net = TorchStageNetwork(a, 0.0);
    torch_net->eval();
    engine = StageNetwork::from_file(export_model_file(torch_net), "bench");
    const StageLayout L = stage_layout(stage);
    batch = batch_of(stage);
    tokens = L.tokens;
    x = torch::randn({batch, tokens, a.input_dim});
    sc = torch::zeros({batch, tokens, a.input_dim});
    t = torch::full({batch}, 500, torch::kInt64);
    ex = RowMatrix(batch * tokens, a.input_dim);
    std::copy(x.data_ptr<float>(), x.data_ptr<float>() + x.numel(), ex.data());
    es = RowMatrix::Zero(batch * tokens, a.input_dim);
    Conditions c;
    for (int dim : L.prefix) {
      tc.prefix.push_back(torch::randn({batch, dim}));
      c.prefix.push_back(RowMatrix(batch, dim));
      std::copy(tc.prefix.back().data_ptr<float>(), tc.prefix.back().data_ptr<float>() + batch * dim,
                c.prefix.back().data());
    }
    if (L.frame_cond) {
      tc.frame = torch::randn({batch, tokens, L.frame_cond});
      c.frame = RowMatrix(batch * tokens, L.frame_cond);
      std::copy(tc.frame.data_ptr<float>(), tc.frame.data_ptr<float>() + tc.frame.numel(), c.frame.data());
    }
    enc = engine.encode(c, batch, tokens);  // once per sampling run in the pipeline
  }
};

void BM_LibTorchForward(benchmark::State& state) {
  Pair p(kStages[static_cast<std::size_t>(state.range(0))], static_cast<int>(state.range(1)));
  torch::set_num_threads(2);
  torch::NoGradGuard ng;
  for (auto _ : state)
    benchmark::DoNotOptimize(p.torch_net->forward(p.x, p.sc, p.t, {}, p.tc).data_ptr<float>());
  state.SetLabel(kStages[static_cast<std::size_t>(state.range(0))]);
}

void BM_EngineForward(benchmark::State& state) {
  Pair p(kStages[static_cast<std::size_t>(state.range(0))], static_cast<int>(state.range(1)));
  const std::vector<int> t(static_cast<std::size_t>(p.batch), 500);
  for (auto _ : state)
    benchmark::DoNotOptimize(p.engine.forward(p.ex, p.es, t, p.batch, p.tokens, nullptr, &p.enc, 2).data());
  state.SetLabel(kStages[static_cast<std::size_t>(state.range(0))]);
}

BENCHMARK(BM_LibTorchForward)
    ->ArgsProduct({{0, 1, 2, 3}, {128, 256}})
    ->ArgNames({"stage", "d"})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_EngineForward)
    ->ArgsProduct({{0, 1, 2, 3}, {128, 256}})
    ->ArgNames({"stage", "d"})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace
}  // namespace waymark

BENCHMARK_MAIN();
