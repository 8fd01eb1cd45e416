// The whole hierarchy (`waymark generate` without the output writing) on the bundled
// cluttered room: one sample, 1,081 frames at the default 1.0 m milestone spacing (841 at 1.5 m), with the shipped
// models, at several DDIM step counts (infill: the infilling stage's own, 0 = steps; stride: the ankle labels from
// the stride, 1, the default, or the trajectory stage's, 0). Per-stage times are counters (ms per run); peak_rss_mb is the process's peak
// resident memory so far. Goal on a 2-core machine: ≤ 7.13 s per motion (the paper's GPU time), then ≤ 1.5 s. Run:
// build/bench/bench_generate --benchmark_repetitions=3 --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>
#include <sys/resource.h>

#include "pipeline/generate.h"
#include "scene/scene_file.h"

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
  o.infill_steps = static_cast<int>(state.range(1));
  o.samples = static_cast<int>(state.range(2));
  o.ankle_labels = state.range(3) ? GenerateOptions::AnkleLabels::Stride : GenerateOptions::AnkleLabels::Trajectory;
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
    ->ArgsProduct({{10, 20, 25, 50}, {0}, {1}, {1}})
    ->Args({10, 5, 1, 1})
    ->Args({25, 0, 4, 1})
    ->Args({10, 0, 1, 0})  // the trajectory stage's ankle labels: one infilling pass
    ->ArgNames({"steps", "infill", "samples", "stride"})
    ->Unit(benchmark::kMillisecond)
    ->Iterations(1);

// A chain of 1, 2 or 4 interactions in the bundled chain room (a standing start, the end
// point; its tasks in turn from: lie on the bed, sit on the sofa, sit on the chair, lie on
// the bed again): generation time should grow with the number of tasks as the frames do
// (linearly). One sample, the default DDIM steps (GenerateOptions).
void BM_GenerateChain(benchmark::State& state) {
  static const ModelSet models = ModelSet::load(std::filesystem::path(WAYMARK_SOURCE_DIR) / "models");
  SceneFile file = parse_scene_file(std::filesystem::path(WAYMARK_SOURCE_DIR) / "examples/chain_room/scene.json");
  auto object = [&](const std::string& name) {
    for (std::size_t i = 0; i < file.objects.size(); ++i)
      if (file.objects[i].name == name) return static_cast<int>(i);
    return -1;
  };
  const std::vector<TaskSpec> all = {{object("bed"), Action::Lie, 4.0, std::nullopt},
                                     {object("sofa"), Action::Sit, 4.0, std::nullopt},
                                     {object("chair"), Action::Sit, 4.0, std::nullopt},
                                     {object("bed"), Action::Lie, 4.0, std::nullopt}};
  file.start_on.reset();
  file.start = FloorPose{Eigen::Vector2d(2.6, 2.6), std::nullopt};
  file.tasks.assign(all.begin(), all.begin() + state.range(0));
  const Scene scene = load_scene(file);
  GenerateOptions o;
  std::size_t frames = 0;
  double total_ms = 0;
  for (auto _ : state) {
    TimingContext t;
    const GenerateResult r = generate_motions(scene, models, o, &t);
    frames = r.samples[0].clip.frames.size();
    for (const auto& [stage, secs] : t.stages()) total_ms += secs * 1000;
  }
  state.counters["frames"] = static_cast<double>(frames);
  state.counters["ms_per_720_frames"] = total_ms / static_cast<double>(state.iterations()) * 720.0 / static_cast<double>(frames);
}
BENCHMARK(BM_GenerateChain)->Arg(1)->Arg(2)->Arg(4)->ArgNames({"tasks"})->Unit(benchmark::kMillisecond)->Iterations(1);

}  // namespace
}  // namespace waymark

BENCHMARK_MAIN();
