#pragma once
// Angle-weighted pseudo-normals of a triangle mesh (Bærentzen & Aanæs 2005): the sign of
// (p − c) · n, with c the closest surface point and n the pseudo-normal of the face, edge or
// vertex c lies on, tells inside (negative) from outside — exactly for closed, consistently
// oriented meshes, approximately for open ones.
#include <Eigen/Core>
#include <unordered_map>
#include <vector>

#include "scene/mesh.h"

namespace waymark {

enum class TriangleFeature { Face, Edge01, Edge12, Edge20, Vertex0, Vertex1, Vertex2 };

// Closest point on triangle (a, b, c) to p (Ericson, Real-Time Collision Detection 5.1.5)
// and the feature it lies on.
Eigen::Vector3d closest_point_on_triangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                          const Eigen::Vector3d& c, TriangleFeature* feature);

class PseudoNormals {
 public:
  explicit PseudoNormals(const TriangleMesh& mesh);
  // The pseudo-normal at a feature of face f.
  Eigen::Vector3d at(std::size_t face, TriangleFeature feature) const;
  const TriangleMesh& mesh() const { return *mesh_; }

 private:
  static std::uint64_t edge_key(int a, int b);
  const TriangleMesh* mesh_;
  std::vector<Eigen::Vector3d> face_, vertex_;
  std::unordered_map<std::uint64_t, Eigen::Vector3d> edge_;
};

}  // namespace waymark
