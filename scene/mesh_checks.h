#pragma once
// Mesh checks (CGAL Polygon Mesh Processing) kept per object: later stages choose the
// inside/outside test from them (exact parity for closed, oriented, non-self-intersecting
// meshes; nearest-face normal sign otherwise).
#include <string>

#include "scene/mesh.h"

namespace waymark {

struct MeshChecks {
  std::size_t triangles = 0;
  std::size_t vertices = 0;
  std::size_t components = 0;
  bool manifold = false;               // every edge has at most two faces, vertices are manifold
  bool consistently_oriented = false;  // neighbouring faces agree on winding
  bool closed = false;                 // no boundary edges (watertight)
  bool outward_oriented = false;       // closed and the normals point outwards
  bool self_intersecting = false;
  std::size_t degenerate_faces = 0;  // zero-area triangles
  std::size_t boundary_edges = 0;
  double volume_m3 = 0;  // enclosed volume when closed, else 0

  // True when parity tests on this mesh are exact.
  bool solid() const { return closed && consistently_oriented && !self_intersecting; }
  // One line for humans, e.g. "closed, oriented outward, no self-intersections".
  std::string summary() const;
};

MeshChecks check_mesh(const TriangleMesh& mesh);

}  // namespace waymark
