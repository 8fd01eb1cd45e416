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
// One frames.csv row per frame of `rep`, for sample `sample`; `frame_task`: the task
// column per frame (empty without).
void append_frames_csv(std::ostream& csv, int sample, const PenetrationReport& rep, const SceneIndex& index,
                       double fps, const std::vector<std::string>* frame_task = nullptr);

// report.json "objects": per object its name, inside test and why, and the percentage of
// penetrating frames (a number for one motion, an array per sample for several).
nlohmann::json objects_json(const SceneIndex& index, const std::vector<const PenetrationReport*>& reps);
// Summary metrics of one motion (foot sliding over the frames that walk by geometry).
nlohmann::json penetration_summary_json(const PenetrationReport& rep);
// Stage timings in milliseconds (`suffix` appended to each name, e.g. "_ms").
nlohmann::json timings_json(const TimingContext& timing, int digits, const std::string& suffix = "");

// A generated sample's interactions judged one by one (each on its own frames, with its
// anchor; left when a leg leaves it), and the sample a success when all of them are.
struct SampleOutcome {
  std::vector<InteractionOutcome> tasks;  // per GeneratedSample::tasks
  bool success = false;
  const InteractionOutcome& first() const { return tasks.front(); }
};
SampleOutcome sample_outcome(const GeneratedSample& sample, const ScenePlan& plan);

// A task's name in the outputs: its index in the scene's tasks, or "start" (seated start).
std::string task_name(const PlannedTask& task);
// Per frame: the object that is the target there (its task's), for check_penetration.
std::vector<int> frame_targets(const GeneratedSample& sample, const ScenePlan& plan);
// Per frame: task_name of its task (frames.csv, the sidecar).
std::vector<std::string> frame_task_names(const GeneratedSample& sample, const ScenePlan& plan);

// generate's per-sample summary: the penetration summary, the first interaction's outcome
// (pe_cm, re_deg; success: every interaction's), the legs and the tasks.
nlohmann::json generated_sample_json(std::size_t index, const GeneratedSample& sample, const PenetrationReport& rep,
                                     const SampleOutcome& outcome, const Scene& scene, const ScenePlan& plan);
// Per interaction: task, object, action, frames, anchor, success, PE/RE.
nlohmann::json tasks_json(const GeneratedSample& sample, const SampleOutcome& outcome, const Scene& scene,
                          const ScenePlan& plan);

// sample_NNN.json: a dataset-style sidecar (readable by check and eval: fps, labels,
// interaction goal: the first interaction's) plus the tasks, each frame's task, the roots,
// contacts, milestones, stage boundaries and the plan the sample followed.
nlohmann::json motion_sidecar_json(const Scene& scene, std::size_t index, const GeneratedSample& sample,
                                   const ScenePlan& plan, const SampleOutcome& outcome, std::uint64_t seed);

// report.json "options" of generate.
nlohmann::json generate_options_json(const GenerateOptions& o, int surface_points, const std::string& bvh_units,
                                     const std::string& format, int keep = 0);

}  // namespace waymark
