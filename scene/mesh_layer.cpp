#include "scene/mesh_layer.h"

#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>
#include <OpenMesh/Tools/Decimater/DecimaterT.hh>
#include <OpenMesh/Tools/Decimater/ModNormalFlippingT.hh>
#include <OpenMesh/Tools/Decimater/ModQuadricT.hh>

namespace waymark {

namespace {

struct Traits : public OpenMesh::DefaultTraits {
  using Point = OpenMesh::Vec3d;
  using Normal = OpenMesh::Vec3d;
  VertexAttributes(OpenMesh::Attributes::Status);
  FaceAttributes(OpenMesh::Attributes::Status | OpenMesh::Attributes::Normal);
  EdgeAttributes(OpenMesh::Attributes::Status);
  HalfedgeAttributes(OpenMesh::Attributes::Status | OpenMesh::Attributes::PrevHalfedge);
};
using OmMesh = OpenMesh::TriMesh_ArrayKernelT<Traits>;

// The faces OpenMesh accepts; the ones its halfedge kernel refuses (a third face on an edge,
// a vertex joining two fans) go to `refused` (degenerate faces are dropped).
OmMesh to_openmesh(const TriangleMesh& mesh, std::vector<std::array<int, 3>>* refused) {
  OmMesh om;
  std::vector<OmMesh::VertexHandle> vh;
  vh.reserve(mesh.vertices.size());
  for (const auto& v : mesh.vertices) vh.push_back(om.add_vertex(OmMesh::Point(v.x(), v.y(), v.z())));
  for (const auto& f : mesh.faces) {
    if (f[0] == f[1] || f[1] == f[2] || f[0] == f[2]) continue;
    const auto h = om.add_face(vh[static_cast<std::size_t>(f[0])], vh[static_cast<std::size_t>(f[1])],
                               vh[static_cast<std::size_t>(f[2])]);
    if (!h.is_valid()) refused->push_back(f);
  }
  return om;
}

TriangleMesh from_openmesh(const OmMesh& om) {
  TriangleMesh out;
  std::vector<int> index(om.n_vertices(), -1);
  for (const auto& f : om.faces()) {
    if (om.status(f).deleted()) continue;
    std::array<int, 3> tri{};
    int k = 0;
    for (const auto& v : om.fv_range(f)) {
      int& i = index[static_cast<std::size_t>(v.idx())];
      if (i < 0) {
        i = static_cast<int>(out.vertices.size());
        const OmMesh::Point& p = om.point(v);
        out.vertices.emplace_back(p[0], p[1], p[2]);
      }
      if (k < 3) tri[static_cast<std::size_t>(k)] = i;
      ++k;
    }
    if (k == 3) out.faces.push_back(tri);
  }
  return out;
}

}  // namespace

TriangleMesh decimate_for_display(const TriangleMesh& mesh, std::size_t max_faces) {
  if (mesh.faces.size() <= max_faces) return mesh;
  std::vector<std::array<int, 3>> refused;
  OmMesh om = to_openmesh(mesh, &refused);
  // Faces OpenMesh cannot hold stay as they are (so the display has no holes) and count
  // against the budget.
  const std::size_t target = refused.size() < max_faces ? max_faces - refused.size() : 0;
  om.request_face_normals();
  om.update_face_normals();
  OpenMesh::Decimater::DecimaterT<OmMesh> decimater(om);
  OpenMesh::Decimater::ModQuadricT<OmMesh>::Handle quadric;
  OpenMesh::Decimater::ModNormalFlippingT<OmMesh>::Handle no_flips;
  decimater.add(quadric);
  decimater.add(no_flips);
  decimater.initialize();
  decimater.decimate_to_faces(0, target);
  om.garbage_collection();
  TriangleMesh out = from_openmesh(om);
  std::vector<int> index(mesh.vertices.size(), -1);
  for (const auto& f : refused) {
    std::array<int, 3> tri{};
    for (int k = 0; k < 3; ++k) {
      int& i = index[static_cast<std::size_t>(f[static_cast<std::size_t>(k)])];
      if (i < 0) {
        i = static_cast<int>(out.vertices.size());
        out.vertices.push_back(mesh.vertices[static_cast<std::size_t>(f[static_cast<std::size_t>(k)])]);
      }
      tri[static_cast<std::size_t>(k)] = i;
    }
    out.faces.push_back(tri);
  }
  return out;
}

}  // namespace waymark
