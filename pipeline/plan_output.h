#pragma once
// Outputs of `waymark plan`: plan.json (grid geometry, anchors, legs with paths and guide
// milestones, warnings, timings) and plan.svg (top-down map: occupancy, inflation, paths,
// milestones, start / target / end). `timing` may be null; plan.json is written without it
// so that the same inputs give byte-identical files.
#include <nlohmann/json.hpp>
#include <string>

#include "core/timing.h"
#include "planning/route.h"

namespace waymark {

nlohmann::json plan_to_json(const Scene& scene, const ScenePlan& plan, const PlanOptions& options,
                            const TimingContext* timing);
// Generated samples drawn over the plan (waymark generate): per sample its root trajectory
// and its milestones (world x, z), one colour per sample.
struct SvgSamples {
  std::vector<std::vector<Eigen::Vector2d>> trajectories, milestones;
};
std::string plan_to_svg(const Scene& scene, const ScenePlan& plan, const SvgSamples* samples = nullptr);

// Rounds to `digits` decimals so outputs are stable and readable.
double round_to(double v, int digits);

}  // namespace waymark
