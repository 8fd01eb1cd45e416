#include "collision/cgal_index.h"

#include <CGAL/AABB_traits.h>
#include <CGAL/AABB_tree.h>
#include <CGAL/AABB_triangle_primitive.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/polygon_soup_to_polygon_mesh.h>
#include <CGAL/Side_of_triangle_mesh.h>
#include <CGAL/Surface_mesh.h>

#include <Eigen/Geometry>
#include <map>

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
    std::vector<Eigen::Vector3d> face_n, vertex_n;
    std::map<std::pair<int, int>, Eigen::Vector3d> edge_n;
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
    ob.vertex_n.assign(m.vertices.size(), Eigen::Vector3d::Zero());
    for (const auto& f : m.faces) {
      ob.tris.emplace_back(P(f[0]), P(f[1]), P(f[2]));
      const Eigen::Vector3d& a = m.vertices[static_cast<std::size_t>(f[0])];
      const Eigen::Vector3d& b = m.vertices[static_cast<std::size_t>(f[1])];
      const Eigen::Vector3d& c = m.vertices[static_cast<std::size_t>(f[2])];
      Eigen::Vector3d n = (b - a).cross(c - a);
      n = n.norm() > 0 ? Eigen::Vector3d(n.normalized()) : Eigen::Vector3d::Zero();
      ob.face_n.push_back(n);
      const Eigen::Vector3d* v[3] = {&a, &b, &c};
      for (int k = 0; k < 3; ++k) {
        const Eigen::Vector3d e1 = *v[(k + 1) % 3] - *v[k], e2 = *v[(k + 2) % 3] - *v[k];
        const double ang = std::atan2(e1.cross(e2).norm(), e1.dot(e2));
        ob.vertex_n[static_cast<std::size_t>(f[static_cast<std::size_t>(k)])] += ang * n;
        const int i0 = f[static_cast<std::size_t>(k)], i1 = f[static_cast<std::size_t>((k + 1) % 3)];
        // emplace with zero first: Eigen's default constructor leaves the vector uninitialized.
        auto it = ob.edge_n.emplace(std::make_pair(std::min(i0, i1), std::max(i0, i1)), Eigen::Vector3d::Zero()).first;
        it->second += n;
      }
    }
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
  const Eigen::Vector3d c(cp.first.x(), cp.first.y(), cp.first.z());
  const auto& face = ob.mesh->faces[f];
  const Eigen::Vector3d& a = ob.mesh->vertices[static_cast<std::size_t>(face[0])];
  const Eigen::Vector3d& b = ob.mesh->vertices[static_cast<std::size_t>(face[1])];
  const Eigen::Vector3d& d = ob.mesh->vertices[static_cast<std::size_t>(face[2])];
  // Barycentric coordinates of c tell whether it is on a vertex, an edge or inside.
  const Eigen::Vector3d n = (b - a).cross(d - a);
  const double area = n.squaredNorm();
  Eigen::Vector3d normal = ob.face_n[f];
  if (area > 0) {
    const double u = (d - b).cross(c - b).dot(n) / area, v = (a - d).cross(c - d).dot(n) / area, w = 1 - u - v;
    const double eps = 1e-7;
    const double bc[3] = {u, v, w};
    int zeros = 0, nz[3], zi[3];
    int nn = 0, nzz = 0;
    for (int k = 0; k < 3; ++k) {
      if (bc[k] < eps) {
        ++zeros;
        zi[nzz++] = k;
      } else {
        nz[nn++] = k;
      }
    }
    if (zeros == 2) {
      normal = ob.vertex_n[static_cast<std::size_t>(face[static_cast<std::size_t>(nz[0])])];
    } else if (zeros == 1) {
      const int i0 = face[static_cast<std::size_t>((zi[0] + 1) % 3)],
                i1 = face[static_cast<std::size_t>((zi[0] + 2) % 3)];
      auto it = ob.edge_n.find({std::min(i0, i1), std::max(i0, i1)});
      if (it != ob.edge_n.end()) normal = it->second;
    }
  }
  return (p - c).dot(normal) < 0;
}

bool CgalIndex::inside_exact(int object, const Eigen::Vector3d& p) const {
  const auto& ob = impl_->objects[static_cast<std::size_t>(object)];
  if (!ob.side) throw Error("inside_exact needs a closed mesh");
  return (*ob.side)(Point(p.x(), p.y(), p.z())) == CGAL::ON_BOUNDED_SIDE;
}

}  // namespace waymark
