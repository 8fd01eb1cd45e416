#pragma once
// Guide milestones from a planned path (reference implementation, see
// `reference-implementation.md`): along each path segment one milestone every
// `spacing` metres (each segment cut into ceil(length / spacing) equal steps, so
// consecutive milestones are never more than `spacing` apart); waypoints within
// `prune_radius` of the goal pruned; a waypoint closer than `merge_radius` to the previous
// milestone dropped (short smoothed-corner segments would otherwise make the character
// stall). Facing: the start's, then each segment's direction of travel, then the goal's.
// At least `min_count` milestones (K ≥ 3 for the models): short paths are subdivided.
#include <Eigen/Core>
#include <vector>

namespace waymark {

struct GuideMilestone {
  Eigen::Vector2d position;  // x, z (metres)
  double facing_deg = 0;     // 0 faces +z
};

struct MilestoneOptions {
  // 1.0 m; the paper's code has 1.5 m. SAMP's people walk 0.91 m in a milestone's 60 frames
  // (median over the 60-frame windows that move over 0.3 m; 75th percentile 1.18 m): at 1.5 m
  // every guided leg walked faster than three quarters of the data. Benchmark (issue 14,
  // 2026-12-20, docs/benchmark/history.md): held-out FD 41.0 -> 38.2, foot sliding 0.114 -> 0.075.
  double spacing = 1.0;
  double prune_radius = 0.5;
  double merge_radius = 0.5;
  int min_count = 3;
};

std::vector<GuideMilestone> resample_milestones(const std::vector<Eigen::Vector2d>& path, double start_facing_deg,
                                                double goal_facing_deg, const MilestoneOptions& options = {});

double path_length(const std::vector<Eigen::Vector2d>& path);

}  // namespace waymark
