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

void AStar::reset(std::size_t n) {
  if (g_.size() != n) {
    g_.assign(n, 0);
    f_.assign(n, 0);
    parent_.assign(n, -1);
    stamp_.assign(n, 0);
    closed_.assign(n, 0);
    heap_pos_.assign(n, -1);
    generation_ = 0;
  }
  if (++generation_ == 0) {  // wrapped: clear the stamps once
    std::fill(stamp_.begin(), stamp_.end(), 0);
    std::fill(closed_.begin(), closed_.end(), 0);
    generation_ = 1;
  }
  heap_.clear();
}

// Lower f first; among equal f the larger g (nearer the goal), which expands fewer nodes
// on open ground; then the lower index, so the order is fully deterministic.
bool AStar::less(int a, int b) const {
  if (f_[static_cast<std::size_t>(a)] != f_[static_cast<std::size_t>(b)])
    return f_[static_cast<std::size_t>(a)] < f_[static_cast<std::size_t>(b)];
  if (g_[static_cast<std::size_t>(a)] != g_[static_cast<std::size_t>(b)])
    return g_[static_cast<std::size_t>(a)] > g_[static_cast<std::size_t>(b)];
  return a < b;
}

void AStar::sift_up(std::size_t i) {
  const int node = heap_[i];
  while (i > 0) {
    std::size_t p = (i - 1) / 2;
    if (!less(node, heap_[p])) break;
    heap_[i] = heap_[p];
    heap_pos_[static_cast<std::size_t>(heap_[i])] = static_cast<int>(i);
    i = p;
  }
  heap_[i] = node;
  heap_pos_[static_cast<std::size_t>(node)] = static_cast<int>(i);
}

void AStar::sift_down(std::size_t i) {
  const int node = heap_[i];
  const std::size_t n = heap_.size();
  for (;;) {
    std::size_t c = 2 * i + 1;
    if (c >= n) break;
    if (c + 1 < n && less(heap_[c + 1], heap_[c])) ++c;
    if (!less(heap_[c], node)) break;
    heap_[i] = heap_[c];
    heap_pos_[static_cast<std::size_t>(heap_[i])] = static_cast<int>(i);
    i = c;
  }
  heap_[i] = node;
  heap_pos_[static_cast<std::size_t>(node)] = static_cast<int>(i);
}

void AStar::heap_push(int node) {
  heap_.push_back(node);
  sift_up(heap_.size() - 1);
}

void AStar::heap_decrease(int node) { sift_up(static_cast<std::size_t>(heap_pos_[static_cast<std::size_t>(node)])); }

int AStar::heap_pop() {
  const int top = heap_.front();
  heap_pos_[static_cast<std::size_t>(top)] = -1;
  const int last = heap_.back();
  heap_.pop_back();
  if (!heap_.empty()) {
    heap_[0] = last;
    sift_down(0);
  }
  return top;
}

AStarResult AStar::search(const GridView& grid, Eigen::Vector2i start, Eigen::Vector2i goal) {
  AStarResult res;
  if (!grid.free(start.x(), start.y()) || !grid.free(goal.x(), goal.y())) return res;
  const std::size_t n = static_cast<std::size_t>(grid.width) * grid.height;
  reset(n);
  const int w = grid.width;
  const int s = start.y() * w + start.x(), t = goal.y() * w + goal.x();
  auto visit = [&](int node, double g, int parent) {
    const std::size_t u = static_cast<std::size_t>(node);
    g_[u] = g;
    f_[u] = g + octile_distance(node % w - goal.x(), node / w - goal.y());
    parent_[u] = parent;
    stamp_[u] = generation_;
  };
  visit(s, 0.0, -1);
  heap_push(s);
  static const int dx[8] = {1, -1, 0, 0, 1, 1, -1, -1};
  static const int dy[8] = {0, 0, 1, -1, 1, -1, 1, -1};
  while (!heap_.empty()) {
    const int cur = heap_pop();
    const std::size_t cu = static_cast<std::size_t>(cur);
    closed_[cu] = generation_;
    ++res.expanded;
    if (cur == t) break;
    const int cx = cur % w, cy = cur / w;
    for (int k = 0; k < 8; ++k) {
      const int nx = cx + dx[k], ny = cy + dy[k];
      if (!grid.free(nx, ny)) continue;
      if (k >= 4 && (!grid.free(cx + dx[k], cy) || !grid.free(cx, cy + dy[k]))) continue;
      const int nb = ny * w + nx;
      const std::size_t nu = static_cast<std::size_t>(nb);
      if (closed_[nu] == generation_) continue;
      const double g = g_[cu] + (k >= 4 ? kSqrt2 : 1.0);
      if (stamp_[nu] != generation_) {
        visit(nb, g, cur);
        heap_push(nb);
      } else if (g < g_[nu]) {
        visit(nb, g, cur);
        heap_decrease(nb);
      }
    }
  }
  if (stamp_[static_cast<std::size_t>(t)] != generation_ || closed_[static_cast<std::size_t>(t)] != generation_)
    return res;
  res.found = true;
  res.length = g_[static_cast<std::size_t>(t)];
  for (int v = t; v >= 0; v = parent_[static_cast<std::size_t>(v)]) res.cells.emplace_back(v % w, v / w);
  std::reverse(res.cells.begin(), res.cells.end());
  return res;
}

}  // namespace waymark
