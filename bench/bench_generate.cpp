// The whole hierarchy (`waymark generate` without the output writing) on the bundled
// cluttered room: one sample, 841 frames (approach of 7 milestones, leaving leg of 9 with its hold), with the shipped
// models, at several DDIM step counts. Per-stage times are counters (ms per run); peak_rss_mb is the process's peak
// resident memory so far. Goal on a 2-core machine: ≤ 7.13 s per motion (the paper's GPU time), then ≤ 1.5 s. Run:
// build/bench/bench_generate --benchmark_repetitions=3 --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>
#include <sys/resource.h>

#include "pipeline/generate.h"

namespace waymark {
namespace {

struct Fixture {
  Scene scene;
  ModelSet models;
  Fixture()
      : scene(load_scene(std::filesystem::path(WAYMARK_SOURCE_DIR) / "examples/cluttered_room/scene.json")),
        models(ModelSet::load(std::filesystem::path(WAYMARK_SOURCE_DIR) / "models")) {}
};

Fixture& fixture() {
  static Fixture f;
  return f;
}

void BM_Generate(benchmark::State& state) {
  Fixture& f = fixture();
  GenerateOptions o;
  o.steps = static_cast<int>(state.range(0));
  o.samples = static_cast<int>(state.range(1));
  std::map<std::string, double> ms;
  std::size_t frames = 0;
  for (auto _ : state) {
    TimingContext t;
    const GenerateResult r = generate_motions(f.scene, f.models, o, &t);
    frames = r.samples[0].clip.frames.size();
    for (const auto& [stage, secs] : t.stages()) ms[stage] += secs * 1000;
  }
  for (const auto& [stage, v] : ms) state.counters[stage + "_ms"] = v / static_cast<double>(state.iterations());
  state.counters["frames"] = static_cast<double>(frames);
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  state.counters["peak_rss_mb"] = static_cast<double>(u.ru_maxrss) / 1024.0;
}
BENCHMARK(BM_Generate)
    ->ArgsProduct({{10, 25, 50}, {1}})
    ->Args({25, 4})
    ->ArgNames({"steps", "samples"})
    ->Unit(benchmark::kMillisecond)
    ->Iterations(1);

}  // namespace
}  // namespace waymark

BENCHMARK_MAIN();
