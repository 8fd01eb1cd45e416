#pragma once
// Grid A*: 8-connected, octile costs (1 straight, √2 diagonal), no corner cutting (a
// diagonal step needs both orthogonal neighbours free), flat arrays and an indexed binary
// heap with decrease-key. Costs are in cells. A searcher reuses its arrays between searches (generation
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
  double length = 0;                   // in cells (with an extra cost: the path's cost)
  std::vector<Eigen::Vector2i> cells;  // start .. goal, (x, y)
  std::size_t expanded = 0;            // nodes taken off the open list
};

class AStar {
 public:
  // `extra_cost`, when given (width * height, row-major, each ≥ 0), is added for entering a
  // cell, in cells: a path keeps away from costly cells where it can at little extra length.
  // The heuristic stays the octile distance (admissible), so the path is still optimal.
  AStarResult search(const GridView& grid, Eigen::Vector2i start, Eigen::Vector2i goal,
                     const float* extra_cost = nullptr);

 private:
  // Per cell: 16 bytes, so a 512 × 512 search touches 4 MB; the heap holds its own keys so
  // comparisons never reach into this array.
  struct Node {
    double g;
    int parent;
    std::uint32_t state;  // 2·generation: open (g, parent valid); 2·generation + 1: closed
  };
  struct HeapEntry {
    double f, g;
    int node;
  };
  void reset(int width, int height);
  static bool before(const HeapEntry& a, const HeapEntry& b);
  void sift_up(std::size_t i);
  void sift_down(std::size_t i);

  // The grid with a one-cell blocked border, so neighbour tests need no bounds checks.
  int pw_ = 0, ph_ = 0;
  std::vector<std::uint8_t> padded_;
  std::vector<Node> nodes_;
  std::vector<int> heap_pos_;  // index of each open node in heap_
  std::vector<HeapEntry> heap_;
  std::uint32_t generation_ = 0;
};

// Octile distance in cells.
double octile_distance(int dx, int dy);

}  // namespace waymark
