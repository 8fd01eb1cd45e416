#include "scene/mesh.h"

#include <Eigen/Geometry>

namespace waymark {

Aabb3 bounds(const TriangleMesh& mesh) {
  Aabb3 box;
  for (const auto& f : mesh.faces)
    for (int i : f) box.extend(mesh.vertices[static_cast<std::size_t>(i)]);
  return box;
}

TriangleMesh transformed(const TriangleMesh& mesh, const Eigen::Matrix3d& rotation, const Eigen::Vector3d& scale,
                         const Eigen::Vector3d& translation) {
  TriangleMesh out;
  out.vertices.reserve(mesh.vertices.size());
  for (const auto& p : mesh.vertices) out.vertices.push_back(rotation * scale.cwiseProduct(p) + translation);
  out.faces = mesh.faces;
  if (scale.prod() < 0)
    for (auto& f : out.faces) std::swap(f[1], f[2]);
  return out;
}

double surface_area(const TriangleMesh& mesh) {
  double a = 0;
  for (const auto& f : mesh.faces) {
    const auto& p0 = mesh.vertices[static_cast<std::size_t>(f[0])];
    const auto& p1 = mesh.vertices[static_cast<std::size_t>(f[1])];
    const auto& p2 = mesh.vertices[static_cast<std::size_t>(f[2])];
    a += 0.5 * (p1 - p0).cross(p2 - p0).norm();
  }
  return a;
}

}  // namespace waymark
