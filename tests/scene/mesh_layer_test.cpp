#include "scene/mesh_layer.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>

namespace waymark {
namespace {

// A UV sphere of radius r: `rings` × `segments` quads split in two, poles as triangle fans.
TriangleMesh sphere(double r, int rings, int segments) {
  TriangleMesh m;
  m.vertices.emplace_back(0, r, 0);
  for (int i = 1; i < rings; ++i)
    for (int j = 0; j < segments; ++j) {
      const double th = M_PI * i / rings, ph = 2 * M_PI * j / segments;
      m.vertices.emplace_back(r * std::sin(th) * std::cos(ph), r * std::cos(th), r * std::sin(th) * std::sin(ph));
    }
  m.vertices.emplace_back(0, -r, 0);
  const int south = static_cast<int>(m.vertices.size()) - 1;
  auto at = [&](int i, int j) { return 1 + (i - 1) * segments + (j % segments); };
  for (int j = 0; j < segments; ++j) m.faces.push_back({0, at(1, j + 1), at(1, j)});
  for (int i = 1; i + 1 < rings; ++i)
    for (int j = 0; j < segments; ++j) {
      m.faces.push_back({at(i, j), at(i, j + 1), at(i + 1, j + 1)});
      m.faces.push_back({at(i, j), at(i + 1, j + 1), at(i + 1, j)});
    }
  for (int j = 0; j < segments; ++j) m.faces.push_back({south, at(rings - 1, j), at(rings - 1, j + 1)});
  return m;
}

TEST(MeshLayer, DecimationMeetsTheBudgetAndKeepsTheShape) {
  const TriangleMesh s = sphere(0.5, 60, 100);  // 11,800 triangles
  ASSERT_GT(s.faces.size(), 11000u);
  const TriangleMesh d = decimate_for_display(s, 1000);
  EXPECT_LE(d.faces.size(), 1000u);
  EXPECT_GT(d.faces.size(), 800u);
  // Every kept vertex is a vertex of the sphere (collapses keep one end), and every face's
  // centre lies close to the sphere: the shape survives a 12-fold reduction.
  double worst = 0;
  for (const auto& f : d.faces) {
    const Eigen::Vector3d c = (d.vertices[f[0]] + d.vertices[f[1]] + d.vertices[f[2]]) / 3.0;
    worst = std::max(worst, std::abs(c.norm() - 0.5));
  }
  EXPECT_LT(worst, 0.01) << "largest distance of a face centre from the sphere (m)";
  for (const auto& v : d.vertices) EXPECT_NEAR(v.norm(), 0.5, 1e-9);
  // Faces keep their outward winding: the signed volume is positive and close to the
  // sphere's, and (up to the odd sliver, whose normal rounding decides) every face's normal
  // points away from the centre.
  double volume = 0;
  int inward = 0;
  for (const auto& f : d.faces) {
    const Eigen::Vector3d &a = d.vertices[f[0]], &b = d.vertices[f[1]], &c = d.vertices[f[2]];
    volume += a.dot(b.cross(c)) / 6.0;
    inward += (b - a).cross(c - a).dot(a + b + c) <= 0;
  }
  EXPECT_GT(volume, 0.95 * 4.0 / 3.0 * M_PI * 0.125);
  EXPECT_LE(inward, static_cast<int>(d.faces.size() / 100));
  // Deterministic.
  const TriangleMesh again = decimate_for_display(s, 1000);
  EXPECT_EQ(again.faces, d.faces);
  EXPECT_EQ(again.vertices, d.vertices);
}

// A third face on an edge (non-manifold, as in scanned and SAMP meshes) cannot go into
// OpenMesh's halfedge kernel: it is kept as it is, inside the budget, so nothing vanishes.
TEST(MeshLayer, FacesOpenMeshCannotHoldAreKeptWithinTheBudget) {
  TriangleMesh s = sphere(0.5, 30, 50);
  const int a = s.faces[100][0], b = s.faces[100][1];
  s.vertices.emplace_back(0.0, 2.0, 0.0);  // fins on edge (a, b), far above the sphere
  s.vertices.emplace_back(0.1, 2.5, 0.0);
  const int f1 = static_cast<int>(s.vertices.size()) - 2, f2 = f1 + 1;
  s.faces.push_back({a, b, f1});
  s.faces.push_back({b, a, f2});
  const TriangleMesh d = decimate_for_display(s, 500);
  EXPECT_LE(d.faces.size(), 500u);
  EXPECT_GT(d.faces.size(), 400u);
  int fins = 0;
  for (const auto& f : d.faces)
    for (int k : f) fins += d.vertices[static_cast<std::size_t>(k)].y() > 1.9;
  EXPECT_GE(fins, 1) << "the refused fin faces are in the display copy";
}

// The soup of a file becomes the OpenMesh mesh: bit-identical positions welded in first-use
// order, degenerate faces dropped, a face the halfedge kernel refuses held on copies of its
// corners — and triangles() gives back the file's topology, that face on the welded
// vertices (so the checks still see the non-manifold edge).
TEST(MeshLayer, TheSoupIsWeldedCleanedAndKeepsEveryFace) {
  TriangleMesh soup;
  // Two triangles sharing edge (1, 2) written with per-face vertices (as STL does), a third
  // face on the same edge, and one face that welds into a degenerate one.
  soup.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0},
                   {1, 0, 0}, {0, 1, 0}, {0.5, 0.5, 1}, {2, 2, 2}, {2, 2, 2}, {3, 2, 2}};
  soup.faces = {{0, 1, 2}, {3, 4, 5}, {6, 7, 8}, {9, 10, 11}};
  const HalfedgeMesh h = HalfedgeMesh::from_soup(soup);
  EXPECT_EQ(h.face_count(), 3u);
  EXPECT_EQ(h.dropped_faces(), 1u);
  EXPECT_EQ(h.split_faces(), 1u);  // the third face on edge (1, 2)
  EXPECT_EQ(h.welded_vertex_count(), 7u);  // 0, 1, 2, 4, 8 welded, plus the dropped face's two
  const TriangleMesh t = h.triangles();
  ASSERT_EQ(t.faces.size(), 3u);
  EXPECT_EQ(t.faces[0], (std::array<int, 3>{0, 1, 2}));
  EXPECT_EQ(t.faces[1], (std::array<int, 3>{1, 3, 2}));
  EXPECT_EQ(t.faces[2], (std::array<int, 3>{1, 2, 4}));  // on the welded vertices, not copies
  EXPECT_EQ(t.vertices[4], Eigen::Vector3d(0.5, 0.5, 1));
}

TEST(MeshLayer, MeshesWithinTheBudgetComeBackUnchanged) {
  const TriangleMesh s = sphere(1.0, 10, 12);
  const TriangleMesh d = decimate_for_display(s, s.faces.size());
  EXPECT_EQ(d.faces, s.faces);
  EXPECT_EQ(d.vertices, s.vertices);
}

}  // namespace
}  // namespace waymark
