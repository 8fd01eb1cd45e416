// The only translation unit that instantiates CGAL's Polygon Mesh Processing templates.
#include "scene/mesh_checks.h"

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/connected_components.h>
#include <CGAL/Polygon_mesh_processing/measure.h>
#include <CGAL/Polygon_mesh_processing/orientation.h>
#include <CGAL/Polygon_mesh_processing/polygon_soup_to_polygon_mesh.h>
#include <CGAL/Polygon_mesh_processing/self_intersections.h>
#include <CGAL/Surface_mesh.h>

#include <Eigen/Geometry>
#include <sstream>

namespace waymark {
namespace PMP = CGAL::Polygon_mesh_processing;
using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = Kernel::Point_3;
using SurfaceMesh = CGAL::Surface_mesh<Point>;

std::string MeshChecks::summary() const {
  std::ostringstream s;
  if (closed)
    s << "closed";
  else
    s << "open (" << boundary_edges << " boundary edges)";
  if (!manifold) s << ", non-manifold";
  if (!consistently_oriented)
    s << ", inconsistent orientation";
  else if (closed)
    s << (outward_oriented ? ", oriented outward" : ", oriented inward");
  s << (self_intersecting ? ", self-intersecting" : ", no self-intersections");
  if (degenerate_faces) s << ", " << degenerate_faces << " degenerate faces";
  return s.str();
}

MeshChecks check_mesh(const TriangleMesh& mesh) {
  MeshChecks c;
  c.triangles = mesh.faces.size();
  c.vertices = mesh.vertices.size();

  std::vector<Point> points;
  points.reserve(mesh.vertices.size());
  for (const auto& v : mesh.vertices) points.emplace_back(v.x(), v.y(), v.z());
  std::vector<std::vector<std::size_t>> polygons;
  polygons.reserve(mesh.faces.size());
  for (const auto& f : mesh.faces) {
    // A face naming one vertex twice (in the file, or after welding identical vertices) is
    // degenerate and cannot be part of a halfedge mesh: counted, and left out of the
    // topology checks (CGAL's preconditions require a valid mesh; fuzzer finding).
    if (f[0] == f[1] || f[1] == f[2] || f[0] == f[2]) {
      ++c.degenerate_faces;
      continue;
    }
    polygons.push_back(
        {static_cast<std::size_t>(f[0]), static_cast<std::size_t>(f[1]), static_cast<std::size_t>(f[2])});
    if (CGAL::collinear(points[static_cast<std::size_t>(f[0])], points[static_cast<std::size_t>(f[1])],
                        points[static_cast<std::size_t>(f[2])]))
      ++c.degenerate_faces;
  }

  if (polygons.empty()) return c;  // nothing but repeated-index faces: no topology to check

  // A soup that is a valid halfedge mesh as given is manifold and consistently oriented
  // (two faces traversing an edge in the same direction cannot be stitched).
  bool as_given = PMP::is_polygon_soup_a_polygon_mesh(polygons);
  SurfaceMesh sm;
  if (as_given) {
    c.manifold = true;
    c.consistently_oriented = true;
    PMP::polygon_soup_to_polygon_mesh(points, polygons, sm);
  } else {
    // Find out whether orientation alone is the problem: re-orient a copy; if that makes
    // it a mesh without duplicating vertices, the input was manifold but inconsistent.
    std::vector<Point> p2 = points;
    std::vector<std::vector<std::size_t>> poly2 = polygons;
    bool no_dup = PMP::orient_polygon_soup(p2, poly2);
    c.manifold = no_dup && p2.size() == points.size();
    c.consistently_oriented = false;
    PMP::polygon_soup_to_polygon_mesh(p2, poly2, sm);
  }

  std::size_t border = 0;
  for (auto h : sm.halfedges())
    if (sm.is_border(h)) ++border;
  c.boundary_edges = border;
  c.closed = border == 0 && c.manifold;

  auto fcc = sm.add_property_map<SurfaceMesh::Face_index, std::size_t>("f:cc").first;
  c.components = PMP::connected_components(sm, fcc);

  c.self_intersecting = PMP::does_self_intersect(sm);
  if (c.closed && c.consistently_oriented) {
    // Signed volume (divergence theorem) of the consistently oriented closed mesh: positive
    // when the faces wind outward. Not PMP::is_outward_oriented, which asserts on flat
    // closed meshes (two faces back to back; fuzzer finding): such a mesh encloses nothing
    // and is not outward oriented.
    double six_v = 0;
    for (const auto& f : polygons) {
      const Eigen::Vector3d& a = mesh.vertices[f[0]];
      const Eigen::Vector3d& b = mesh.vertices[f[1]];
      const Eigen::Vector3d& d = mesh.vertices[f[2]];
      six_v += a.dot(b.cross(d));
    }
    const double volume = six_v / 6.0;
    Eigen::Vector3d lo = mesh.vertices.front(), hi = lo;
    for (const auto& v : mesh.vertices) {
      lo = lo.cwiseMin(v);
      hi = hi.cwiseMax(v);
    }
    const double scale = (hi - lo).prod();  // the box's volume: "flat" is relative to it
    c.outward_oriented = volume > 1e-9 * std::max(scale, 1e-300);
    if (!c.self_intersecting) c.volume_m3 = std::abs(volume);
  }
  return c;
}

}  // namespace waymark
