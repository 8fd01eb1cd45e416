// The Eigen engine against LibTorch on the same weights: one forward of a d = 128, 4-layer,
// 4-head stage network over 12 sequences of 91 tokens (the infilling stage's batch), side
// by side in one run. Goal: the engine ≥ 2× faster. Built with -DWAYMARK_TRAINING=ON.
// Run: build/bench/bench_engine --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>

#include "diffusion/model.h"
#include "training/torch_network.h"

namespace waymark {
namespace {

Architecture arch(int d) {
  Architecture a;
  a.stage = "infilling";
  a.input_dim = 264;
  a.output_dim = 264;
  a.d_model = d;
  a.layers = 4;
  a.heads = 4;
  a.ff = 4 * d;
  a.max_tokens = 91;
  return a;
}

struct Pair {
  TorchStageNetwork torch_net{nullptr};
  StageNetwork engine;
  torch::Tensor x, sc, t;
  RowMatrix ex, es;
  explicit Pair(int d) : torch_net(arch(d), 0.0), engine(StageNetwork::random(arch(d), 1)) {
    torch::manual_seed(0);
    torch_net->eval();
    engine = StageNetwork::from_file(export_model_file(torch_net), "bench");
    x = torch::randn({12, 91, 264});
    sc = torch::zeros({12, 91, 264});
    t = torch::full({12}, 500, torch::kInt64);
    ex = RowMatrix(12 * 91, 264);
    std::copy(x.data_ptr<float>(), x.data_ptr<float>() + x.numel(), ex.data());
    es = RowMatrix::Zero(12 * 91, 264);
  }
};

void BM_LibTorchForward(benchmark::State& state) {
  Pair p(static_cast<int>(state.range(0)));
  torch::set_num_threads(2);
  torch::NoGradGuard ng;
  for (auto _ : state) benchmark::DoNotOptimize(p.torch_net->forward(p.x, p.sc, p.t).data_ptr<float>());
}
BENCHMARK(BM_LibTorchForward)->ArgName("d")->Arg(128)->Arg(256)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_EngineForward(benchmark::State& state) {
  Pair p(static_cast<int>(state.range(0)));
  std::vector<int> t(12, 500);
  for (auto _ : state) benchmark::DoNotOptimize(p.engine.forward(p.ex, p.es, t, 12, 91).data());
}
BENCHMARK(BM_EngineForward)->ArgName("d")->Arg(128)->Arg(256)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace waymark

BENCHMARK_MAIN();
