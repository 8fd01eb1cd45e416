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
    nodes_.assign(n, Node{0, -1, 0});
    heap_pos_.assign(n, -1);
    padded_.assign(n, 1);
    generation_ = 0;
  }
  if (++generation_ >= 0x7fffffffu) {  // about to wrap: clear the states once
    for (Node& nd : nodes_) nd.state = 0;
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
    const std::size_t p = (i - 1) / 2;
    if (!before(e, heap_[p])) break;
    heap_[i] = heap_[p];
    heap_pos_[static_cast<std::size_t>(heap_[i].node)] = static_cast<int>(i);
    i = p;
  }
  heap_[i] = e;
  heap_pos_[static_cast<std::size_t>(e.node)] = static_cast<int>(i);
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
    heap_pos_[static_cast<std::size_t>(heap_[i].node)] = static_cast<int>(i);
    i = c;
  }
  heap_[i] = e;
  heap_pos_[static_cast<std::size_t>(e.node)] = static_cast<int>(i);
}

AStarResult AStar::search(const GridView& grid, Eigen::Vector2i start, Eigen::Vector2i goal, const float* extra_cost) {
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
  const int gx = goal.x() + 1, gy = goal.y() + 1;
  const int s = (start.y() + 1) * pw + start.x() + 1, t = gy * pw + gx;
  const std::uint32_t open = 2 * generation_, closed = open + 1;

  Node& sn = nodes_[static_cast<std::size_t>(s)];
  sn.g = 0;
  sn.parent = -1;
  sn.state = open;
  heap_.push_back({octile_distance(start.x() + 1 - gx, start.y() + 1 - gy), 0.0, s});
  heap_pos_[static_cast<std::size_t>(s)] = 0;
  // Neighbours: 4 straight, then 4 diagonals, which need both straight cells beside them free.
  static const int dx[8] = {1, -1, 0, 0, 1, 1, -1, -1};
  static const int dy[8] = {0, 0, 1, -1, 1, -1, 1, -1};
  while (!heap_.empty()) {
    const int cur = heap_.front().node;
    const HeapEntry last = heap_.back();
    heap_.pop_back();
    if (!heap_.empty()) {
      heap_.front() = last;
      sift_down(0);
    }
    Node& cn = nodes_[static_cast<std::size_t>(cur)];
    cn.state = closed;
    ++res.expanded;
    if (cur == t) break;
    const int cx = cur % pw, cy = cur / pw;
    const double g0 = cn.g;
    for (int k = 0; k < 8; ++k) {
      const int nb = cur + dy[k] * pw + dx[k];
      if (blocked[nb]) continue;
      if (k >= 4 && (blocked[cur + dx[k]] || blocked[cur + dy[k] * pw])) continue;
      Node& nn = nodes_[static_cast<std::size_t>(nb)];
      if (nn.state == closed) continue;
      double g = g0 + (k >= 4 ? kSqrt2 : 1.0);
      if (extra_cost) g += extra_cost[static_cast<std::size_t>(cy + dy[k] - 1) * grid.width + (cx + dx[k] - 1)];
      const bool seen = nn.state == open;
      if (seen && g >= nn.g) continue;
      nn.g = g;
      nn.parent = cur;
      const double f = g + octile_distance(cx + dx[k] - gx, cy + dy[k] - gy);
      if (!seen) {
        nn.state = open;
        heap_.push_back({f, g, nb});
        sift_up(heap_.size() - 1);
      } else {
        const std::size_t pos = static_cast<std::size_t>(heap_pos_[static_cast<std::size_t>(nb)]);
        heap_[pos].f = f;
        heap_[pos].g = g;
        sift_up(pos);
      }
    }
  }
  const Node& tn = nodes_[static_cast<std::size_t>(t)];
  if (tn.state != closed) return res;
  res.found = true;
  res.length = tn.g;
  for (int v = t; v >= 0; v = nodes_[static_cast<std::size_t>(v)].parent)
    res.cells.emplace_back(v % pw - 1, v / pw - 1);
  std::reverse(res.cells.begin(), res.cells.end());
  return res;
}

}  // namespace waymark
