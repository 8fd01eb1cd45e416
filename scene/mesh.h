#pragma once
// TriangleMesh: the one mesh type of Waymark — indexed triangles, double precision, in
// whatever frame the producer states (file frame after loading, world after placement).
#include <Eigen/Core>
#include <array>
#include <limits>
#include <vector>

namespace waymark {

struct TriangleMesh {
  std::vector<Eigen::Vector3d> vertices;
  std::vector<std::array<int, 3>> faces;

  std::size_t triangle_count() const { return faces.size(); }
  bool empty() const { return faces.empty(); }
};

struct Aabb3 {
  Eigen::Vector3d min = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d max = Eigen::Vector3d::Constant(-std::numeric_limits<double>::infinity());
  void extend(const Eigen::Vector3d& p) {
    min = min.cwiseMin(p);
    max = max.cwiseMax(p);
  }
  void extend(const Aabb3& b) {
    min = min.cwiseMin(b.min);
    max = max.cwiseMax(b.max);
  }
  bool valid() const { return (min.array() <= max.array()).all(); }
};

Aabb3 bounds(const TriangleMesh& mesh);

// Applies p -> R (s ⊙ p) + t to every vertex; flips the winding when det(diag(s)) < 0 so
// outward faces stay outward.
TriangleMesh transformed(const TriangleMesh& mesh, const Eigen::Matrix3d& rotation, const Eigen::Vector3d& scale,
                         const Eigen::Vector3d& translation);

// Sum of triangle areas (m² when the mesh is in metres).
double surface_area(const TriangleMesh& mesh);

}  // namespace waymark
