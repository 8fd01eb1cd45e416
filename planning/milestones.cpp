#include "planning/milestones.h"

#include <cmath>

#include "core/error.h"
#include "scene/scene_file.h"

namespace waymark {

double path_length(const std::vector<Eigen::Vector2d>& path) {
  double l = 0;
  for (std::size_t i = 1; i < path.size(); ++i) l += (path[i] - path[i - 1]).norm();
  return l;
}

std::vector<GuideMilestone> resample_milestones(const std::vector<Eigen::Vector2d>& path, double start_facing_deg,
                                                double goal_facing_deg, const MilestoneOptions& opt) {
  if (path.size() < 2) throw Error("resample_milestones: a path needs at least two points", ErrorKind::Plan);
  if (!(opt.spacing > 0)) throw Error("milestone spacing must be positive");
  const Eigen::Vector2d goal = path.back();
  std::vector<GuideMilestone> out;
  out.push_back({path.front(), start_facing_deg});
  for (std::size_t i = 0; i + 1 < path.size(); ++i) {
    const Eigen::Vector2d a = path[i], b = path[i + 1];
    const double len = (b - a).norm();
    if (len < 1e-9) continue;
    const double facing = facing_deg_of((b - a) / len);
    const int steps = static_cast<int>(std::ceil(len / opt.spacing - 1e-9));
    for (int k = 1; k <= steps; ++k) {
      Eigen::Vector2d p = a + (b - a) * (static_cast<double>(k) / steps);
      const bool is_goal = (i + 2 == path.size()) && k == steps;
      if (is_goal) break;
      if ((p - goal).norm() < opt.prune_radius) continue;
      if ((p - out.back().position).norm() < opt.merge_radius) continue;
      out.push_back({p, facing});
    }
  }
  out.push_back({goal, goal_facing_deg});
  // K >= min_count: split the longest gap until there are enough milestones.
  while (static_cast<int>(out.size()) < opt.min_count) {
    std::size_t best = 0;
    double gap = -1;
    for (std::size_t i = 0; i + 1 < out.size(); ++i) {
      double g = (out[i + 1].position - out[i].position).norm();
      if (g > gap) {
        gap = g;
        best = i;
      }
    }
    const Eigen::Vector2d d = out[best + 1].position - out[best].position;
    GuideMilestone mid{out[best].position + 0.5 * d,
                       d.norm() > 1e-9 ? facing_deg_of(d.normalized()) : out[best].facing_deg};
    out.insert(out.begin() + static_cast<long>(best) + 1, mid);
  }
  return out;
}

}  // namespace waymark
