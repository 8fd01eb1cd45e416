#include "scene/mesh_layer.h"

#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>
#include <OpenMesh/Core/System/omstream.hh>
#include <OpenMesh/Tools/Decimater/DecimaterT.hh>
#include <OpenMesh/Tools/Decimater/ModNormalFlippingT.hh>
#include <OpenMesh/Tools/Decimater/ModQuadricT.hh>
#include <cstring>
#include <unordered_map>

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

// A position's bits: welding merges only bit-identical coordinates (+0.0 and -0.0 are the
// same point).
struct BitsKey {
  std::uint64_t x, y, z;
  bool operator==(const BitsKey& o) const { return x == o.x && y == o.y && z == o.z; }
};
struct BitsHash {
  std::size_t operator()(const BitsKey& k) const {
    std::uint64_t h = k.x * 0x9E3779B97F4A7C15ull;
    h ^= k.y + 0x7F4A7C159E3779B9ull + (h << 6) + (h >> 2);
    h ^= k.z + 0x94D049BB133111EBull + (h << 6) + (h >> 2);
    return static_cast<std::size_t>(h);
  }
};
BitsKey key_of(const Eigen::Vector3d& p) {
  BitsKey k{};
  const double x = p.x() + 0.0, y = p.y() + 0.0, z = p.z() + 0.0;
  std::memcpy(&k.x, &x, 8);
  std::memcpy(&k.y, &y, 8);
  std::memcpy(&k.z, &z, 8);
  return k;
}

}  // namespace

struct HalfedgeMesh::Impl {
  OmMesh om;
  std::size_t welded = 0;                  // OpenMesh vertices [0, welded) are the welded ones
  std::vector<int> stands_for;             // per OpenMesh vertex: the welded vertex it is
  std::vector<std::array<int, 3>> faces;   // per OpenMesh face: its welded corners, file order
  std::size_t split = 0, dropped = 0;
};

HalfedgeMesh::HalfedgeMesh() : impl_(std::make_unique<Impl>()) {}
HalfedgeMesh::~HalfedgeMesh() = default;
HalfedgeMesh::HalfedgeMesh(HalfedgeMesh&&) noexcept = default;
HalfedgeMesh& HalfedgeMesh::operator=(HalfedgeMesh&&) noexcept = default;

HalfedgeMesh HalfedgeMesh::from_soup(const TriangleMesh& soup) {
  // OpenMesh prints a line to stderr for every face its kernel refuses ("complex edge");
  // those faces are expected and held on copies, and the mesh checks report the topology.
  static const bool quiet = [] {
    omerr().disable();
    return true;
  }();
  (void)quiet;
  HalfedgeMesh out;
  Impl& m = *out.impl_;
  std::unordered_map<BitsKey, int, BitsHash> index;
  index.reserve(soup.vertices.size());
  std::vector<int> remap(soup.vertices.size(), -1);
  std::vector<Eigen::Vector3d> welded;
  auto weld = [&](int v) {
    int& r = remap[static_cast<std::size_t>(v)];
    if (r >= 0) return r;
    const Eigen::Vector3d& p = soup.vertices[static_cast<std::size_t>(v)];
    const auto [it, inserted] = index.emplace(key_of(p), static_cast<int>(welded.size()));
    if (inserted) welded.push_back(p);
    r = it->second;
    return r;
  };
  // Welded corners first (vertex order = first use), then the OpenMesh mesh over them.
  std::vector<std::array<int, 3>> faces;
  faces.reserve(soup.faces.size());
  for (const auto& f : soup.faces) {
    const std::array<int, 3> g{weld(f[0]), weld(f[1]), weld(f[2])};
    if (g[0] == g[1] || g[1] == g[2] || g[0] == g[2]) {
      ++m.dropped;
      continue;
    }
    faces.push_back(g);
  }
  m.welded = welded.size();
  m.om.reserve(welded.size(), 3 * faces.size() / 2, faces.size());
  std::vector<OmMesh::VertexHandle> vh;
  vh.reserve(welded.size());
  for (const auto& p : welded) vh.push_back(m.om.add_vertex(OmMesh::Point(p.x(), p.y(), p.z())));
  m.stands_for.resize(welded.size());
  for (std::size_t i = 0; i < welded.size(); ++i) m.stands_for[i] = static_cast<int>(i);
  for (const auto& g : faces) {
    OmMesh::VertexHandle c[3] = {vh[static_cast<std::size_t>(g[0])], vh[static_cast<std::size_t>(g[1])],
                                 vh[static_cast<std::size_t>(g[2])]};
    if (!m.om.add_face(c[0], c[1], c[2]).is_valid()) {
      // The kernel refuses it (complex edge or vertex): the face gets copies of its corners.
      for (int k = 0; k < 3; ++k) {
        // A copy of the point first: add_vertex may reallocate the array point() refers into.
        const OmMesh::Point p = m.om.point(c[k]);
        c[k] = m.om.add_vertex(p);
        m.stands_for.push_back(g[static_cast<std::size_t>(k)]);
      }
      m.om.add_face(c[0], c[1], c[2]);
      ++m.split;
    }
    m.faces.push_back(g);
  }
  return out;
}

