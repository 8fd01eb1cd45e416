#include "scene/voxelize.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <random>

#include "scene/mesh_io.h"
#include "scene/scene.h"
#include "test_util.h"

namespace waymark {
namespace {

// Independent reference: the 13-axis separating-axis test (Akenine-Möller 2001), written
// without the voxelizer's precomputation.
bool sat_reference(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c,
                   const Eigen::Vector3d& bmin, const Eigen::Vector3d& bmax) {
  const Eigen::Vector3d centre = 0.5 * (bmin + bmax), half = 0.5 * (bmax - bmin);
  const Eigen::Vector3d v[3] = {a - centre, b - centre, c - centre};
  const Eigen::Vector3d e[3] = {v[1] - v[0], v[2] - v[1], v[0] - v[2]};
  std::vector<Eigen::Vector3d> axes = {Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY(), Eigen::Vector3d::UnitZ(),
                                       e[0].cross(e[1])};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) axes.push_back(Eigen::Vector3d::Unit(i).cross(e[j]));
  for (const auto& ax : axes) {
    if (ax.squaredNorm() < 1e-30) continue;
    double p0 = ax.dot(v[0]), p1 = ax.dot(v[1]), p2 = ax.dot(v[2]);
    double r = half.dot(ax.cwiseAbs());
    if (std::min({p0, p1, p2}) > r + 1e-12 || std::max({p0, p1, p2}) < -r - 1e-12) return false;
  }
  return true;
}

TEST(Voxelize, TriangleBoxTestAgreesWithTheSeparatingAxisReference) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.5, 1.5);
  int overlaps = 0, disagreements = 0;
  for (int i = 0; i < 200000; ++i) {
    Eigen::Vector3d a(u(rng), u(rng), u(rng)), b(u(rng), u(rng), u(rng)), c(u(rng), u(rng), u(rng));
    if (i % 2) {  // small triangles near the box as well
      b = a + 0.3 * (b - a);
      c = a + 0.3 * (c - a);
    }
    bool mine = triangle_overlaps_box(a, b, c, Eigen::Vector3d::Zero(), Eigen::Vector3d::Ones());
    bool ref = sat_reference(a, b, c, Eigen::Vector3d::Zero(), Eigen::Vector3d::Ones());
    overlaps += ref;
    disagreements += mine != ref;
  }
  EXPECT_GT(overlaps, 10000);
  EXPECT_EQ(disagreements, 0);
}

TriangleMesh random_soup(int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0), s(-0.15, 0.15);
  TriangleMesh m;
  for (int i = 0; i < n; ++i) {
    Eigen::Vector3d p(u(rng), u(rng), u(rng));
    for (int k = 0; k < 3; ++k) m.vertices.push_back(p + Eigen::Vector3d(s(rng), s(rng), s(rng)));
    m.faces.push_back({3 * i, 3 * i + 1, 3 * i + 2});
  }
  return m;
}

TEST(Voxelize, SurfaceVoxelsAreExactlyTheVoxelsTrianglesTouch) {
  TriangleMesh soup = random_soup(300, 3);
  VoxelGridGeometry g;
  g.origin = Eigen::Vector3d(-0.1, -0.1, -0.1);
  g.voxel = 0.07;
  g.nx = g.ny = g.nz = 18;
  OccupancyGrid grid = voxelize({{&soup, false}}, g, 2);
  std::size_t mismatches = 0, surface = 0;
  for (int z = 0; z < g.nz; ++z)
    for (int y = 0; y < g.ny; ++y)
      for (int x = 0; x < g.nx; ++x) {
        Eigen::Vector3d lo = g.origin + g.voxel * Eigen::Vector3d(x, y, z),
                        hi = lo + Eigen::Vector3d::Constant(g.voxel);
        bool ref = false;
        for (const auto& f : soup.faces)
          if (sat_reference(soup.vertices[f[0]], soup.vertices[f[1]], soup.vertices[f[2]], lo, hi)) {
            ref = true;
            break;
          }
        surface += ref;
        mismatches += ref != (grid.at(x, y, z) == Voxel::Surface);
      }
  EXPECT_GT(surface, 500u);
  EXPECT_EQ(mismatches, 0u);
}

