// Penetration of a 720-frame motion (2,048 body points per frame) against a ~100k-triangle
// scene of closed meshes, side by side with two baselines on the same points:
//   - CgalSideOf: CGAL Side_of_triangle_mesh for every point (objects whose box holds it);
//   - EmbreeOneRay: one Embree first-hit ray per point;
//   - WaymarkPoints: the scene index on every point (grid prefilter, exact tests only near
//     surfaces);
//   - WaymarkRatios: per-frame ratios as `waymark check` computes them (capsules far from
//     every object skipped whole);
//   - WaymarkFullReport: everything `waymark check` computes per frame (ratio, depth,
//     volume, contacts, foot sliding).
// Goal: the full report ≤ 20 ms on 2 cores and ≥ 10× the one-ray baseline.
// Run: build/bench/bench_collision --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>

#include <Eigen/Geometry>

#include "collision/body.h"
#include "collision/cgal_index.h"
#include "collision/embree_index.h"
#include "collision/penetration.h"
#include "core/parallel.h"
#include "scene/mesh_checks.h"
#include "scene/scene.h"

namespace waymark {
namespace {

TriangleMesh uv_sphere(const Eigen::Vector3d& c, double r, int rings, int segs) {
  TriangleMesh m;
  m.vertices.push_back(c + Eigen::Vector3d(0, -r, 0));
  for (int i = 1; i < rings; ++i) {
    const double th = M_PI * i / rings;
    for (int k = 0; k < segs; ++k) {
      const double ph = 2 * M_PI * k / segs;
      m.vertices.push_back(
          c + r * Eigen::Vector3d(std::sin(th) * std::cos(ph), -std::cos(th), std::sin(th) * std::sin(ph)));
    }
  }
  m.vertices.push_back(c + Eigen::Vector3d(0, r, 0));
  const int top = static_cast<int>(m.vertices.size()) - 1;
  auto v = [&](int ring, int k) { return 1 + (ring - 1) * segs + (k % segs); };
  for (int k = 0; k < segs; ++k) m.faces.push_back({0, v(1, k), v(1, k + 1)});
  for (int i = 1; i + 1 < rings; ++i)
    for (int k = 0; k < segs; ++k) {
      m.faces.push_back({v(i, k), v(i + 1, k), v(i + 1, k + 1)});
      m.faces.push_back({v(i, k), v(i + 1, k + 1), v(i, k + 1)});
    }
  for (int k = 0; k < segs; ++k) m.faces.push_back({top, v(rings - 1, k + 1), v(rings - 1, k)});
  return m;
}

struct Fixture {
  Scene scene;
  SceneIndex index;
  MotionClip clip;
  BodyProxy body;
  std::vector<Eigen::Vector3d> points;  // all frames
  std::size_t triangles = 0;
  Fixture() {
    // Five spheres of 19,800 triangles along a 28.8 m walk: some beside it, two in its way.
    const double zs[5] = {4, 9, 14, 19, 24}, xs[5] = {1.2, 0.5, -1.1, 0.3, 1.5};
    for (int i = 0; i < 5; ++i) {
      SceneObject o;
      o.spec.name = "sphere" + std::to_string(i);
      o.world = uv_sphere(Eigen::Vector3d(xs[i], 0.6, zs[i]), 0.6, 100, 100);
      o.checks = check_mesh(o.world);
      o.box = bounds(o.world);
      triangles += o.world.faces.size();
      scene.objects.push_back(std::move(o));
    }
    index = build_scene_index(scene, 0.05, 2);
    clip.fps = 30;
    clip.skeleton = default_adult_skeleton();
    for (int f = 0; f < 720; ++f) {
      PoseFrame p;
      for (auto& r : p.local) r.setIdentity();
      p.local[kPelvis] = Eigen::AngleAxisd(0.2 * std::sin(0.05 * f), Eigen::Vector3d::UnitY()).toRotationMatrix();
      p.local[kLeftKnee] = Eigen::AngleAxisd(0.4 * std::sin(0.3 * f), Eigen::Vector3d::UnitX()).toRotationMatrix();
      p.local[kRightKnee] = Eigen::AngleAxisd(-0.4 * std::sin(0.3 * f), Eigen::Vector3d::UnitX()).toRotationMatrix();
      p.root = Eigen::Vector3d(0.3 * std::sin(0.02 * f), 0.93, 0.04 * f);
      clip.frames.push_back(p);
    }
    body = build_body_proxy(clip.skeleton);
    std::vector<Eigen::Vector3d> pts;
    for (const auto& pose : forward_kinematics(clip)) {
      body.place_points(pose, pts);
      points.insert(points.end(), pts.begin(), pts.end());
    }
  }
};

const Fixture& fixture() {
  static const Fixture f;
  return f;
}

template <typename Test>
void over_points(benchmark::State& state, Test test) {
  const Fixture& f = fixture();
  const int threads = static_cast<int>(state.range(0));
  std::size_t inside = 0;
  for (auto _ : state) {
    std::vector<std::size_t> counts(static_cast<std::size_t>(std::max(threads, 1)), 0);
    parallel_chunks(f.points.size(), threads, [&](std::size_t b, std::size_t e, int c) {
      std::size_t n = 0;
      for (std::size_t i = b; i < e; ++i) n += test(f, f.points[i]) >= 0;
      counts[static_cast<std::size_t>(c)] = n;
    });
    inside = 0;
    for (auto n : counts) inside += n;
  }
  state.counters["points"] = static_cast<double>(f.points.size());
  state.counters["inside"] = static_cast<double>(inside);
  state.counters["triangles"] = static_cast<double>(f.triangles);
}

void BM_CgalSideOf(benchmark::State& state) {
  const Fixture& f = fixture();
  for (std::size_t o = 0; o < f.index.objects.size(); ++o)
    f.index.cgal->inside_exact(static_cast<int>(o), Eigen::Vector3d::Zero());
  over_points(state, [](const Fixture& fx, const Eigen::Vector3d& p) {
    for (std::size_t o = 0; o < fx.index.objects.size(); ++o) {
      const Aabb3& b = fx.index.objects[o].box;
      if ((p.array() < b.min.array()).any() || (p.array() > b.max.array()).any()) continue;
      if (fx.index.cgal->inside_exact(static_cast<int>(o), p)) return static_cast<int>(o);
    }
    return -1;
  });
}
BENCHMARK(BM_CgalSideOf)->ArgName("threads")->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_EmbreeOneRay(benchmark::State& state) {
  over_points(state,
              [](const Fixture& fx, const Eigen::Vector3d& p) { return fx.index.embree->inside_object_one_ray(p); });
}
BENCHMARK(BM_EmbreeOneRay)->ArgName("threads")->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_WaymarkPoints(benchmark::State& state) {
  over_points(state, [](const Fixture& fx, const Eigen::Vector3d& p) { return fx.index.inside(p); });
}
BENCHMARK(BM_WaymarkPoints)->ArgName("threads")->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_WaymarkRatios(benchmark::State& state) {
  const Fixture& f = fixture();
  PenetrationOptions o;
  o.depth = o.volume = o.contacts = false;
  o.threads = static_cast<int>(state.range(0));
  double pct = 0;
  for (auto _ : state) {
    PenetrationReport r = check_penetration(f.index, f.clip, f.body, {}, o);
    pct = r.summary.pct_frames_above_0;
    benchmark::DoNotOptimize(r.frames.data());
  }
  state.counters["pct_frames_penetrating"] = pct;
}
BENCHMARK(BM_WaymarkRatios)->ArgName("threads")->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_WaymarkFullReport(benchmark::State& state) {
  const Fixture& f = fixture();
  const int threads = static_cast<int>(state.range(0));
  double pct = 0;
  for (auto _ : state) {
    PenetrationReport r = check_penetration(f.index, f.clip, f.body, {}, threads);
    pct = r.summary.pct_frames_above_0;
    benchmark::DoNotOptimize(r.frames.data());
  }
  state.counters["pct_frames_penetrating"] = pct;
}
BENCHMARK(BM_WaymarkFullReport)->ArgName("threads")->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace waymark

BENCHMARK_MAIN();
