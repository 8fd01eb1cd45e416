#pragma once
// CGAL AABB trees of the scene's objects: distances to the surface, the nearest-face
// pseudo-normal inside test for open or broken meshes, and CGAL's exact
// Side_of_triangle_mesh (the reference in tests; closed meshes only). The only collision
// translation unit that includes CGAL.
#include <Eigen/Core>
#include <memory>
#include <vector>

#include "scene/mesh.h"

namespace waymark {

class CgalIndex {
 public:
  // `closed[i]`: whether object i may use Side_of_triangle_mesh.
  CgalIndex(const std::vector<const TriangleMesh*>& meshes, const std::vector<bool>& closed);
  ~CgalIndex();
  CgalIndex(const CgalIndex&) = delete;
  CgalIndex& operator=(const CgalIndex&) = delete;

  double distance(int object, const Eigen::Vector3d& p) const;
  // Sign of (p − c) · n at the closest point c, n the angle-weighted pseudo-normal of the
  // face, edge or vertex c lies on (Bærentzen & Aanæs): negative means inside.
  bool inside_pseudo_normal(int object, const Eigen::Vector3d& p) const;
  // Exact, closed meshes only (throws otherwise).
  bool inside_exact(int object, const Eigen::Vector3d& p) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace waymark
