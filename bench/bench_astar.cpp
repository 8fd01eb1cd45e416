// A* over whole 512 × 512 maps, single thread. Goal: ≤ 25 ms.
//  - Open512: an empty 512 × 512 map, corner to corner.
//  - Exhaust512: a 512 × 512 map with 10 % random blocks whose goal is walled off, so the
//    search expands every reachable cell (the worst case for a map of that size).
//  - MovingAi/<map>: the longest scenario of each Moving AI map in ../shared (skipped when
//    it is absent).
// Run: build/bench/bench_astar --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>

#include <filesystem>
#include <random>

#include "planning/astar.h"
#include "planning/movingai.h"

namespace waymark {
namespace {

void run(benchmark::State& state, const GridView& view, Eigen::Vector2i s, Eigen::Vector2i g) {
  AStar astar;
  AStarResult r;
  for (auto _ : state) {
    r = astar.search(view, s, g);
    benchmark::DoNotOptimize(r.length);
  }
  state.counters["expanded"] = static_cast<double>(r.expanded);
  state.counters["length"] = r.length;
}

void BM_Open512(benchmark::State& state) {
  std::vector<std::uint8_t> b(512 * 512, 0);
  run(state, {b.data(), 512, 512}, {0, 0}, {511, 511});
}
BENCHMARK(BM_Open512)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_Exhaust512(benchmark::State& state) {
  std::vector<std::uint8_t> b(512 * 512, 0);
  std::mt19937 rng(5);
  for (auto& c : b) c = (rng() % 10) == 0;
  // Wall off the goal corner.
  for (int i = 500; i < 512; ++i) b[500 * 512 + i] = b[i * 512 + 500] = 1;
  b[0] = 0;
  b[511 * 512 + 511] = 0;
  run(state, {b.data(), 512, 512}, {0, 0}, {511, 511});
}
BENCHMARK(BM_Exhaust512)->Unit(benchmark::kMillisecond)->UseRealTime();

void register_movingai() {
  const std::filesystem::path dir = std::filesystem::path(WAYMARK_SHARED_DIR) / "data/movingai";
  for (const char* name : {"random512-10-0.map", "8room_000.map", "maze512-1-0.map"}) {
    if (!std::filesystem::exists(dir / name)) continue;
    auto map = std::make_shared<MovingAiMap>(read_movingai_map(dir / name));
    auto scen = read_movingai_scenarios(dir / (std::string(name) + ".scen"));
    MovingAiScenario longest = scen.front();
    for (const auto& s : scen)
      if (s.optimal > longest.optimal) longest = s;
    benchmark::RegisterBenchmark(
        (std::string("BM_MovingAi/") + name).c_str(),
        [map, longest](benchmark::State& st) {
          run(st, map->view(), {longest.start_x, longest.start_y}, {longest.goal_x, longest.goal_y});
        })
        ->Unit(benchmark::kMillisecond)
        ->UseRealTime();
  }
}

}  // namespace
}  // namespace waymark

int main(int argc, char** argv) {
  waymark::register_movingai();
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
