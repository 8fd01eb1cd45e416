#pragma once
// TetGen, kept in one translation unit.
#include <Eigen/Core>
#include <array>
#include <vector>

namespace waymark {

struct TetMesh {
  std::vector<Eigen::Vector3d> points;
  std::vector<std::array<int, 4>> tets;  // indices into points
};

// Tetrahedralizes the closed triangle surface (outward faces) with TetGen ("pQ"). Throws
// Error when TetGen fails.
TetMesh tetrahedralize_surface(const std::vector<Eigen::Vector3d>& vertices,
                               const std::vector<std::array<int, 3>>& faces);

}  // namespace waymark
