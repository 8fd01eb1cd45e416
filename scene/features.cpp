#include "scene/features.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/parallel.h"

namespace waymark {

Eigen::Vector3d FloorFrame::to_world(const Eigen::Vector3d& q) const {
  const Eigen::Vector2d right(facing.y(), -facing.x());
  const Eigen::Vector2d w = origin + q.x() * right + q.z() * facing;
  return {w.x(), q.y() + floor, w.y()};
}

Eigen::Vector3d FloorFrame::to_local(const Eigen::Vector3d& p) const {
  const Eigen::Vector2d right(facing.y(), -facing.x());
  const Eigen::Vector2d d(p.x() - origin.x(), p.z() - origin.y());
  return {d.dot(right), p.y() - floor, d.dot(facing)};
}

namespace {

// 1D squared distance transform along a strided line (Felzenszwalb & Huttenlocher).
void dt_line(double* f, int n, std::ptrdiff_t stride, std::vector<double>& tmp, std::vector<int>& v,
             std::vector<double>& z) {
  tmp.resize(static_cast<std::size_t>(n));
  v.resize(static_cast<std::size_t>(n));
  z.resize(static_cast<std::size_t>(n) + 1);
  int k = -1;
  for (int q = 0; q < n; ++q) {
    const double fq = f[q * stride];
    if (!std::isfinite(fq)) continue;
    if (k < 0) {
      k = 0;
      v[0] = q;
      z[0] = -std::numeric_limits<double>::infinity();
      z[1] = std::numeric_limits<double>::infinity();
      continue;
    }
    auto meet = [&](int p) {
      return ((fq + static_cast<double>(q) * q) - (f[p * stride] + static_cast<double>(p) * p)) / (2.0 * (q - p));
    };
    double s = meet(v[static_cast<std::size_t>(k)]);
    while (s <= z[static_cast<std::size_t>(k)]) {
      --k;
      s = meet(v[static_cast<std::size_t>(k)]);
    }
    ++k;
    v[static_cast<std::size_t>(k)] = q;
    z[static_cast<std::size_t>(k)] = s;
    z[static_cast<std::size_t>(k) + 1] = std::numeric_limits<double>::infinity();
  }
  if (k < 0) return;  // all infinite: unchanged
  k = 0;
  for (int q = 0; q < n; ++q) {
    while (z[static_cast<std::size_t>(k) + 1] < q) ++k;
    const int p = v[static_cast<std::size_t>(k)];
    tmp[static_cast<std::size_t>(q)] = static_cast<double>(q - p) * (q - p) + f[p * stride];
  }
  for (int q = 0; q < n; ++q) f[q * stride] = tmp[static_cast<std::size_t>(q)];
}

}  // namespace

DistanceField distance_field(const OccupancyGrid& grid, int threads) {
  const VoxelGridGeometry& g = grid.geom;
  std::vector<double> d(g.size());
  for (std::size_t i = 0; i < d.size(); ++i) d[i] = grid.cells[i] ? 0.0 : std::numeric_limits<double>::infinity();
  const std::ptrdiff_t sx = 1, sy = g.nx, sz = static_cast<std::ptrdiff_t>(g.nx) * g.ny;
  // Along x (lines indexed by y, z), along y (x, z), along z (x, y): each line is
  // independent, so the chunks are disjoint.
  parallel_chunks(static_cast<std::size_t>(g.ny) * g.nz, threads, [&](std::size_t b, std::size_t e, int) {
    std::vector<double> tmp, z;
    std::vector<int> v;
    for (std::size_t l = b; l < e; ++l) dt_line(d.data() + l * static_cast<std::size_t>(g.nx), g.nx, sx, tmp, v, z);
  });
  parallel_chunks(static_cast<std::size_t>(g.nx) * g.nz, threads, [&](std::size_t b, std::size_t e, int) {
    std::vector<double> tmp, z;
    std::vector<int> v;
    for (std::size_t l = b; l < e; ++l) {
      const std::size_t x = l % static_cast<std::size_t>(g.nx), zz = l / static_cast<std::size_t>(g.nx);
      dt_line(d.data() + x + zz * static_cast<std::size_t>(sz), g.ny, sy, tmp, v, z);
    }
  });
  parallel_chunks(static_cast<std::size_t>(g.nx) * g.ny, threads, [&](std::size_t b, std::size_t e, int) {
    std::vector<double> tmp, z;
    std::vector<int> v;
    for (std::size_t l = b; l < e; ++l) dt_line(d.data() + l, g.nz, sz, tmp, v, z);
  });
  DistanceField df;
  df.geom = g;
  df.dist.resize(d.size());
  for (std::size_t i = 0; i < d.size(); ++i)
    df.dist[i] =
        std::isfinite(d[i]) ? static_cast<float>(std::sqrt(d[i]) * g.voxel) : std::numeric_limits<float>::infinity();
  return df;
}

double DistanceField::outside_at(const Eigen::Vector3d& p) const {
  const Eigen::Vector3d q = (p - geom.origin) / geom.voxel;
  const int n[3] = {geom.nx, geom.ny, geom.nz};
  int idx[3];
  double outside2 = 0;
  for (int k = 0; k < 3; ++k) {
    double c = std::floor(q[k]);
    if (c < 0) {
      outside2 += (q[k] * geom.voxel) * (q[k] * geom.voxel);
      c = 0;
    } else if (c >= n[k]) {
      const double o = (q[k] - n[k]) * geom.voxel;
      outside2 += o * o;
      c = n[k] - 1;
    }
    idx[k] = static_cast<int>(c);
  }
  return static_cast<double>(dist[geom.index(idx[0], idx[1], idx[2])]) + std::sqrt(outside2);
}

Eigen::VectorXd object_grid_feature(const TriangleMesh& object, const DistanceField& df, const FloorFrame& frame,
                                    double pad) {
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
  for (const auto& v : object.vertices) {
    const Eigen::Vector3d l = frame.to_local(v);
    lo = lo.cwiseMin(l);
    hi = hi.cwiseMax(l);
  }
  lo.array() -= pad;
  hi.array() += pad;
  const Eigen::Vector3d cell = (hi - lo) / kObjectGridCells;
  const double step = cell.maxCoeff();
  Eigen::VectorXd out(kObjectGridDim);
  int i = 0;
  for (int z = 0; z < kObjectGridCells; ++z)
    for (int y = 0; y < kObjectGridCells; ++y)
      for (int x = 0; x < kObjectGridCells; ++x) {
        const Eigen::Vector3d c = lo + cell.cwiseProduct(Eigen::Vector3d(x + 0.5, y + 0.5, z + 0.5));
        const double d = df.at(frame.to_world(c));
        out.segment<3>(4 * i) = c;
        out[4 * i + 3] = std::clamp(1.0 - d / step, 0.0, 1.0);
        ++i;
      }
  return out;
}

namespace {
// 33 fixed points in the unit ball: the centre and 32 points on shells at radii 0.5 and 0.9
// (16 each, a spiral), so the occupied fraction changes smoothly as geometry enters the sphere.
const std::vector<Eigen::Vector3d>& ball_points() {
  static const std::vector<Eigen::Vector3d> pts = [] {
    std::vector<Eigen::Vector3d> p{Eigen::Vector3d::Zero()};
    const double golden = M_PI * (3.0 - std::sqrt(5.0));
    for (double r : {0.5, 0.9})
      for (int i = 0; i < 16; ++i) {
        const double y = 1.0 - (i + 0.5) * 2.0 / 16.0, rr = std::sqrt(1.0 - y * y), th = golden * i;
        p.emplace_back(r * rr * std::cos(th), r * y, r * rr * std::sin(th));
      }
    return p;
  }();
  return pts;
}
}  // namespace

Eigen::VectorXd cylinder_sensor(const OccupancyGrid& grid, const FloorFrame& frame) {
  static const int counts[4] = {6, 13, 19, 25};
  static const double radii[4] = {0.5, 1.0, 1.5, 2.0};
  static const double heights[5] = {0.2, 0.6, 1.0, 1.4, 1.8};
  const double sphere = 0.35;
  const VoxelGridGeometry& g = grid.geom;
  auto occupied = [&](const Eigen::Vector3d& p) {
    const Eigen::Vector3d q = (p - g.origin) / g.voxel;
    const int x = static_cast<int>(std::floor(q.x())), y = static_cast<int>(std::floor(q.y())),
              z = static_cast<int>(std::floor(q.z()));
    if (x < 0 || y < 0 || z < 0 || x >= g.nx || y >= g.ny || z >= g.nz) return false;
    return grid.cells[g.index(x, y, z)] != 0;
  };
  Eigen::VectorXd out(kEnvDim);
  int i = 0;
  for (double h : heights)
    for (int ring = 0; ring < 4; ++ring)
      for (int k = 0; k < counts[ring]; ++k) {
        const double a = 2.0 * M_PI * k / counts[ring];
        // Straight ahead is local +z; counter-clockwise seen from above turns towards +x.
        const Eigen::Vector3d centre =
            frame.to_world({radii[ring] * std::sin(a), h, radii[ring] * std::cos(a)});
        int hit = 0;
        for (const auto& bp : ball_points()) hit += occupied(centre + sphere * bp);
        out[i++] = static_cast<double>(hit) / static_cast<double>(ball_points().size());
      }
  return out;
}

DistanceField object_distance_field(const TriangleMesh& object, bool solid, double floor, int threads) {
  const VoxelGridGeometry g = grid_around(bounds(object), kObjectFieldVoxel, kObjectFieldMargin, 0.0, floor);
  return distance_field(voxelize({{&object, solid}}, g, threads), threads);
}

}  // namespace waymark
