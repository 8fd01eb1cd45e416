#include "planning/astar.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>

namespace waymark {

namespace {
constexpr double kSqrt2 = 1.41421356237309504880;
}

double octile_distance(int dx, int dy) {
  dx = std::abs(dx);
  dy = std::abs(dy);
  const int lo = std::min(dx, dy), hi = std::max(dx, dy);
  return (hi - lo) + kSqrt2 * lo;
}

void AStar::reset(int width, int height) {
  const int pw = width + 2, ph = height + 2;
  const std::size_t n = static_cast<std::size_t>(pw) * ph;
  if (pw != pw_ || ph != ph_) {
    pw_ = pw;
    ph_ = ph;
    nodes_.assign(n, Node{0, -1, 0, 0, -1});
    padded_.assign(n, 1);
    generation_ = 0;
  }
  if (++generation_ == 0) {  // wrapped: clear the stamps once
    for (Node& nd : nodes_) nd.stamp = nd.closed = 0;
    generation_ = 1;
  }
  heap_.clear();
}

// Lower f first; among equal f the larger g (nearer the goal), which expands fewer nodes
// on open ground; then the lower index, so the order is fully deterministic.
bool AStar::before(const HeapEntry& a, const HeapEntry& b) {
  if (a.f != b.f) return a.f < b.f;
  if (a.g != b.g) return a.g > b.g;
  return a.node < b.node;
}

void AStar::sift_up(std::size_t i) {
  const HeapEntry e = heap_[i];
  while (i > 0) {
    std::size_t p = (i - 1) / 2;
    if (!before(e, heap_[p])) break;
    heap_[i] = heap_[p];
    nodes_[static_cast<std::size_t>(heap_[i].node)].heap_pos = static_cast<int>(i);
    i = p;
  }
  heap_[i] = e;
  nodes_[static_cast<std::size_t>(e.node)].heap_pos = static_cast<int>(i);
}

void AStar::sift_down(std::size_t i) {
  const HeapEntry e = heap_[i];
  const std::size_t n = heap_.size();
  for (;;) {
    std::size_t c = 2 * i + 1;
    if (c >= n) break;
    if (c + 1 < n && before(heap_[c + 1], heap_[c])) ++c;
    if (!before(heap_[c], e)) break;
    heap_[i] = heap_[c];
    nodes_[static_cast<std::size_t>(heap_[i].node)].heap_pos = static_cast<int>(i);
    i = c;
  }
  heap_[i] = e;
  nodes_[static_cast<std::size_t>(e.node)].heap_pos = static_cast<int>(i);
}

AStarResult AStar::search(const GridView& grid, Eigen::Vector2i start, Eigen::Vector2i goal) {
  AStarResult res;
  if (!grid.free(start.x(), start.y()) || !grid.free(goal.x(), goal.y())) return res;
  reset(grid.width, grid.height);
  const int pw = pw_;
  for (int y = 0; y < grid.height; ++y) {
    const std::uint8_t* src = grid.blocked + static_cast<std::size_t>(y) * grid.width;
    std::uint8_t* dst = padded_.data() + static_cast<std::size_t>(y + 1) * pw + 1;
    for (int x = 0; x < grid.width; ++x) dst[x] = src[x] != 0;
  }
  const std::uint8_t* blocked = padded_.data();
  const int s = (start.y() + 1) * pw + start.x() + 1, t = (goal.y() + 1) * pw + goal.x() + 1;
  const int gx = goal.x() + 1, gy = goal.y() + 1;
  const std::uint32_t gen = generation_;
  auto h = [&](int node) { return octile_distance(node % pw - gx, node / pw - gy); };

  Node& sn = nodes_[static_cast<std::size_t>(s)];
  sn.g = 0;
  sn.parent = -1;
  sn.stamp = gen;
  heap_.push_back({h(s), 0.0, s});
  sn.heap_pos = 0;
  // Neighbour offsets: 4 straight, then 4 diagonals with the two straight steps they need.
  const int straight[4] = {1, -1, pw, -pw};
  const int diag[4][3] = {{pw + 1, 1, pw}, {-pw + 1, 1, -pw}, {pw - 1, -1, pw}, {-pw - 1, -1, -pw}};
  while (!heap_.empty()) {
    const HeapEntry top = heap_.front();
    const int cur = top.node;
    nodes_[static_cast<std::size_t>(cur)].heap_pos = -1;
    heap_.front() = heap_.back();
    heap_.pop_back();
    if (!heap_.empty()) sift_down(0);
    Node& cn = nodes_[static_cast<std::size_t>(cur)];
    cn.closed = gen;
    ++res.expanded;
    if (cur == t) break;
    auto relax = [&](int nb, double cost) {
      Node& nn = nodes_[static_cast<std::size_t>(nb)];
      if (nn.closed == gen) return;
      const double g = cn.g + cost;
      if (nn.stamp != gen) {
        nn.g = g;
        nn.parent = cur;
        nn.stamp = gen;
        heap_.push_back({g + h(nb), g, nb});
        sift_up(heap_.size() - 1);
      } else if (g < nn.g) {
        nn.g = g;
        nn.parent = cur;
        const std::size_t pos = static_cast<std::size_t>(nn.heap_pos);
        heap_[pos].f = g + h(nb);
        heap_[pos].g = g;
        sift_up(pos);
      }
    };
    for (int k = 0; k < 4; ++k) {
      const int nb = cur + straight[k];
      if (!blocked[nb]) relax(nb, 1.0);
    }
    for (int k = 0; k < 4; ++k) {
      const int nb = cur + diag[k][0];
      if (!blocked[nb] && !blocked[cur + diag[k][1]] && !blocked[cur + diag[k][2]]) relax(nb, kSqrt2);
    }
  }
  const Node& tn = nodes_[static_cast<std::size_t>(t)];
  if (tn.stamp != gen || tn.closed != gen) return res;
  res.found = true;
  res.length = tn.g;
  for (int v = t; v >= 0; v = nodes_[static_cast<std::size_t>(v)].parent)
    res.cells.emplace_back(v % pw - 1, v / pw - 1);
  std::reverse(res.cells.begin(), res.cells.end());
  return res;
}

}  // namespace waymark
