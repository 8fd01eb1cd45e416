#pragma once
// Line-of-sight string pulling on a grid. Points are in continuous cell coordinates (cell
// (x, y) spans [x, x+1) × [y, y+1); its centre is (x + 0.5, y + 0.5)). A segment has line
// of sight when every cell it passes through — including both cells beside a corner it
// crosses exactly — is free.
#include <Eigen/Core>
#include <vector>

#include "planning/astar.h"

namespace waymark {

bool line_of_sight(const GridView& grid, const Eigen::Vector2d& a, const Eigen::Vector2d& b);

// Keeps the first and last cell; from each kept cell jumps to the farthest later cell of the
// path in line of sight. Returns cell-centre coordinates.
std::vector<Eigen::Vector2d> string_pull(const GridView& grid, const std::vector<Eigen::Vector2i>& cells);

}  // namespace waymark
