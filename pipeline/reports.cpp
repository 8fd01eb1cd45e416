#include "pipeline/reports.h"

#include <cmath>
#include <cstdio>

#include "pipeline/plan_output.h"

namespace waymark {
using nlohmann::json;

const char* const kFramesCsvHeader =
    "sample,frame,time_s,action,penetration_ratio,max_depth_cm,volume_cm3,objects_hit,foot_slide_cm,contacts,"
    "below_floor_cm,obstacle_ratio,target_depth_cm,walking,task\n";

json objects_json(const SceneIndex& index, const std::vector<const PenetrationReport*>& reps) {
  json objects = json::array();
  for (std::size_t i = 0; i < index.objects.size(); ++i) {
    const auto& ob = index.objects[i];
    json pct = json::array();
    for (const auto* r : reps) pct.push_back(round_to(r->summary.object_pct_frames[i], 3));
    objects.push_back({{"name", ob.name},
                       {"inside_test", inside_method_id(ob.method)},
                       {"why", ob.why},
                       {"pct_frames", reps.size() == 1 ? pct[0] : pct}});
  }
  return objects;
}

json penetration_summary_json(const PenetrationReport& rep) {
  const PenetrationSummary& s = rep.summary;
  return {{"frames", s.frames},
          {"pct_frames_penetrating", round_to(s.pct_frames_above_0, 3)},
          {"pct_frames_above_1pct", round_to(s.pct_frames_above_1, 3)},
          {"pct_frames_above_2pct", round_to(s.pct_frames_above_2, 3)},
          {"pct_frames_above_5pct", round_to(s.pct_frames_above_5, 3)},
          {"mean_ratio", round_to(s.mean_ratio, 6)},
          {"max_ratio", round_to(s.max_ratio, 6)},
          {"max_depth_cm", round_to(s.max_depth_cm, 3)},
          {"max_volume_cm3", round_to(s.max_volume_cm3, 2)},
          {"foot_sliding_cm", round_to(s.foot_sliding_cm, 4)},
          {"walking_frames", s.walking_frames},
          {"pct_frames_obstacle", round_to(s.pct_frames_obstacle, 3)},
          {"pct_frames_target_beyond_contact", round_to(s.pct_frames_target_beyond_contact, 3)},
          {"max_target_depth_cm", round_to(s.max_target_depth_cm, 3)},
          {"pct_frames_below_floor", round_to(s.pct_frames_below_floor, 3)},
          {"max_below_floor_cm", round_to(s.max_below_floor_cm, 2)}};
}

void append_frames_csv(std::ostream& csv, int sample, const PenetrationReport& rep, const SceneIndex& index,
                       double fps, const std::vector<std::string>* frame_task) {
  char buf[256];
  for (std::size_t t = 0; t < rep.frames.size(); ++t) {
    const auto& f = rep.frames[t];
    std::string hit;
    for (std::size_t i = 0; i < index.objects.size(); ++i)
      if (f.object_ratio[i] > 0) hit += (hit.empty() ? "" : ";") + index.objects[i].name;
    std::string contacts;
    for (double c : f.contacts) contacts += c > 0.5 ? '1' : '0';
    // Numbers by snprintf (fixed decimals); the object names may be long, so they go apart.
    std::snprintf(buf, sizeof buf, "%d,%zu,%.4f,%s,%.6f,%.3f,%.2f,", sample, t, t / fps,
                  f.action >= 0 ? kActionNames[static_cast<std::size_t>(f.action)] : "", f.ratio, f.max_depth_cm,
                  f.volume_cm3);
    csv << buf << hit;
    std::snprintf(buf, sizeof buf, ",%.4f,%s,%.2f,%.6f,%.3f,%d,", f.foot_slide_cm, contacts.c_str(), f.below_floor_cm,
                  f.obstacle_ratio, f.target_depth_cm, f.walking ? 1 : 0);
    csv << buf << (frame_task && t < frame_task->size() ? (*frame_task)[t] : std::string()) << "\n";
  }
}

json timings_json(const TimingContext& timing, int digits, const std::string& suffix) {
  json t = json::object();
  for (const auto& [name, secs] : timing.stages()) t[name + suffix] = round_to(secs * 1000, digits);
  return t;
}

std::string task_name(const PlannedTask& task) { return task.task < 0 ? "start" : std::to_string(task.task); }

std::vector<int> frame_targets(const GeneratedSample& sample, const ScenePlan& plan) {
  std::vector<int> out;
  out.reserve(sample.frame_task.size());
  for (int t : sample.frame_task) out.push_back(plan.tasks[static_cast<std::size_t>(t)].object);
  return out;
}

std::vector<std::string> frame_task_names(const GeneratedSample& sample, const ScenePlan& plan) {
  std::vector<std::string> out;
  out.reserve(sample.frame_task.size());
  for (int t : sample.frame_task) out.push_back(task_name(plan.tasks[static_cast<std::size_t>(t)]));
  return out;
}

SampleOutcome sample_outcome(const GeneratedSample& sample, const ScenePlan& plan) {
  // The written motion's roots (hips and shoulders of the written pose), as eval reads them.
  const std::vector<Root> roots = roots_of(forward_kinematics(sample.clip));
  SampleOutcome out;
  out.success = !sample.tasks.empty();
  for (std::size_t i = 0; i < sample.tasks.size(); ++i) {
    const GeneratedTask& gt = sample.tasks[i];
    const PlannedTask& t = plan.tasks[static_cast<std::size_t>(gt.task)];
    const auto b = static_cast<std::size_t>(gt.first_frame), e = static_cast<std::size_t>(gt.last_frame) + 1;
    const std::vector<Root> r(roots.begin() + static_cast<long>(b), roots.begin() + static_cast<long>(e));
    const std::vector<ActionWeights> a(sample.actions.begin() + static_cast<long>(b),
                                       sample.actions.begin() + static_cast<long>(e));
    const AnchorGoal anchor{Eigen::Vector2d(t.anchor.position.x(), t.anchor.position.z()), t.anchor.facing_deg};
    // An interaction is left when a leg leaves it: every one but the last, unless there is an end.
    const bool leaves = i + 1 < sample.tasks.size() || plan.has_end;
    InteractionOutcome o = interaction_outcome(r, a, anchor, leaves);
    if (o.goal) o.goal->frame += b;
    out.success = out.success && o.success;
    out.tasks.push_back(o);
  }
  return out;
}

json generated_sample_json(std::size_t index, const GeneratedSample& smp, const PenetrationReport& rep,
                           const SampleOutcome& outcome, const Scene& scene, const ScenePlan& plan) {
  json sj = penetration_summary_json(rep);
  const InteractionOutcome& first = outcome.first();
  sj["sample"] = index;
  sj["anchor"] = smp.anchor;
  sj["pe_cm"] = first.goal ? json(round_to(first.goal->pe_cm, 2)) : json(nullptr);
  sj["re_deg"] = first.goal ? json(round_to(first.goal->re_deg, 2)) : json(nullptr);
  sj["interaction_peak"] = round_to(first.peak, 3);
  sj["interaction_last"] = round_to(first.last, 3);
  sj["success"] = outcome.success;
  json legs = json::array();
  for (const auto& l : smp.legs)
    legs.push_back({{"name", l.name},
                    {"task", task_name(plan.tasks[static_cast<std::size_t>(l.task)])},
                    {"first_frame", l.first_frame},
                    {"frames", l.frames}});
  sj["legs"] = legs;
  sj["tasks"] = tasks_json(smp, outcome, scene, plan);
  return sj;
}

json tasks_json(const GeneratedSample& smp, const SampleOutcome& outcome, const Scene& scene, const ScenePlan& plan) {
  json tasks = json::array();
  for (std::size_t i = 0; i < smp.tasks.size(); ++i) {
    const GeneratedTask& gt = smp.tasks[i];
    const PlannedTask& t = plan.tasks[static_cast<std::size_t>(gt.task)];
    const InteractionOutcome& o = outcome.tasks[i];
    tasks.push_back({{"task", task_name(t)},
                     {"object", scene.objects[static_cast<std::size_t>(t.object)].spec.name},
                     {"action", action_name(t.action)},
                     {"first_frame", gt.first_frame},
                     {"last_frame", gt.last_frame},
                     {"interaction_frame", gt.interaction_frame},
                     {"seated_feet_placed", gt.seated_feet},
                     {"seated_knee_ahead_m", gt.seated_feet ? json({round_to(gt.seated_knee_ahead[0], 3),
                                                                    round_to(gt.seated_knee_ahead[1], 3)})
                                                           : json(nullptr)},
                     {"anchor",
                      {{"position",
                        {round_to(t.anchor.position.x(), 4), round_to(t.anchor.position.y(), 4),
                         round_to(t.anchor.position.z(), 4)}},
                       {"facing_deg", round_to(t.anchor.facing_deg, 2)},
                       {"candidate", t.anchor_index}}},
                     {"success", o.success},
                     {"pe_cm", o.goal ? json(round_to(o.goal->pe_cm, 2)) : json(nullptr)},
                     {"re_deg", o.goal ? json(round_to(o.goal->re_deg, 2)) : json(nullptr)}});
  }
  return tasks;
}

json motion_sidecar_json(const Scene& scene, std::size_t si, const GeneratedSample& smp, const ScenePlan& plan,
                         const SampleOutcome& outcome, std::uint64_t seed) {
  json roots = json::array(), contacts = json::array(), names = json::array(), values = json::array();
  for (std::size_t f = 0; f < smp.roots.size(); ++f) {
    roots.push_back({round_to(smp.roots[f].position.x(), 4), round_to(smp.roots[f].position.y(), 4),
                     round_to(smp.roots[f].facing_deg(), 2)});
    json c = json::array();
    for (double v : smp.contacts[f]) c.push_back(static_cast<int>(v));
    contacts.push_back(c);
  }
  for (int a = 0; a < kActions; ++a) {
    names.push_back(kActionNames[static_cast<std::size_t>(a)]);
    json v = json::array();
    for (const auto& w : smp.actions) v.push_back(round_to(w[static_cast<std::size_t>(a)], 4));
    values.push_back(v);
  }
  json legs_out = json::array();
  for (const auto& l : smp.legs) {
    json m = json::array();
    for (const auto& mr : l.milestones)
      m.push_back({round_to(mr.position.x(), 4), round_to(mr.position.y(), 4), round_to(mr.facing_deg(), 2)});
    json path = json::array(), guide = json::array();
    for (const auto& p : l.guide_path) path.push_back({round_to(p.x(), 3), round_to(p.y(), 3)});
    for (const auto& gm : l.guide)
      guide.push_back({round_to(gm.position.x(), 3), round_to(gm.position.y(), 3), round_to(gm.facing_deg, 2)});
    legs_out.push_back({{"name", l.name},
                        {"task", task_name(plan.tasks[static_cast<std::size_t>(l.task)])},
                        {"first_frame", l.first_frame},
                        {"frames", l.frames},
                        {"milestones", m},
                        {"guide_path", path},
                        {"guide_milestones", guide}});
  }
  // The plan of this sample's anchors: its A* path and guide milestones per leg (the legs
  // above have the guide the sample followed: with path_jitter its own wandering of it).
  json plan_legs = json::array();
  for (const auto& pl : plan.legs) {
    json path = json::array(), guide = json::array();
    for (const auto& p : pl.path) path.push_back({round_to(p.x(), 3), round_to(p.y(), 3)});
    for (const auto& gm : pl.milestones)
      guide.push_back({round_to(gm.position.x(), 3), round_to(gm.position.y(), 3), round_to(gm.facing_deg, 2)});
    plan_legs.push_back({{"name", pl.name},
                         {"task", task_name(plan.tasks[static_cast<std::size_t>(pl.task)])},
                         {"path", path},
                         {"guide_milestones", guide}});
  }
  const PlannedTask& first = plan.first_task();
  json plan_j = {{"start", {round_to(plan.start.x(), 4), round_to(plan.start.y(), 4)}},
                 {"end", plan.has_end ? json({round_to(plan.end.x(), 4), round_to(plan.end.y(), 4)}) : json()},
                 {"legs", plan_legs}};
  return {{"waymark_motion", 1},
          {"fps", 30},
          {"frames", smp.clip.frames.size()},
          {"valid_ranges", json::array({json::array({1, smp.clip.frames.size()})})},
          {"labels", {{"names", names}, {"values", values}}},
          // The first interaction's object and goal (the dataset sidecar's keys); "tasks" has them all.
          {"object", {{"name", scene.objects[static_cast<std::size_t>(first.object)].spec.name}, {"mesh", nullptr}}},
          {"interaction_goal",
           {{"position",
             {round_to(first.anchor.position.x(), 4), round_to(first.anchor.position.y(), 4),
              round_to(first.anchor.position.z(), 4)}},
            {"facing_deg", round_to(first.anchor.facing_deg, 2)}}},
          {"tasks", tasks_json(smp, outcome, scene, plan)},
          {"frame_task", frame_task_names(smp, plan)},
          {"seed", seed},
          {"sample", si},
          {"anchor", smp.anchor},
          {"interaction_frame", smp.interaction_frame},
          {"milestone_frames", smp.milestone_frames},
          {"legs", legs_out},
          {"plan", plan_j},
          {"root", roots},
          {"contacts", contacts}};
}

json generate_options_json(const GenerateOptions& o, int surface_points, const std::string& bvh_units,
                           const std::string& format, int keep) {
  return {{"samples", o.samples},
          {"keep", keep > 0 && keep < o.samples ? json(keep) : json(nullptr)},
          {"ddim_steps", o.steps},
          {"infill_steps", o.infill_steps_or_default()},
          {"eta", o.eta},
          {"pose_eta", o.pose_eta},
          {"eps_from_prediction", o.eps_from_prediction},
          {"guidance", o.guided ? json(o.guidance) : json(nullptr)},
          {"t_stop", o.t_stop},
          {"foot_lock", o.foot_lock},
          {"ankle_labels", o.ankle_labels == GenerateOptions::AnkleLabels::Stride ? "stride" : "trajectory"},
          {"stride_pass_steps", o.ankle_labels == GenerateOptions::AnkleLabels::Stride ? json(o.stride_pass_steps_or_default())
                                                                                       : json(nullptr)},
          {"fit_rotations", o.fit_rotations == RotationFit::None ? "none" : o.fit_rotations == RotationFit::Legs ? "legs" : "all"},
          {"seated_feet", !o.foot_lock ? json(nullptr)
                          : o.seated_feet == GenerateOptions::SeatedFeet::Auto ? json("auto")
                          : o.seated_feet == GenerateOptions::SeatedFeet::Always ? json("always")
                                                                                  : json("never")},
          {"toe_roll_deg", o.foot_lock ? json(o.foot.max_toe_roll_deg) : json(nullptr)},
          {"heel_roll_deg", o.foot_lock ? json(o.foot.max_heel_roll_deg) : json(nullptr)},
          {"path_guidance", o.path_guidance},
          {"path_jitter_m", o.guided ? json(o.path_jitter) : json(nullptr)},
          {"temperature", o.temperature},
          {"seed", o.seed},
          {"surface_points", surface_points},
          {"voxel_m", o.plan.voxel},
          {"body_radius_m", o.plan.body_radius},
          {"bvh_units", bvh_units},
          {"format", format}};
}

}  // namespace waymark
