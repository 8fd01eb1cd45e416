#include "scene/voxelize.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "core/error.h"
#include "core/parallel.h"
#include "scene/scene.h"

namespace waymark {

std::size_t OccupancyGrid::count(Voxel v) const {
  return static_cast<std::size_t>(std::count(cells.begin(), cells.end(), static_cast<std::uint8_t>(v)));
}

namespace {

// Precomputed triangle/box overlap for boxes of one size (Schwarz & Seidel 2010, "Fast
// parallel surface and solid voxelization on GPUs"): the plane test and the three 2D
// edge-function tests of the coordinate projections are together equivalent to the full
// separating-axis test, and each costs a dot product per voxel.
struct TriBoxSetup {
  Eigen::Vector3d n;
  double d1 = 0, d2 = 0;
  double exy[3][3], eyz[3][3], ezx[3][3];  // (nx, ny, d) per edge in each projection

  TriBoxSetup(const Eigen::Vector3d* v, const Eigen::Vector3d& delta) {
    Eigen::Vector3d e[3] = {v[1] - v[0], v[2] - v[1], v[0] - v[2]};
    n = e[0].cross(v[2] - v[0]);
    Eigen::Vector3d c(n.x() > 0 ? delta.x() : 0, n.y() > 0 ? delta.y() : 0, n.z() > 0 ? delta.z() : 0);
    d1 = n.dot(c - v[0]);
    d2 = n.dot((delta - c) - v[0]);
    const double sz = n.z() >= 0 ? 1 : -1, sx = n.x() >= 0 ? 1 : -1, sy = n.y() >= 0 ? 1 : -1;
    for (int i = 0; i < 3; ++i) {
      // xy projection, coordinates (x, y)
      double ax = -e[i].y() * sz, ay = e[i].x() * sz;
      exy[i][0] = ax;
      exy[i][1] = ay;
      exy[i][2] = -(ax * v[i].x() + ay * v[i].y()) + std::max(0.0, delta.x() * ax) + std::max(0.0, delta.y() * ay);
      // yz projection, coordinates (y, z)
      double by = -e[i].z() * sx, bz = e[i].y() * sx;
      eyz[i][0] = by;
      eyz[i][1] = bz;
      eyz[i][2] = -(by * v[i].y() + bz * v[i].z()) + std::max(0.0, delta.y() * by) + std::max(0.0, delta.z() * bz);
      // zx projection, coordinates (z, x)
      double cz = -e[i].x() * sy, cx = e[i].z() * sy;
      ezx[i][0] = cz;
      ezx[i][1] = cx;
      ezx[i][2] = -(cz * v[i].z() + cx * v[i].x()) + std::max(0.0, delta.z() * cz) + std::max(0.0, delta.x() * cx);
    }
  }

