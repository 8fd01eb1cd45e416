#pragma once
// OpenMesh as Waymark's halfedge mesh layer (the one translation unit that includes it).
// Untrusted files are parsed by Waymark's own readers (scene/mesh_readers.h: OpenMesh 9's
// PLY reader loops forever on a header without end_header); what a halfedge structure is
// for — today the display simplification of big meshes — goes through OpenMesh here. The
// checks, voxels and the collision index always use the exact TriangleMesh.
#include <cstddef>

#include "scene/mesh.h"

namespace waymark {

// A copy of `mesh` with at most `max_faces` triangles for display, simplified by OpenMesh's
// quadric-error decimater (edge collapses that keep the surface's shape, normal flips
// refused). Meshes within the budget come back unchanged. Faces OpenMesh's halfedge kernel
// cannot hold (a third face on an edge, a vertex joining two fans: 7 % of the SAMP sofa,
// up to 38 % of its collider meshes) are kept as they are and count against the budget, so
// the display has no holes. Deterministic.
TriangleMesh decimate_for_display(const TriangleMesh& mesh, std::size_t max_faces);

}  // namespace waymark
