#pragma once
// Occupancy voxelization. Surface voxels are conservative: a voxel is Surface when any
// triangle touches its closed box. For solid meshes (closed, consistently oriented, see
// MeshChecks) the voxels whose centre lies inside are Inside, by exact parity along +y
// columns. Results are bit-identical for any thread count: each thread owns a z-slab.
#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "scene/mesh.h"

namespace waymark {

struct Scene;

struct VoxelGridGeometry {
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();  // min corner, metres
  double voxel = 0.05;                               // edge length, metres
  int nx = 0, ny = 0, nz = 0;

  std::size_t size() const { return static_cast<std::size_t>(nx) * ny * nz; }
  // x fastest, then y, then z (a z-slab is contiguous).
  std::size_t index(int x, int y, int z) const {
    return static_cast<std::size_t>(x) +
           static_cast<std::size_t>(nx) * (static_cast<std::size_t>(y) + static_cast<std::size_t>(ny) * z);
  }
  Eigen::Vector3d centre(int x, int y, int z) const {
    return origin + voxel * Eigen::Vector3d(x + 0.5, y + 0.5, z + 0.5);
  }
};

enum class Voxel : std::uint8_t { Outside = 0, Surface = 1, Inside = 2 };

struct OccupancyGrid {
  VoxelGridGeometry geom;
  std::vector<std::uint8_t> cells;  // Voxel values

  Voxel at(int x, int y, int z) const { return static_cast<Voxel>(cells[geom.index(x, y, z)]); }
  std::size_t count(Voxel v) const;
};

struct VoxelizeInput {
  const TriangleMesh* mesh = nullptr;  // world frame
  bool solid = false;                  // fill the interior
};

OccupancyGrid voxelize(const std::vector<VoxelizeInput>& meshes, const VoxelGridGeometry& geom, int threads = 0);

// A grid around one box: `margin_xz` metres added on each side in x and z, from the floor
// up to `headroom` above the box's top (at least `top`). Used for the target object's
// distance field (features) and dataset building.
VoxelGridGeometry grid_around(const Aabb3& box, double voxel, double margin_xz, double top = 0.0,
                              double floor = 0.0, double headroom = 0.1);

// The grid over the scene's planning bounds (x, z) from the floor up to the top of the
// scene (at least 2 m), at `voxel` metres.
VoxelGridGeometry scene_grid_geometry(const Scene& scene, double voxel);
// Voxelizes every object of the scene; objects whose checks say solid get interiors.
OccupancyGrid voxelize_scene(const Scene& scene, double voxel, int threads = 0);

// The exact triangle / axis-aligned box overlap test used by the voxelizer (closed boxes:
// touching counts). Exposed for tests.
bool triangle_overlaps_box(const Eigen::Vector3d& v0, const Eigen::Vector3d& v1, const Eigen::Vector3d& v2,
                           const Eigen::Vector3d& box_min, const Eigen::Vector3d& box_max);

}  // namespace waymark
