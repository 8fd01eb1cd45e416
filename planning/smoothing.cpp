#include "planning/smoothing.h"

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
  auto centre = [](const Eigen::Vector2i& c) { return Eigen::Vector2d(c.x() + 0.5, c.y() + 0.5); };
  Eigen::Vector2d anchor = centre(cells.front());
  out.push_back(anchor);
  for (std::size_t i = 1; i + 1 < cells.size(); ++i) {
    if (!line_of_sight(grid, anchor, centre(cells[i + 1]))) {
      anchor = centre(cells[i]);
      out.push_back(anchor);
    }
  }
  if (cells.size() > 1) out.push_back(centre(cells.back()));
  return out;
}

}  // namespace waymark
