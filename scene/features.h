#pragma once
// Geometry features fed to the networks (`representation.md`), from the scene module's
// grids. The reference frame of a feature is a floor frame given by its origin (x, z) and
// unit facing (fx, fz): +z along the facing, +y up, +x = up × facing.
#include <Eigen/Core>
#include <vector>

#include "scene/voxelize.h"

namespace waymark {

struct FloorFrame {
  Eigen::Vector2d origin = Eigen::Vector2d::Zero();
  Eigen::Vector2d facing = Eigen::Vector2d(0, 1);
  double floor = 0.0;  // world height of the frame's y = 0 (the scene's floor)
  Eigen::Vector3d to_world(const Eigen::Vector3d& local) const;
  Eigen::Vector3d to_local(const Eigen::Vector3d& world) const;
};

// Euclidean distance (m) from each voxel centre to the nearest occupied (Surface or Inside)
// voxel centre: 0 on occupied voxels. Exact separable transform along x, y, z.
struct DistanceField {
  VoxelGridGeometry geom;
  std::vector<float> dist;
  // At a world point: the voxel's value, plus the distance to the grid when outside it.
  double at(const Eigen::Vector3d& p) const {
    const Eigen::Vector3d q = (p - geom.origin) / geom.voxel;
    if (q.x() >= 0 && q.y() >= 0 && q.z() >= 0 && q.x() < geom.nx && q.y() < geom.ny && q.z() < geom.nz)
      return dist[geom.index(static_cast<int>(q.x()), static_cast<int>(q.y()), static_cast<int>(q.z()))];
    return outside_at(p);
  }
  // The same for points outside the grid (the nearest voxel's value plus the gap).
  double outside_at(const Eigen::Vector3d& p) const;
};
DistanceField distance_field(const OccupancyGrid& grid, int threads = 0);

// The target object's distance field behind I and the contact labels: 2 cm voxels (a
// tenth of the smallest I cell over a chair seat) around the object's box with 0.3 m on
// each side (I's 0.1 m padding plus the 0.22 m pelvis contact reach). Dataset building and
// generation both call this, so training and inference features agree by construction.
constexpr double kObjectFieldVoxel = 0.02, kObjectFieldMargin = 0.3;
DistanceField object_distance_field(const TriangleMesh& object, bool solid, double floor = 0.0, int threads = 0);

constexpr int kObjectGridCells = 8;
constexpr int kObjectGridDim = 8 * 8 * 8 * 4;  // 2048
constexpr int kEnvDim = 315;                   // 5 layers × (6 + 13 + 19 + 25)

// Object grid I: an 8×8×8 grid over the object's box as seen from `frame` (the box of the
// object's vertices in that frame, padded by `pad`); per cell its centre in the frame (3)
// and a soft occupancy clamp(1 − d / step, 0, 1), d the distance to the object, step the
// largest cell edge (1 inside).
Eigen::VectorXd object_grid_feature(const TriangleMesh& object, const DistanceField& df, const FloorFrame& frame,
                                    double pad = 0.1);

// Cylinder sensor env: around `frame`, rings of 6, 13, 19, 25 spheres at radii 0.5, 1, 1.5,
// 2 m (the first sphere of each ring straight ahead, then counter-clockwise seen from above),
// 5 layers at heights 0.2, 0.6, 1.0, 1.4, 1.8 m above the frame's floor; each value is the occupied
// fraction of 33 fixed sample points in a sphere of radius 0.35 m.
Eigen::VectorXd cylinder_sensor(const OccupancyGrid& grid, const FloorFrame& frame);

}  // namespace waymark