  // p: the box's min corner. Callers have already checked the bounding boxes overlap.
  bool overlaps(const Eigen::Vector3d& p) const {
    const double np = n.dot(p);
    if ((np + d1) * (np + d2) > 0) return false;
    for (int i = 0; i < 3; ++i) {
      if (exy[i][0] * p.x() + exy[i][1] * p.y() + exy[i][2] < 0) return false;
      if (eyz[i][0] * p.y() + eyz[i][1] * p.z() + eyz[i][2] < 0) return false;
      if (ezx[i][0] * p.z() + ezx[i][1] * p.x() + ezx[i][2] < 0) return false;
    }
    return true;
  }
};

struct TriRef {
  Eigen::Vector3d v[3];
  Eigen::Vector3d lo, hi;
  int obj;
};

// Edge function of the projected (x, z) edge a->b at p, computed in one canonical
// direction so two triangles sharing an edge get exactly opposite values.
double edge_fn(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& p, bool* flipped) {
  bool swap = (b.x() < a.x()) || (b.x() == a.x() && b.y() < a.y());
  const Eigen::Vector2d& s = swap ? b : a;
  const Eigen::Vector2d& t = swap ? a : b;
  double e = (t.x() - s.x()) * (p.y() - s.y()) - (t.y() - s.y()) * (p.x() - s.x());
  *flipped = swap;
  return swap ? -e : e;
}

// Top-left style tie rule: a point exactly on an edge belongs to the triangle for which the
// edge runs in a fixed half of directions. Consistent for the two triangles sharing it.
bool owns_edge(const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  Eigen::Vector2d d = b - a;
  return d.y() < 0 || (d.y() == 0 && d.x() > 0);
}

}  // namespace

bool triangle_overlaps_box(const Eigen::Vector3d& v0, const Eigen::Vector3d& v1, const Eigen::Vector3d& v2,
                           const Eigen::Vector3d& box_min, const Eigen::Vector3d& box_max) {
  Eigen::Vector3d lo = v0.cwiseMin(v1).cwiseMin(v2), hi = v0.cwiseMax(v1).cwiseMax(v2);
  if ((hi.array() < box_min.array()).any() || (lo.array() > box_max.array()).any()) return false;
  Eigen::Vector3d v[3] = {v0, v1, v2};
  TriBoxSetup s(v, box_max - box_min);
  return s.overlaps(box_min);
}

OccupancyGrid voxelize(const std::vector<VoxelizeInput>& meshes, const VoxelGridGeometry& geom, int threads) {
  if (!(geom.voxel > 0) || geom.nx <= 0 || geom.ny <= 0 || geom.nz <= 0)
    throw Error("voxelize: empty grid (voxel size must be positive and the bounds non-empty)");
  OccupancyGrid grid;
  grid.geom = geom;
  grid.cells.assign(geom.size(), 0);

  std::vector<TriRef> tris;
  std::size_t total = 0;
  for (const auto& m : meshes) total += m.mesh->faces.size();
  tris.reserve(total);
  for (std::size_t oi = 0; oi < meshes.size(); ++oi) {
    const TriangleMesh& mesh = *meshes[oi].mesh;
    for (const auto& f : mesh.faces) {
      TriRef t;
      for (int k = 0; k < 3; ++k) t.v[k] = mesh.vertices[static_cast<std::size_t>(f[static_cast<std::size_t>(k)])];
      t.lo = t.v[0].cwiseMin(t.v[1]).cwiseMin(t.v[2]);
      t.hi = t.v[0].cwiseMax(t.v[1]).cwiseMax(t.v[2]);
      t.obj = static_cast<int>(oi);
      tris.push_back(t);
    }
  }

  const double h = geom.voxel;
  const Eigen::Vector3d delta = Eigen::Vector3d::Constant(h);
  const Eigen::Vector3d gmax = geom.origin + h * Eigen::Vector3d(geom.nx, geom.ny, geom.nz);

  parallel_chunks(static_cast<std::size_t>(geom.nz), threads, [&](std::size_t zb, std::size_t ze, int) {
    const int z0 = static_cast<int>(zb), z1 = static_cast<int>(ze);  // this thread's slab [z0, z1)
    if (z0 >= z1) return;
    const double slab_lo = geom.origin.z() + z0 * h, slab_hi = geom.origin.z() + z1 * h;

    // 1. Conservative surface voxels.
    for (const TriRef& t : tris) {
      if (t.hi.z() < slab_lo || t.lo.z() > slab_hi) continue;
      if ((t.hi.array() < geom.origin.array()).any() || (t.lo.array() > gmax.array()).any()) continue;
      Eigen::Vector3d a = (t.lo - geom.origin) / h, b = (t.hi - geom.origin) / h;
      // Voxel index ranges of the triangle's box. Voxels are closed boxes: a triangle whose
      // lower bound lies exactly on a voxel boundary also touches the voxel below.
      int lo_i[3], hi_i[3];
      for (int k = 0; k < 3; ++k) {
        double fa = std::floor(a[k]);
        lo_i[k] = static_cast<int>(fa) - (a[k] == fa ? 1 : 0);
        hi_i[k] = static_cast<int>(std::floor(b[k]));
      }
      const int n3[3] = {geom.nx, geom.ny, geom.nz};
      if (lo_i[0] == hi_i[0] && lo_i[1] == hi_i[1] && lo_i[2] == hi_i[2]) {
        // The whole triangle lies in one voxel.
        bool in = true;
        for (int k = 0; k < 3; ++k) in = in && lo_i[k] >= 0 && lo_i[k] < n3[k];
        if (in && lo_i[2] >= z0 && lo_i[2] < z1)
          grid.cells[geom.index(lo_i[0], lo_i[1], lo_i[2])] = static_cast<std::uint8_t>(Voxel::Surface);
        continue;
      }
      const int ix0 = std::max(lo_i[0], 0), ix1 = std::min(hi_i[0], geom.nx - 1);
      const int iy0 = std::max(lo_i[1], 0), iy1 = std::min(hi_i[1], geom.ny - 1);
      const int iz0 = std::max(lo_i[2], z0), iz1 = std::min(hi_i[2], z1 - 1);
      if (ix0 > ix1 || iy0 > iy1 || iz0 > iz1) continue;
      TriBoxSetup s(t.v, delta);
      for (int z = iz0; z <= iz1; ++z)
        for (int y = iy0; y <= iy1; ++y)
          for (int x = ix0; x <= ix1; ++x) {
            std::size_t idx = geom.index(x, y, z);
            if (grid.cells[idx]) continue;
            Eigen::Vector3d p = geom.origin + h * Eigen::Vector3d(x, y, z);
            if (s.overlaps(p)) grid.cells[idx] = static_cast<std::uint8_t>(Voxel::Surface);
          }
    }

    // 2. Interiors of solid meshes: parity of crossings along +y at each column centre.
    for (std::size_t oi = 0; oi < meshes.size(); ++oi) {
      if (!meshes[oi].solid) continue;
      const TriangleMesh& mesh = *meshes[oi].mesh;
      std::vector<std::pair<std::size_t, double>> hits;  // (column, y)
      for (const auto& f : mesh.faces) {
        Eigen::Vector3d v[3];
        for (int k = 0; k < 3; ++k) v[k] = mesh.vertices[static_cast<std::size_t>(f[static_cast<std::size_t>(k)])];
        Eigen::Vector2d p[3] = {{v[0].x(), v[0].z()}, {v[1].x(), v[1].z()}, {v[2].x(), v[2].z()}};
        double area2 = (p[1] - p[0]).x() * (p[2] - p[0]).y() - (p[1] - p[0]).y() * (p[2] - p[0]).x();
        if (area2 == 0) continue;  // vertical triangle: no column crosses it
        if (area2 < 0) {
          std::swap(p[1], p[2]);
          std::swap(v[1], v[2]);
        }
        double lx = std::min({p[0].x(), p[1].x(), p[2].x()}), hx = std::max({p[0].x(), p[1].x(), p[2].x()});
        double lz = std::min({p[0].y(), p[1].y(), p[2].y()}), hz = std::max({p[0].y(), p[1].y(), p[2].y()});
        int cx0 = static_cast<int>(std::ceil((lx - geom.origin.x()) / h - 0.5));
        int cx1 = static_cast<int>(std::floor((hx - geom.origin.x()) / h - 0.5));
        int cz0 = static_cast<int>(std::ceil((lz - geom.origin.z()) / h - 0.5));
        int cz1 = static_cast<int>(std::floor((hz - geom.origin.z()) / h - 0.5));
        cx0 = std::max(cx0, 0);
        cx1 = std::min(cx1, geom.nx - 1);
        cz0 = std::max(cz0, z0);
        cz1 = std::min(cz1, z1 - 1);
        if (cx0 > cx1 || cz0 > cz1) continue;
        Eigen::Vector3d nrm = (v[1] - v[0]).cross(v[2] - v[0]);
        for (int cz = cz0; cz <= cz1; ++cz)
          for (int cx = cx0; cx <= cx1; ++cx) {
            Eigen::Vector2d q(geom.origin.x() + (cx + 0.5) * h, geom.origin.z() + (cz + 0.5) * h);
            bool inside = true;
            for (int k = 0; k < 3 && inside; ++k) {
              const Eigen::Vector2d& a = p[k];
              const Eigen::Vector2d& b = p[(k + 1) % 3];
              bool flipped = false;
              // With (x, z) as the 2D axes a positive edge function means "left of a->b";
              // area2 > 0 makes the interior the left side.
              double e = edge_fn(a, b, q, &flipped);
              if (e < 0 || (e == 0 && !owns_edge(a, b))) inside = false;
            }
            if (!inside) continue;
            // y on the triangle's plane at (q.x, q.z).
            double y = v[0].y() - (nrm.x() * (q.x() - v[0].x()) + nrm.z() * (q.y() - v[0].z())) / nrm.y();
            hits.emplace_back(static_cast<std::size_t>(cx) + static_cast<std::size_t>(geom.nx) * cz, y);
          }
      }
      std::sort(hits.begin(), hits.end());
      for (std::size_t i = 0; i < hits.size();) {
        std::size_t j = i;
        while (j < hits.size() && hits[j].first == hits[i].first) ++j;
        const int cx = static_cast<int>(hits[i].first % static_cast<std::size_t>(geom.nx));
        const int cz = static_cast<int>(hits[i].first / static_cast<std::size_t>(geom.nx));
        for (std::size_t k = i; k + 1 < j; k += 2) {
          double ya = hits[k].second, yb = hits[k + 1].second;
          int y0 = std::max(0, static_cast<int>(std::ceil((ya - geom.origin.y()) / h - 0.5)));
          int y1 = std::min(geom.ny - 1, static_cast<int>(std::floor((yb - geom.origin.y()) / h - 0.5)));
          for (int y = y0; y <= y1; ++y) {
            std::uint8_t& c = grid.cells[geom.index(cx, y, cz)];
            if (c == 0) c = static_cast<std::uint8_t>(Voxel::Inside);
          }
        }
        i = j;
      }
    }
  });
  return grid;
}

VoxelGridGeometry grid_around(const Aabb3& box, double voxel, double margin_xz, double top, double floor,
                              double headroom) {
  VoxelGridGeometry g;
  g.voxel = voxel;
  g.origin = Eigen::Vector3d(box.min.x() - margin_xz, floor, box.min.z() - margin_xz);
  g.nx = static_cast<int>(std::ceil((box.max.x() - box.min.x() + 2 * margin_xz) / voxel));
  g.nz = static_cast<int>(std::ceil((box.max.z() - box.min.z() + 2 * margin_xz) / voxel));
  g.ny = static_cast<int>(std::ceil(std::max(top, box.max.y() + headroom - floor) / voxel));
  return g;
}

VoxelGridGeometry scene_grid_geometry(const Scene& scene, double voxel) {
  if (!(voxel > 0) || !std::isfinite(voxel)) throw Error("voxel size must be a positive number of metres");
  Bounds2 b = scene.planning_bounds();
  Aabb3 box = scene.box();
  double top = std::max(scene.file.floor + 2.0, box.valid() ? box.max.y() : 0.0);
  VoxelGridGeometry g;
  g.voxel = voxel;
  g.origin = Eigen::Vector3d(b.min.x(), scene.file.floor, b.min.y());
  // Sizes in double first: a mesh in the wrong units (millimetres read as metres) or with
  // absurd coordinates must end in a clear error, not an integer overflow or gigabytes.
  const double fx = std::ceil((b.max.x() - b.min.x()) / voxel - 1e-9);
  const double fz = std::ceil((b.max.y() - b.min.y()) / voxel - 1e-9);
  const double fy = std::ceil((top - scene.file.floor) / voxel - 1e-9);
  constexpr double kMaxAxis = 16384, kMaxCells = 1.5e8;  // ~2 GB of grids and distance fields
  if (!(fx <= kMaxAxis && fy <= kMaxAxis && fz <= kMaxAxis && fx * fy * fz <= kMaxCells)) {
    std::string biggest;
    double size = 0;
    for (const auto& o : scene.objects) {
      const double e = (o.box.max - o.box.min).maxCoeff();
      if (e > size) {
        size = e;
        biggest = "\"" + o.spec.name + "\" (" + o.spec.mesh.filename().string() + ")";
      }
    }
    char buf[256];
    std::snprintf(buf, sizeof buf,
                  "the scene spans %.3g x %.3g x %.3g m, too large for a %.3g m voxel grid (at most %.0f voxels a "
                  "side, %.0f million in all); the largest object is %s, %.3g m across",
                  b.max.x() - b.min.x(), top - scene.file.floor, b.max.y() - b.min.y(), voxel, kMaxAxis,
                  kMaxCells / 1e6, biggest.c_str(), size);
    throw Error(scene.file.path.string() + ": " + buf +
                ": check the scene's \"units\" and the objects' scale, or give \"bounds\" or a larger --voxel");
  }
  g.nx = static_cast<int>(fx);
  g.nz = static_cast<int>(fz);
  g.ny = static_cast<int>(fy);
  return g;
}

OccupancyGrid voxelize_scene(const Scene& scene, double voxel, int threads) {
  std::vector<VoxelizeInput> in;
  for (const auto& o : scene.objects) in.push_back({&o.world, o.checks.solid()});
  return voxelize(in, scene_grid_geometry(scene, voxel), threads);
}

}  // namespace waymark
