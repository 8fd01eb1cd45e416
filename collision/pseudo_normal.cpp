#include "collision/pseudo_normal.h"

#include <Eigen/Geometry>
#include <cmath>

namespace waymark {

Eigen::Vector3d closest_point_on_triangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                          const Eigen::Vector3d& c, TriangleFeature* feature) {
  const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) {
    *feature = TriangleFeature::Vertex0;
    return a;
  }
  const Eigen::Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) {
    *feature = TriangleFeature::Vertex1;
    return b;
  }
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) {
    *feature = TriangleFeature::Edge01;
    return a + (d1 / (d1 - d3)) * ab;
  }
  const Eigen::Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) {
    *feature = TriangleFeature::Vertex2;
    return c;
  }
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) {
    *feature = TriangleFeature::Edge20;
    return a + (d2 / (d2 - d6)) * ac;
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    *feature = TriangleFeature::Edge12;
    return b + ((d4 - d3) / ((d4 - d3) + (d5 - d6))) * (c - b);
  }
  const double denom = 1.0 / (va + vb + vc);
  *feature = TriangleFeature::Face;
  return a + ab * (vb * denom) + ac * (vc * denom);
}

std::uint64_t PseudoNormals::edge_key(int a, int b) {
  const auto lo = static_cast<std::uint64_t>(std::min(a, b)), hi = static_cast<std::uint64_t>(std::max(a, b));
  return (lo << 32) | hi;
}

PseudoNormals::PseudoNormals(const TriangleMesh& mesh) : mesh_(&mesh) {
  vertex_.assign(mesh.vertices.size(), Eigen::Vector3d::Zero());
  face_.reserve(mesh.faces.size());
  for (const auto& f : mesh.faces) {
    const Eigen::Vector3d* v[3] = {&mesh.vertices[static_cast<std::size_t>(f[0])],
                                   &mesh.vertices[static_cast<std::size_t>(f[1])],
                                   &mesh.vertices[static_cast<std::size_t>(f[2])]};
    Eigen::Vector3d n = (*v[1] - *v[0]).cross(*v[2] - *v[0]);
    n = n.norm() > 0 ? Eigen::Vector3d(n.normalized()) : Eigen::Vector3d::Zero();
    face_.push_back(n);
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d e1 = *v[(k + 1) % 3] - *v[k], e2 = *v[(k + 2) % 3] - *v[k];
      vertex_[static_cast<std::size_t>(f[static_cast<std::size_t>(k)])] +=
          std::atan2(e1.cross(e2).norm(), e1.dot(e2)) * n;
      // Zero-initialized explicitly: Eigen's default constructor leaves a vector undefined.
      auto it = edge_
                    .emplace(edge_key(f[static_cast<std::size_t>(k)], f[static_cast<std::size_t>((k + 1) % 3)]),
                             Eigen::Vector3d::Zero())
                    .first;
      it->second += n;
    }
  }
}

Eigen::Vector3d PseudoNormals::at(std::size_t face, TriangleFeature feature) const {
  const auto& f = mesh_->faces[face];
  switch (feature) {
    case TriangleFeature::Face:
      return face_[face];
    case TriangleFeature::Vertex0:
      return vertex_[static_cast<std::size_t>(f[0])];
    case TriangleFeature::Vertex1:
      return vertex_[static_cast<std::size_t>(f[1])];
    case TriangleFeature::Vertex2:
      return vertex_[static_cast<std::size_t>(f[2])];
    case TriangleFeature::Edge01:
      return edge_.at(edge_key(f[0], f[1]));
    case TriangleFeature::Edge12:
      return edge_.at(edge_key(f[1], f[2]));
    case TriangleFeature::Edge20:
      return edge_.at(edge_key(f[2], f[0]));
  }
  return face_[face];
}

}  // namespace waymark
