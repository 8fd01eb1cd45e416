#include "collision/cgal_index.h"

#include <CGAL/AABB_traits.h>
#include <CGAL/AABB_tree.h>
#include <CGAL/AABB_triangle_primitive.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/polygon_soup_to_polygon_mesh.h>
#include <CGAL/Side_of_triangle_mesh.h>
#include <CGAL/Surface_mesh.h>

#include <Eigen/Geometry>

#include "collision/pseudo_normal.h"
#include "core/error.h"

namespace waymark {

using K = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = K::Point_3;
using Triangle = K::Triangle_3;
using TriIter = std::vector<Triangle>::const_iterator;
using Primitive = CGAL::AABB_triangle_primitive<K, TriIter>;
using Tree = CGAL::AABB_tree<CGAL::AABB_traits<K, Primitive>>;
using SurfaceMesh = CGAL::Surface_mesh<Point>;
using SideOf = CGAL::Side_of_triangle_mesh<SurfaceMesh, K>;

struct CgalIndex::Impl {
  struct Object {
    const TriangleMesh* mesh = nullptr;
    std::vector<Triangle> tris;
    std::unique_ptr<Tree> tree;
    std::unique_ptr<PseudoNormals> normals;
    std::unique_ptr<SurfaceMesh> sm;
    std::unique_ptr<SideOf> side;
  };
  std::vector<Object> objects;
};

CgalIndex::CgalIndex(const std::vector<const TriangleMesh*>& meshes, const std::vector<bool>& closed)
    : impl_(std::make_unique<Impl>()) {
  impl_->objects.resize(meshes.size());
  for (std::size_t o = 0; o < meshes.size(); ++o) {
    Impl::Object& ob = impl_->objects[o];
    const TriangleMesh& m = *meshes[o];
    ob.mesh = &m;
    auto P = [&](int i) {
      const auto& v = m.vertices[static_cast<std::size_t>(i)];
      return Point(v.x(), v.y(), v.z());
    };
    for (const auto& f : m.faces) ob.tris.emplace_back(P(f[0]), P(f[1]), P(f[2]));
    ob.normals = std::make_unique<PseudoNormals>(m);
    ob.tree = std::make_unique<Tree>(ob.tris.begin(), ob.tris.end());
    ob.tree->build();
    ob.tree->accelerate_distance_queries();  // built now, so concurrent queries are safe
    if (closed[o]) {
      std::vector<Point> pts;
      for (const auto& v : m.vertices) pts.emplace_back(v.x(), v.y(), v.z());
      std::vector<std::vector<std::size_t>> polys;
      for (const auto& f : m.faces)
        polys.push_back(
            {static_cast<std::size_t>(f[0]), static_cast<std::size_t>(f[1]), static_cast<std::size_t>(f[2])});
      ob.sm = std::make_unique<SurfaceMesh>();
      CGAL::Polygon_mesh_processing::polygon_soup_to_polygon_mesh(pts, polys, *ob.sm);
      ob.side = std::make_unique<SideOf>(*ob.sm);
    }
  }
}

CgalIndex::~CgalIndex() = default;

double CgalIndex::distance(int object, const Eigen::Vector3d& p) const {
  const auto& ob = impl_->objects[static_cast<std::size_t>(object)];
  return std::sqrt(CGAL::to_double(ob.tree->squared_distance(Point(p.x(), p.y(), p.z()))));
}

bool CgalIndex::inside_pseudo_normal(int object, const Eigen::Vector3d& p) const {
  const auto& ob = impl_->objects[static_cast<std::size_t>(object)];
  const auto cp = ob.tree->closest_point_and_primitive(Point(p.x(), p.y(), p.z()));
  const std::size_t f = static_cast<std::size_t>(cp.second - ob.tris.begin());
  const auto& face = ob.mesh->faces[f];
  // The feature (face, edge or vertex) of the closest point, found exactly on that triangle.
  TriangleFeature feature;
  const Eigen::Vector3d c = closest_point_on_triangle(p, ob.mesh->vertices[static_cast<std::size_t>(face[0])],
                                                      ob.mesh->vertices[static_cast<std::size_t>(face[1])],
                                                      ob.mesh->vertices[static_cast<std::size_t>(face[2])], &feature);
  return (p - c).dot(ob.normals->at(f, feature)) < 0;
}

bool CgalIndex::inside_exact(int object, const Eigen::Vector3d& p) const {
  const auto& ob = impl_->objects[static_cast<std::size_t>(object)];
  if (!ob.side) throw Error("inside_exact needs a closed mesh");
  return (*ob.side)(Point(p.x(), p.y(), p.z())) == CGAL::ON_BOUNDED_SIDE;
}

}  // namespace waymark
