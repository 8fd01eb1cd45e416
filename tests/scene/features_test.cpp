#include "scene/features.h"

#include <gtest/gtest.h>

#include <random>

#include "scene/mesh_io.h"
#include "test_util.h"

namespace waymark {
namespace {

TEST(DistanceField, IsTheExactDistanceToTheNearestOccupiedVoxel) {
  VoxelGridGeometry g;
  g.voxel = 0.1;
  g.nx = 13;
  g.ny = 9;
  g.nz = 11;
  OccupancyGrid grid;
  grid.geom = g;
  grid.cells.assign(g.size(), 0);
  std::mt19937 rng(4);
  std::vector<Eigen::Vector3i> seeds;
  for (int i = 0; i < 12; ++i) {
    Eigen::Vector3i s(rng() % g.nx, rng() % g.ny, rng() % g.nz);
    grid.cells[g.index(s.x(), s.y(), s.z())] = 1;
    seeds.push_back(s);
  }
  DistanceField df = distance_field(grid, 2);
  for (int z = 0; z < g.nz; ++z)
    for (int y = 0; y < g.ny; ++y)
      for (int x = 0; x < g.nx; ++x) {
        double best = 1e9;
        for (const auto& s : seeds) best = std::min(best, (s - Eigen::Vector3i(x, y, z)).cast<double>().norm() * 0.1);
        ASSERT_NEAR(df.dist[g.index(x, y, z)], best, 1e-6);
      }
  EXPECT_EQ(distance_field(grid, 1).dist, df.dist);
  // Outside the grid: plus the distance to the grid.
  EXPECT_NEAR(df.at(Eigen::Vector3d(-0.5, 0.05, 0.05)), df.dist[g.index(0, 0, 0)] + 0.5, 1e-6);
}

TEST(Features, CylinderSensorSeesABoxAheadOnly) {
  test::TempDir dir;
  // A 1 m cube standing 1 m in front (+z) of the origin.
  test::write_text(dir / "b.obj", test::box_obj(-0.5, 0, 0.5, 0.5, 1.0, 1.5));
  TriangleMesh box = load_mesh(dir / "b.obj");
  VoxelGridGeometry g;
  g.voxel = 0.05;
  g.origin = Eigen::Vector3d(-3, 0, -3);
  g.nx = g.nz = 120;
  g.ny = 50;
  OccupancyGrid occ = voxelize({{&box, true}}, g, 1);
  FloorFrame ahead;  // at the origin facing +z
  Eigen::VectorXd e = cylinder_sensor(occ, ahead);
  ASSERT_EQ(e.size(), kEnvDim);
  // Layer 1 (0.6 m), ring 1 (1 m), first sphere: straight ahead, inside the cube.
  EXPECT_EQ(e[63 + 6], 1.0);
  // Layer 0 (0.2 m): the same sphere dips below the floor, which is not an obstacle.
  EXPECT_GT(e[6], 0.8);
  EXPECT_LT(e[6], 1.0);
  // The sphere straight behind is empty; layers above the cube see nothing.
  EXPECT_EQ(e[6 + 13 / 2 + 1], 0.0);
  for (int i = 63 * 3; i < kEnvDim; ++i) EXPECT_EQ(e[i], 0.0) << i;
  FloorFrame behind;
  behind.facing = Eigen::Vector2d(0, -1);  // turned round: now the cube is behind
  EXPECT_EQ(cylinder_sensor(occ, behind)[63 + 6], 0.0);
  // Object grid in that frame: cells inside the cube have occupancy 1, far corners 0.
  DistanceField df = distance_field(occ, 1);
  Eigen::VectorXd I = object_grid_feature(box, df, ahead);
  ASSERT_EQ(I.size(), kObjectGridDim);
  double inside = 0;
  for (int c = 0; c < 512; ++c) inside += I[4 * c + 3] == 1.0;
  EXPECT_GT(inside, 100);
  EXPECT_LT(I[3], 1.0);  // the corner cell lies in the padding, outside the cube
  // Cell centres lie in the padded box, in the frame's coordinates.
  EXPECT_NEAR(I[0], -0.6 + 1.2 / 16, 1e-9);
  EXPECT_NEAR(I[2], 0.4 + 1.2 / 16, 1e-9);
}

}  // namespace
}  // namespace waymark
