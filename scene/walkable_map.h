#pragma once
// The 2D walkable map on the floor plane (x–z), on the same lattice as the 3D occupancy
// grid's x and z. A cell is blocked when any geometry lies between `min_height` and
// `max_height` above the floor (conservative: the clipped triangle touches the cell), or
// when a solid object's interior fills the cell's column in that height band.
// `inflate` grows blocked cells by the body radius with an exact Euclidean distance
// transform (Felzenszwalb & Huttenlocher). Both are bit-identical for any thread count.
#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "scene/voxelize.h"

namespace waymark {

struct GridGeometry2 {
  Eigen::Vector2d origin = Eigen::Vector2d::Zero();  // (x, z) of the min corner
  double cell = 0.05;
  int width = 0, height = 0;  // columns along x, rows along z

  std::size_t size() const { return static_cast<std::size_t>(width) * height; }
  std::size_t index(int col, int row) const { return static_cast<std::size_t>(row) * width + col; }
  Eigen::Vector2d centre(int col, int row) const { return origin + cell * Eigen::Vector2d(col + 0.5, row + 0.5); }
  bool contains(const Eigen::Vector2d& p) const;
  // Cell holding the floor point p (x, z); p must be inside.
  Eigen::Vector2i cell_of(const Eigen::Vector2d& p) const;
};

struct WalkableMap {
  GridGeometry2 geom;
  std::vector<std::uint8_t> blocked;  // 1 = blocked
  bool is_blocked(int col, int row) const { return blocked[geom.index(col, row)] != 0; }
  std::size_t blocked_count() const;
};

struct InflatedMap {
  WalkableMap map;               // blocked = within `radius` of a blocked cell of the source
  std::vector<float> clearance;  // metres from each cell centre to the nearest blocked centre
  double radius = 0.25;
};

struct WalkableOptions {
  double min_height = 0.2;  // above the floor
  double max_height = 1.9;
  int threads = 0;
};

WalkableMap build_walkable_map(const std::vector<VoxelizeInput>& meshes, const OccupancyGrid& occupancy, double floor,
                               const WalkableOptions& options = {});

InflatedMap inflate(const WalkableMap& map, double radius, int threads = 0);

// Exact squared Euclidean distance (in cells²) from each cell to the nearest cell with
// seed != 0; +inf where there is none.
std::vector<double> squared_distance_transform(const std::vector<std::uint8_t>& seed, int width, int height,
                                               int threads = 0);

}  // namespace waymark
