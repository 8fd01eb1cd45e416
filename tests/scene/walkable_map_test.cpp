#include "scene/walkable_map.h"

#include <gtest/gtest.h>

#include <random>

#include "scene/mesh_io.h"
#include "scene/scene.h"
#include "test_util.h"

namespace waymark {
namespace {

struct MapFixture {
  std::vector<TriangleMesh> meshes;
  std::vector<VoxelizeInput> inputs;
  VoxelGridGeometry g;
  WalkableMap build(double floor = 0) {
    inputs.clear();
    for (auto& m : meshes) inputs.push_back({&m, true});
    OccupancyGrid occ = voxelize(inputs, g, 2);
    return build_walkable_map(inputs, occ, floor);
  }
};

TriangleMesh box_mesh(double x0, double y0, double z0, double x1, double y1, double z1) {
  test::TempDir dir;
  test::write_text(dir / "b.obj", test::box_obj(x0, y0, z0, x1, y1, z1));
  return load_mesh(dir / "b.obj");
}

TEST(WalkableMap, OnlyGeometryBetween20And190CentimetresBlocks) {
  MapFixture f;
  f.g.voxel = 0.1;
  f.g.nx = 40;
  f.g.nz = 10;
  f.g.ny = 25;
  f.meshes.push_back(box_mesh(0.2, 0.0, 0.2, 0.8, 0.15, 0.8));      // a rug, below the band
  f.meshes.push_back(box_mesh(1.2, 2.0, 0.2, 1.8, 2.4, 0.8));       // a lamp, above the band
  f.meshes.push_back(box_mesh(2.23, 0.5, 0.23, 2.77, 0.8, 0.77));   // a table top, in the band
  f.meshes.push_back(box_mesh(3.05, 0.0, 0.05, 3.95, 2.45, 0.95));  // a tall cabinet through the band
  WalkableMap m = f.build();
  auto blocked_in = [&](int c0, int c1) {
    int n = 0;
    for (int r = 0; r < 10; ++r)
      for (int c = c0; c < c1; ++c) n += m.is_blocked(c, r);
    return n;
  };
  EXPECT_EQ(blocked_in(0, 10), 0);
  EXPECT_EQ(blocked_in(10, 20), 0);
  EXPECT_EQ(blocked_in(22, 28), 36);  // the 0.6 m top covers cells 22..27 × rows 2..7
  EXPECT_EQ(blocked_in(20, 22) + blocked_in(28, 30), 0);
  // The cabinet's walls pass through the band; its solid interior blocks the middle too.
  EXPECT_EQ(blocked_in(30, 40), 100);
  EXPECT_TRUE(m.is_blocked(35, 5));
}

TEST(WalkableMap, FloorHeightShiftsTheBand) {
  MapFixture f;
  f.g.voxel = 0.1;
  f.g.nx = f.g.nz = 10;
  f.g.ny = 30;
  f.g.origin.y() = 0.5;
  f.meshes.push_back(box_mesh(0.2, 0.5, 0.2, 0.8, 0.62, 0.8));  // 12 cm above a floor at 0.5
  EXPECT_EQ(f.build(0.5).blocked_count(), 0u);
  EXPECT_GT(f.build(0.0).blocked_count(), 0u);
}

TEST(Inflate, DistanceTransformIsExact) {
  std::mt19937 rng(11);
  const int w = 83, h = 61;
  std::vector<std::uint8_t> seed(w * h, 0);
  std::vector<std::pair<int, int>> pts;
  for (int i = 0; i < 40; ++i) {
    int x = rng() % w, y = rng() % h;
    seed[y * w + x] = 1;
    pts.emplace_back(x, y);
  }
  std::vector<double> d = squared_distance_transform(seed, w, h, 2);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      double best = 1e300;
      for (auto [px, py] : pts) best = std::min(best, double((px - x) * (px - x) + (py - y) * (py - y)));
      ASSERT_EQ(d[y * w + x], best) << x << "," << y;
    }
  std::vector<std::uint8_t> none(w * h, 0);
  EXPECT_TRUE(std::isinf(squared_distance_transform(none, w, h)[0]));
}

TEST(Inflate, BlocksExactlyTheCellsWithinTheRadius) {
  WalkableMap m;
  m.geom.cell = 0.05;
  m.geom.width = 41;
  m.geom.height = 41;
  m.blocked.assign(41 * 41, 0);
  m.blocked[m.geom.index(20, 20)] = 1;
  InflatedMap inf = inflate(m, 0.25, 2);
  // Cells whose centre is within 5 cells (0.25 m) of the blocked centre: the lattice points
  // of a radius-5 disc, 81 of them.
  EXPECT_EQ(inf.map.blocked_count(), 81u);
  EXPECT_TRUE(inf.map.is_blocked(25, 20));
  EXPECT_TRUE(inf.map.is_blocked(24, 23));   // 4² + 3² = 25
  EXPECT_FALSE(inf.map.is_blocked(24, 24));  // 32 > 25
  EXPECT_NEAR(inf.clearance[m.geom.index(23, 24)], 0.25, 1e-6);
  InflatedMap one = inflate(m, 0.25, 1);
  EXPECT_EQ(one.map.blocked, inf.map.blocked);
}

TEST(WalkableMap, ExampleMapsAreIdenticalForAnyThreadCount) {
  Scene scene = load_scene(test::source_dir() / "examples/cluttered_room/scene.json");
  std::vector<VoxelizeInput> in;
  for (const auto& o : scene.objects) in.push_back({&o.world, o.checks.solid()});
  OccupancyGrid occ = voxelize(in, scene_grid_geometry(scene, 0.05), 1);
  WalkableOptions one;
  one.threads = 1;
  WalkableMap a = build_walkable_map(in, occ, 0.0, one);
  InflatedMap ia = inflate(a, 0.25, 1);
  for (int t : {2, 5}) {
    WalkableOptions o;
    o.threads = t;
    WalkableMap b = build_walkable_map(in, occ, 0.0, o);
    EXPECT_EQ(a.blocked, b.blocked);
    EXPECT_EQ(ia.map.blocked, inflate(b, 0.25, t).map.blocked);
  }
  EXPECT_GT(a.blocked_count(), 200u);
  EXPECT_GT(ia.map.blocked_count(), a.blocked_count());
}

}  // namespace
}  // namespace waymark
