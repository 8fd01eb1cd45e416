#include "planning/smoothing.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace waymark {

bool line_of_sight(const GridView& grid, const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  // Amanatides & Woo traversal; ties (the segment crosses a cell corner exactly) check
  // both side cells so the body never squeezes diagonally between two blocked cells.
  int x = static_cast<int>(std::floor(a.x())), y = static_cast<int>(std::floor(a.y()));
  const int x1 = static_cast<int>(std::floor(b.x())), y1 = static_cast<int>(std::floor(b.y()));
  if (!grid.free(x, y) || !grid.free(x1, y1)) return false;
  const Eigen::Vector2d d = b - a;
  const int sx = d.x() > 0 ? 1 : (d.x() < 0 ? -1 : 0);
  const int sy = d.y() > 0 ? 1 : (d.y() < 0 ? -1 : 0);
  const double inf = std::numeric_limits<double>::infinity();
  double tmx = sx > 0 ? (x + 1 - a.x()) / d.x() : (sx < 0 ? (x - a.x()) / d.x() : inf);
  double tmy = sy > 0 ? (y + 1 - a.y()) / d.y() : (sy < 0 ? (y - a.y()) / d.y() : inf);
  const double tdx = sx ? std::abs(1.0 / d.x()) : inf, tdy = sy ? std::abs(1.0 / d.y()) : inf;
  const int steps = std::abs(x1 - x) + std::abs(y1 - y);
  for (int i = 0; i < steps + 2 && !(x == x1 && y == y1); ++i) {
    // The next crossing is at or past b: b lies on the boundary of the cell reached (an end
    // on a cell's lower edge or corner, reached from above), and every cell up to it is free.
    if (std::min(tmx, tmy) >= 1.0) return true;
    if (std::abs(tmx - tmy) < 1e-12) {
      if (!grid.free(x + sx, y) || !grid.free(x, y + sy)) return false;
      x += sx;
      y += sy;
      tmx += tdx;
      tmy += tdy;
    } else if (tmx < tmy) {
      x += sx;
      tmx += tdx;
    } else {
      y += sy;
      tmy += tdy;
    }
    if (!grid.free(x, y)) return false;
  }
  return x == x1 && y == y1;
}

std::vector<Eigen::Vector2d> string_pull(const GridView& grid, const std::vector<Eigen::Vector2i>& cells) {
  std::vector<Eigen::Vector2d> out;
  if (cells.empty()) return out;
  auto centre = [&](std::size_t i) { return Eigen::Vector2d(cells[i].x() + 0.5, cells[i].y() + 0.5); };
  // From each kept point, jump to the farthest later cell still in sight (scanning back
  // from the end, so a path that loses and regains sight is still pulled straight).
  std::size_t i = 0;
  out.push_back(centre(0));
  while (i + 1 < cells.size()) {
    std::size_t j = cells.size() - 1;
    while (j > i + 1 && !line_of_sight(grid, centre(i), centre(j))) --j;
    out.push_back(centre(j));
    i = j;
  }
  return out;
}

}  // namespace waymark