TriangleMesh HalfedgeMesh::triangles() const {
  TriangleMesh out;
  out.vertices.reserve(impl_->welded);
  for (std::size_t i = 0; i < impl_->welded; ++i) {
    const OmMesh::Point& p = impl_->om.point(OmMesh::VertexHandle(static_cast<int>(i)));
    out.vertices.emplace_back(p[0], p[1], p[2]);
  }
  out.faces = impl_->faces;
  return out;
}

std::size_t HalfedgeMesh::face_count() const { return impl_->faces.size(); }
std::size_t HalfedgeMesh::welded_vertex_count() const { return impl_->welded; }
std::size_t HalfedgeMesh::split_faces() const { return impl_->split; }
std::size_t HalfedgeMesh::dropped_faces() const { return impl_->dropped; }

TriangleMesh HalfedgeMesh::decimated(std::size_t max_faces) const {
  if (impl_->faces.size() <= max_faces) return triangles();
  OmMesh om = impl_->om;
  // Faces on copies stay as they are: their corners and the welded vertices they copy are
  // locked (an edge collapse never removes a locked vertex), so no hole and no crack.
  for (std::size_t v = impl_->welded; v < impl_->stands_for.size(); ++v) {
    om.status(OmMesh::VertexHandle(static_cast<int>(v))).set_locked(true);
    om.status(OmMesh::VertexHandle(impl_->stands_for[v])).set_locked(true);
  }
  om.request_face_normals();
  om.update_face_normals();
  OpenMesh::Decimater::DecimaterT<OmMesh> decimater(om);
  OpenMesh::Decimater::ModQuadricT<OmMesh>::Handle quadric;
  OpenMesh::Decimater::ModNormalFlippingT<OmMesh>::Handle no_flips;
  decimater.add(quadric);
  decimater.add(no_flips);
  decimater.initialize();
  decimater.decimate_to_faces(0, max_faces);
  om.garbage_collection();
  TriangleMesh out;
  out.vertices.reserve(om.n_vertices());
  for (const auto& v : om.vertices()) {
    const OmMesh::Point& p = om.point(v);
    out.vertices.emplace_back(p[0], p[1], p[2]);
  }
  for (const auto& f : om.faces()) {
    std::array<int, 3> tri{};
    int k = 0;
    for (const auto& v : om.fv_range(f))
      if (k < 3) tri[static_cast<std::size_t>(k++)] = v.idx();
    if (k == 3) out.faces.push_back(tri);
  }
  return out;
}

TriangleMesh decimate_for_display(const TriangleMesh& mesh, std::size_t max_faces) {
  if (mesh.faces.size() <= max_faces) return mesh;
  return HalfedgeMesh::from_soup(mesh).decimated(max_faces);
}

}  // namespace waymark
