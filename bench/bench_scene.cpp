// Voxelization and walkable-map benchmarks on a ~100k-triangle room: 12 Poly Haven sofas
// (8,004 triangles each, open meshes) and 16 generated closed pieces (tables, chairs, boxes)
// on a 12 m × 9 m floor. Goal on the 2-core machine: 3D voxelization ≤ 15 ms at 5 cm and
// ≤ 80 ms at 2 cm. Run: build/bench/bench_scene --benchmark_repetitions=5
//   --benchmark_report_aggregates_only=true   (quote the medians)
#include <benchmark/benchmark.h>

#include <Eigen/Geometry>

#include "core/parallel.h"
#include "scene/mesh_io.h"
#include "scene/scene.h"
#include "scene/voxelize.h"
#include "scene/walkable_map.h"

namespace waymark {
namespace {

struct BenchScene {
  std::vector<TriangleMesh> meshes;
  std::vector<bool> solid;
  std::size_t triangles = 0;
  std::vector<VoxelizeInput> inputs() const {
    std::vector<VoxelizeInput> in;
    for (std::size_t i = 0; i < meshes.size(); ++i) in.push_back({&meshes[i], solid[i]});
    return in;
  }
  VoxelGridGeometry grid(double voxel) const {
    VoxelGridGeometry g;
    g.voxel = voxel;
    g.origin = Eigen::Vector3d(-1, 0, -1);
    g.nx = static_cast<int>(std::ceil(14.0 / voxel));
    g.ny = static_cast<int>(std::ceil(2.0 / voxel));
    g.nz = static_cast<int>(std::ceil(11.0 / voxel));
    return g;
  }
};

const BenchScene& room() {
  static const BenchScene scene = [] {
    BenchScene s;
    const std::string dir = std::string(WAYMARK_SOURCE_DIR) + "/examples/meshes/";
    TriangleMesh sofa = load_mesh(dir + "sofa_03_1k.gltf");
    const char* pieces[] = {"table.obj", "chair.obj", "box_small.obj", "box_long.obj"};
    for (int i = 0; i < 12; ++i) {
      Eigen::Matrix3d r = Eigen::AngleAxisd(0.4 * i, Eigen::Vector3d::UnitY()).toRotationMatrix();
      s.meshes.push_back(
          transformed(sofa, r, Eigen::Vector3d::Ones(), Eigen::Vector3d(1.5 + 3.0 * (i % 4), 0, 1.2 + 3.0 * (i / 4))));
      s.solid.push_back(false);
    }
    for (int i = 0; i < 16; ++i) {
      TriangleMesh m = load_mesh(dir + pieces[i % 4]);
      Eigen::Matrix3d r = Eigen::AngleAxisd(0.3 * i, Eigen::Vector3d::UnitY()).toRotationMatrix();
      s.meshes.push_back(
          transformed(m, r, Eigen::Vector3d::Ones(), Eigen::Vector3d(0.7 + 3.0 * (i % 4), 0, 2.7 + 2.0 * (i / 4))));
      s.solid.push_back(true);
    }
    for (const auto& m : s.meshes) s.triangles += m.faces.size();
    return s;
  }();
  return scene;
}

void BM_Voxelize(benchmark::State& state) {
  const BenchScene& s = room();
  const double voxel = state.range(0) / 100.0;
  const int threads = static_cast<int>(state.range(1));
  const auto in = s.inputs();
  const VoxelGridGeometry g = s.grid(voxel);
  std::size_t surface = 0;
  for (auto _ : state) {
    OccupancyGrid grid = voxelize(in, g, threads);
    benchmark::DoNotOptimize(grid.cells.data());
    state.PauseTiming();
    surface = grid.count(Voxel::Surface);
    state.ResumeTiming();
  }
  state.counters["triangles"] = static_cast<double>(s.triangles);
  state.counters["voxels"] = static_cast<double>(g.size());
  state.counters["surface"] = static_cast<double>(surface);
}
BENCHMARK(BM_Voxelize)
    ->ArgNames({"cm", "threads"})
    ->Args({5, 1})
    ->Args({5, 2})
    ->Args({2, 1})
    ->Args({2, 2})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

void BM_WalkableMapAndInflation(benchmark::State& state) {
  const BenchScene& s = room();
  const auto in = s.inputs();
  const int threads = static_cast<int>(state.range(0));
  OccupancyGrid grid = voxelize(in, s.grid(0.05), threads);
  for (auto _ : state) {
    WalkableOptions o;
    o.threads = threads;
    WalkableMap m = build_walkable_map(in, grid, 0.0, o);
    InflatedMap inf = inflate(m, 0.25, threads);
    benchmark::DoNotOptimize(inf.map.blocked.data());
  }
}
BENCHMARK(BM_WalkableMapAndInflation)->ArgName("threads")->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace waymark

BENCHMARK_MAIN();