TEST(Voxelize, ClosedBoxGetsItsInteriorFilledAndOpenOneDoesNot) {
  test::TempDir dir;
  test::write_text(dir / "box.obj", test::box_obj(0.13, 0.13, 0.13, 0.87, 0.87, 0.87));
  TriangleMesh box = load_mesh(dir / "box.obj");
  VoxelGridGeometry g;
  g.voxel = 0.1;
  g.nx = g.ny = g.nz = 10;
  OccupancyGrid solid = voxelize({{&box, true}}, g, 1);
  // Faces at 0.13 and 0.87 lie inside voxel layers 1 and 8: those are surface, 2..7 inside.
  std::size_t bad = 0;
  for (int z = 0; z < 10; ++z)
    for (int y = 0; y < 10; ++y)
      for (int x = 0; x < 10; ++x) {
        auto layer = [](int i) { return i == 1 || i == 8 ? 1 : (i >= 2 && i <= 7 ? 2 : 0); };
        int lx = layer(x), ly = layer(y), lz = layer(z);
        Voxel expect = Voxel::Outside;
        if (lx && ly && lz) expect = (lx == 1 || ly == 1 || lz == 1) ? Voxel::Surface : Voxel::Inside;
        bad += solid.at(x, y, z) != expect;
      }
  EXPECT_EQ(bad, 0u);
  EXPECT_EQ(solid.count(Voxel::Inside), 216u);
  EXPECT_EQ(solid.count(Voxel::Surface), 512u - 216u);
  OccupancyGrid open = voxelize({{&box, false}}, g, 1);
  EXPECT_EQ(open.count(Voxel::Inside), 0u);
}

TEST(Voxelize, RotatedSolidInteriorMatchesPointInBoxTest) {
  test::TempDir dir;
  test::write_text(dir / "box.obj", test::box_obj(-0.3, -0.2, -0.25, 0.3, 0.2, 0.25));
  TriangleMesh local = load_mesh(dir / "box.obj");
  Eigen::Matrix3d r =
      (Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitY()) * Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitX()))
          .toRotationMatrix();
  TriangleMesh box = transformed(local, r, Eigen::Vector3d::Ones(), Eigen::Vector3d(0.5, 0.5, 0.5));
  VoxelGridGeometry g;
  g.voxel = 0.02;
  g.nx = g.ny = g.nz = 50;
  OccupancyGrid grid = voxelize({{&box, true}}, g, 2);
  std::size_t wrong = 0, inside = 0;
  for (int z = 0; z < 50; ++z)
    for (int y = 0; y < 50; ++y)
      for (int x = 0; x < 50; ++x) {
        Eigen::Vector3d p = r.transpose() * (g.centre(x, y, z) - Eigen::Vector3d(0.5, 0.5, 0.5));
        bool in = std::abs(p.x()) < 0.3 && std::abs(p.y()) < 0.2 && std::abs(p.z()) < 0.25;
        Voxel v = grid.at(x, y, z);
        if (v == Voxel::Surface) continue;  // the conservative shell
        inside += in;
        wrong += in != (v == Voxel::Inside);
      }
  EXPECT_GT(inside, 5000u);
  EXPECT_EQ(wrong, 0u);
}

TEST(Voxelize, GridsAreBitIdenticalForAnyThreadCount) {
  Scene scene = load_scene(test::source_dir() / "examples/cluttered_room/scene.json");
  OccupancyGrid one = voxelize_scene(scene, 0.03, 1);
  EXPECT_GT(one.count(Voxel::Surface), 1000u);
  EXPECT_GT(one.count(Voxel::Inside), 1000u);
  for (int t : {2, 3, 7}) {
    OccupancyGrid other = voxelize_scene(scene, 0.03, t);
    EXPECT_EQ(one.cells, other.cells) << t << " threads";
  }
}

}  // namespace
}  // namespace waymark
