#pragma once
// OpenMesh as Waymark's halfedge mesh layer (the one translation unit that includes it).
// Untrusted files are parsed by Waymark's own readers (scene/mesh_readers.h: OpenMesh 9's
// PLY reader loops forever on a header without end_header) into a triangle soup; the soup
// becomes an OpenMesh mesh here — welding, cleanup and the display simplification work on
// it — and the indexed TriangleMesh the checks, voxels and the collision index use is read
// out of it.
#include <cstddef>
#include <memory>
#include <vector>

#include "scene/mesh.h"

namespace waymark {

class HalfedgeMesh {
 public:
  // Welds bit-identical positions (UV seams, per-face vertices of OBJ, glTF and STL) in
  // first-use order and drops the faces that are degenerate afterwards (a vertex twice).
  // A face OpenMesh's halfedge kernel refuses (a third face on an edge, a vertex joining
  // two fans: 7 % of the SAMP sofa, up to 38 % of its collider meshes) is held on copies of
  // its vertices, as OpenMesh's own importer does, so nothing is lost; each copy remembers
  // the welded vertex it stands for. Deterministic.
  static HalfedgeMesh from_soup(const TriangleMesh& soup);

  HalfedgeMesh();
  ~HalfedgeMesh();
  HalfedgeMesh(HalfedgeMesh&&) noexcept;
  HalfedgeMesh& operator=(HalfedgeMesh&&) noexcept;

  // The indexed triangles on the welded vertices, faces in the soup's order (copies mapped
  // back: the topology of the file, non-manifold edges included).
  TriangleMesh triangles() const;
  std::size_t face_count() const;
  std::size_t welded_vertex_count() const;
  std::size_t split_faces() const;  // faces held on vertex copies
  std::size_t dropped_faces() const;  // degenerate faces removed by the cleanup
  // A copy with at most `max_faces` triangles for display, simplified by OpenMesh's
  // quadric-error decimater (edge collapses that keep the surface's shape, normal flips
  // refused). Faces held on copies, and the vertices they share with the rest, stay where
  // they are (locked) and count against the budget, so the display has no holes or cracks.
  // Meshes within the budget come back as triangles(). Deterministic.
  TriangleMesh decimated(std::size_t max_faces) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// HalfedgeMesh::from_soup(mesh).decimated(max_faces): the viewer's copy of a big object.
TriangleMesh decimate_for_display(const TriangleMesh& mesh, std::size_t max_faces);

}  // namespace waymark
