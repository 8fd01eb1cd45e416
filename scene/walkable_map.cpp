#include "scene/walkable_map.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/error.h"
#include "core/parallel.h"

namespace waymark {

bool GridGeometry2::contains(const Eigen::Vector2d& p) const {
  return p.x() >= origin.x() && p.y() >= origin.y() && p.x() < origin.x() + cell * width &&
         p.y() < origin.y() + cell * height;
}

Eigen::Vector2i GridGeometry2::cell_of(const Eigen::Vector2d& p) const {
  int c = static_cast<int>(std::floor((p.x() - origin.x()) / cell));
  int r = static_cast<int>(std::floor((p.y() - origin.y()) / cell));
  return {std::clamp(c, 0, width - 1), std::clamp(r, 0, height - 1)};
}

std::size_t WalkableMap::blocked_count() const {
  return static_cast<std::size_t>(std::count(blocked.begin(), blocked.end(), 1));
}

namespace {

// Clips a polygon (3D points) to lo <= y <= hi (Sutherland–Hodgman, two planes).
void clip_to_band(std::vector<Eigen::Vector3d>& poly, double lo, double hi) {
  auto clip = [&poly](double level, bool keep_above) {
    std::vector<Eigen::Vector3d> out;
    const std::size_t n = poly.size();
    for (std::size_t i = 0; i < n; ++i) {
      const Eigen::Vector3d& a = poly[i];
      const Eigen::Vector3d& b = poly[(i + 1) % n];
      const bool ain = keep_above ? a.y() >= level : a.y() <= level;
      const bool bin = keep_above ? b.y() >= level : b.y() <= level;
      if (ain) out.push_back(a);
      if (ain != bin) {
        double t = (level - a.y()) / (b.y() - a.y());
        Eigen::Vector3d p = a + t * (b - a);
        p.y() = level;
        out.push_back(p);
      }
    }
    poly.swap(out);
  };
  clip(lo, true);
  if (!poly.empty()) clip(hi, false);
}

// Separating-axis test of a convex polygon (possibly degenerate: a segment or a point)
// projected to (x, z) against the closed cell box [bmin, bmax].
bool polygon_overlaps_cell(const std::vector<Eigen::Vector2d>& poly, const Eigen::Vector2d& bmin,
                           const Eigen::Vector2d& bmax) {
  const std::size_t n = poly.size();
  for (std::size_t i = 0; i < n; ++i) {
    Eigen::Vector2d e = poly[(i + 1) % n] - poly[i];
    if (e.x() == 0 && e.y() == 0) continue;
    Eigen::Vector2d axis(-e.y(), e.x());
    double pmin = std::numeric_limits<double>::infinity(), pmax = -pmin;
    for (const auto& p : poly) {
      double d = axis.dot(p);
      pmin = std::min(pmin, d);
      pmax = std::max(pmax, d);
    }
    double c0 = axis.x() * (axis.x() > 0 ? bmin.x() : bmax.x()) + axis.y() * (axis.y() > 0 ? bmin.y() : bmax.y());
    double c1 = axis.x() * (axis.x() > 0 ? bmax.x() : bmin.x()) + axis.y() * (axis.y() > 0 ? bmax.y() : bmin.y());
    if (c1 < pmin || c0 > pmax) return false;
  }
  return true;
}

// 1D squared distance transform of f (Felzenszwalb & Huttenlocher 2012) into d.
void dt1d(const double* f, int n, double* d, int* v, double* z) {
  int k = 0;
  int first = -1;
  for (int q = 0; q < n; ++q)
    if (std::isfinite(f[q])) {
      first = q;
      break;
    }
  if (first < 0) {
    for (int q = 0; q < n; ++q) d[q] = std::numeric_limits<double>::infinity();
    return;
  }
  v[0] = first;
  z[0] = -std::numeric_limits<double>::infinity();
  z[1] = std::numeric_limits<double>::infinity();
  // Only finite samples are parabolas; z[0] = -inf stops the pop loop at k = 0.
  for (int q = first + 1; q < n; ++q) {
    if (!std::isfinite(f[q])) continue;
    auto meet = [&](int p) {
      return ((f[q] + static_cast<double>(q) * q) - (f[p] + static_cast<double>(p) * p)) / (2.0 * (q - p));
    };
    double s = meet(v[k]);
    while (s <= z[k]) {
      --k;
      s = meet(v[k]);
    }
    ++k;
    v[k] = q;
    z[k] = s;
    z[k + 1] = std::numeric_limits<double>::infinity();
  }
  k = 0;
  for (int q = 0; q < n; ++q) {
    while (z[k + 1] < q) ++k;
    const double dq = q - v[k];
    d[q] = dq * dq + f[v[k]];
  }
}

}  // namespace

WalkableMap build_walkable_map(const std::vector<VoxelizeInput>& meshes, const OccupancyGrid& occupancy, double floor,
                               const WalkableOptions& options) {
  if (!(options.min_height < options.max_height)) throw Error("walkable map: min_height must be below max_height");
  const VoxelGridGeometry& g3 = occupancy.geom;
  WalkableMap map;
  map.geom.origin = Eigen::Vector2d(g3.origin.x(), g3.origin.z());
  map.geom.cell = g3.voxel;
  map.geom.width = g3.nx;
  map.geom.height = g3.nz;
  map.blocked.assign(map.geom.size(), 0);
  const double lo = floor + options.min_height, hi = floor + options.max_height;
  const double h = map.geom.cell;

  struct Tri {
    Eigen::Vector3d v[3];
    double zlo, zhi;
  };
  std::vector<Tri> tris;
  for (const auto& m : meshes)
    for (const auto& f : m.mesh->faces) {
      Tri t;
      for (int k = 0; k < 3; ++k) t.v[k] = m.mesh->vertices[static_cast<std::size_t>(f[static_cast<std::size_t>(k)])];
      double ylo = std::min({t.v[0].y(), t.v[1].y(), t.v[2].y()});
      double yhi = std::max({t.v[0].y(), t.v[1].y(), t.v[2].y()});
      if (yhi < lo || ylo > hi) continue;
      t.zlo = std::min({t.v[0].z(), t.v[1].z(), t.v[2].z()});
      t.zhi = std::max({t.v[0].z(), t.v[1].z(), t.v[2].z()});
      tris.push_back(t);
    }

  // Voxel rows (y) whose centres lie in the band, for the interior test.
  const int vy0 = std::max(0, static_cast<int>(std::ceil((lo - g3.origin.y()) / h - 0.5)));
  const int vy1 = std::min(g3.ny - 1, static_cast<int>(std::floor((hi - g3.origin.y()) / h - 0.5)));

  parallel_chunks(static_cast<std::size_t>(map.geom.height), options.threads, [&](std::size_t rb, std::size_t re, int) {
    const int r0 = static_cast<int>(rb), r1 = static_cast<int>(re);
    if (r0 >= r1) return;
    const double row_lo = map.geom.origin.y() + r0 * h, row_hi = map.geom.origin.y() + r1 * h;
    std::vector<Eigen::Vector3d> poly;
    std::vector<Eigen::Vector2d> p2;
    for (const Tri& t : tris) {
      if (t.zhi < row_lo || t.zlo > row_hi) continue;
      poly.assign(t.v, t.v + 3);
      clip_to_band(poly, lo, hi);
      if (poly.empty()) continue;
      p2.clear();
      double x0 = std::numeric_limits<double>::infinity(), x1 = -x0, z0 = x0, z1 = -x0;
      for (const auto& p : poly) {
        p2.emplace_back(p.x(), p.z());
        x0 = std::min(x0, p.x());
        x1 = std::max(x1, p.x());
        z0 = std::min(z0, p.z());
        z1 = std::max(z1, p.z());
      }
      auto lo_index = [h](double t0, double org) {
        double a = (t0 - org) / h, fa = std::floor(a);
        return static_cast<int>(fa) - (a == fa ? 1 : 0);
      };
      int c0 = std::max(0, lo_index(x0, map.geom.origin.x()));
      int c1 = std::min(map.geom.width - 1, static_cast<int>(std::floor((x1 - map.geom.origin.x()) / h)));
      int rr0 = std::max(r0, lo_index(z0, map.geom.origin.y()));
      int rr1 = std::min(r1 - 1, static_cast<int>(std::floor((z1 - map.geom.origin.y()) / h)));
      for (int r = rr0; r <= rr1; ++r)
        for (int c = c0; c <= c1; ++c) {
          std::uint8_t& b = map.blocked[map.geom.index(c, r)];
          if (b) continue;
          Eigen::Vector2d bmin = map.geom.origin + h * Eigen::Vector2d(c, r);
          if (polygon_overlaps_cell(p2, bmin, bmin + Eigen::Vector2d(h, h))) b = 1;
        }
    }
    // Interiors of solid objects in the band.
    for (int r = r0; r < r1; ++r)
      for (int c = 0; c < map.geom.width; ++c) {
        std::uint8_t& b = map.blocked[map.geom.index(c, r)];
        if (b) continue;
        for (int y = vy0; y <= vy1; ++y)
          if (occupancy.at(c, y, r) == Voxel::Inside) {
            b = 1;
            break;
          }
      }
  });
  return map;
}

std::vector<double> squared_distance_transform(const std::vector<std::uint8_t>& seed, int width, int height,
                                               int threads) {
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<double> d(seed.size());
  // Pass 1: along each column (rows vary).
  parallel_chunks(static_cast<std::size_t>(width), threads, [&](std::size_t b, std::size_t e, int) {
    std::vector<double> f(static_cast<std::size_t>(height)), out(static_cast<std::size_t>(height)),
        z(static_cast<std::size_t>(height) + 1);
    std::vector<int> v(static_cast<std::size_t>(height));
    for (std::size_t c = b; c < e; ++c) {
      for (int r = 0; r < height; ++r)
        f[static_cast<std::size_t>(r)] = seed[static_cast<std::size_t>(r) * width + c] ? 0.0 : inf;
      dt1d(f.data(), height, out.data(), v.data(), z.data());
      for (int r = 0; r < height; ++r) d[static_cast<std::size_t>(r) * width + c] = out[static_cast<std::size_t>(r)];
    }
  });
  // Pass 2: along each row.
  parallel_chunks(static_cast<std::size_t>(height), threads, [&](std::size_t b, std::size_t e, int) {
    std::vector<double> out(static_cast<std::size_t>(width)), z(static_cast<std::size_t>(width) + 1);
    std::vector<int> v(static_cast<std::size_t>(width));
    for (std::size_t r = b; r < e; ++r) {
      double* row = d.data() + r * static_cast<std::size_t>(width);
      dt1d(row, width, out.data(), v.data(), z.data());
      std::copy(out.begin(), out.end(), row);
    }
  });
  return d;
}

InflatedMap inflate(const WalkableMap& map, double radius, int threads) {
  if (!(radius >= 0) || !std::isfinite(radius)) throw Error("body radius must be a non-negative number of metres");
  InflatedMap out;
  out.radius = radius;
  out.map.geom = map.geom;
  std::vector<double> d2 = squared_distance_transform(map.blocked, map.geom.width, map.geom.height, threads);
  out.map.blocked.resize(d2.size());
  out.clearance.resize(d2.size());
  const double h = map.geom.cell;
  // A small tolerance so a radius that is an exact multiple of the cell size includes the
  // cells at exactly that distance regardless of rounding in radius / cell.
  const double r_cells2 = (radius / h) * (radius / h) * (1 + 1e-12) + 1e-12;
  for (std::size_t i = 0; i < d2.size(); ++i) {
    out.map.blocked[i] = d2[i] <= r_cells2 ? 1 : 0;
    out.clearance[i] =
        std::isfinite(d2[i]) ? static_cast<float>(std::sqrt(d2[i]) * h) : std::numeric_limits<float>::infinity();
  }
  return out;
}

}  // namespace waymark
