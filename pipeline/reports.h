#pragma once
// The outputs every command shares (formats.md): report.json parts, frames.csv rows and the
// motion sidecar sample_NNN.json. `check` and `generate` both build their reports here, so
// a figure means the same in both.
#include <nlohmann/json.hpp>
#include <ostream>
#include <string>
#include <vector>

#include "collision/penetration.h"
#include "core/timing.h"
#include "motion/metrics.h"
#include "pipeline/generate.h"
#include "scene/scene.h"

namespace waymark {

extern const char* const kFramesCsvHeader;
// One frames.csv row per frame of `rep`, for sample `sample`.
void append_frames_csv(std::ostream& csv, int sample, const PenetrationReport& rep, const SceneIndex& index,
                       double fps);

// report.json "objects": per object its name, inside test and why, and the percentage of
// penetrating frames (a number for one motion, an array per sample for several).
nlohmann::json objects_json(const SceneIndex& index, const std::vector<const PenetrationReport*>& reps);
// Summary metrics of one motion (foot sliding over the frames that walk by geometry).
nlohmann::json penetration_summary_json(const PenetrationReport& rep);
// Stage timings in milliseconds (`suffix` appended to each name, e.g. "_ms").
nlohmann::json timings_json(const TimingContext& timing, int digits, const std::string& suffix = "");

// The goal of a generated sample: its plan's anchor; `leaves` when the task has an end.
InteractionOutcome sample_outcome(const GeneratedSample& sample, const ScenePlan& plan);

// generate's per-sample summary: the penetration summary, the outcome and the legs.
nlohmann::json generated_sample_json(std::size_t index, const GeneratedSample& sample, const PenetrationReport& rep,
                                     const InteractionOutcome& outcome);

// sample_NNN.json: a dataset-style sidecar (readable by check and eval: fps, labels,
// interaction goal) plus the roots, contacts, milestones, stage boundaries and the plan the
// sample followed.
nlohmann::json motion_sidecar_json(const Scene& scene, std::size_t index, const GeneratedSample& sample,
                                   const ScenePlan& plan, std::uint64_t seed);

// report.json "options" of generate.
nlohmann::json generate_options_json(const GenerateOptions& o, int surface_points, const std::string& bvh_units,
                                     const std::string& format, int keep = 0);

}  // namespace waymark
