#pragma once
// Grid A*: 8-connected, octile costs (1 straight, √2 diagonal), no corner cutting (a
// diagonal step needs both orthogonal neighbours free), flat arrays and an indexed binary
// heap. Costs are in cells. A searcher reuses its arrays between searches (generation
// stamps), so many searches on one map allocate once.
#include <Eigen/Core>
#include <cstdint>
#include <vector>

namespace waymark {

struct GridView {
  const std::uint8_t* blocked = nullptr;  // width * height, row-major, nonzero = blocked
  int width = 0, height = 0;
  bool inside(int x, int y) const { return x >= 0 && y >= 0 && x < width && y < height; }
  bool free(int x, int y) const { return inside(x, y) && blocked[static_cast<std::size_t>(y) * width + x] == 0; }
};

struct AStarResult {
  bool found = false;
  double length = 0;                 // in cells
  std::vector<Eigen::Vector2i> cells;  // start .. goal, (x, y)
  std::size_t expanded = 0;          // nodes taken off the open list
};

class AStar {
 public:
  AStarResult search(const GridView& grid, Eigen::Vector2i start, Eigen::Vector2i goal);

 private:
  void reset(std::size_t n);
  void heap_push(int node);
  void heap_decrease(int node);
  int heap_pop();
  void sift_up(std::size_t i);
  void sift_down(std::size_t i);
  bool less(int a, int b) const;

  std::vector<double> g_, f_;
  std::vector<int> parent_;
  std::vector<std::uint32_t> stamp_;   // generation in which g_/parent_ are valid
  std::vector<std::uint32_t> closed_;  // generation in which the node was closed
  std::vector<int> heap_pos_;
  std::vector<int> heap_;
  std::uint32_t generation_ = 0;
};

// Octile distance in cells.
double octile_distance(int dx, int dy);

}  // namespace waymark
