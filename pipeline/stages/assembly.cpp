// Assembly: a sample's legs (poses θ in their roots' frames) → world joint positions and
// rotations → one clip on a skeleton whose bone offsets are read off the generated joints,
// its rotations as predicted or fitted to the generated positions (GenerateOptions::
// fit_rotations; motion/skeleton.h, clip_from_joints).
#include "motion/rotation.h"
#include "motion/stage_layout.h"
#include "pipeline/stages/stages.h"

namespace waymark {

namespace {

// World joint positions and rotations of θ at root r on a floor at height `floor`.
GlobalPose world_pose(const Root& r, const Vec& th, double floor) {
  GlobalPose g;
  for (int j = 0; j < kJoints; ++j) {
    const auto ju = static_cast<std::size_t>(j);
    g.position[ju] = from_root_frame(r, th.segment<3>(pose_offset(j, kPosePosition)));
    g.position[ju].y() += floor;
    g.rotation[ju] = rotation_from_forward_up(dir_from_root_frame(r, th.segment<3>(pose_offset(j, kPoseForward))),
                                              dir_from_root_frame(r, th.segment<3>(pose_offset(j, kPoseUp))));
  }
  return g;
}

}  // namespace

GeneratedSample assemble_sample(const std::vector<Leg>& legs, int sample, double floor, RotationFit fit_rotations) {
  GeneratedSample out;
  std::vector<GlobalPose> poses;
  for (const Leg& L : legs) {
    if (L.sample != sample) continue;
    GeneratedLeg gl;
    gl.name = L.name;
    gl.task = L.task;
    gl.milestones = L.milestones;
    gl.guide_path = L.path;
    gl.guide = L.guide;
    const std::size_t skip = poses.empty() ? 0 : 1;  // legs share their boundary frame
    gl.first_frame = static_cast<int>(poses.size()) - static_cast<int>(skip);
    gl.frames = static_cast<int>(L.roots.size());
    for (int k = 0; k < L.K; ++k) {
      const int f = gl.first_frame + k * kSegment;
      if (out.milestone_frames.empty() || out.milestone_frames.back() != f) out.milestone_frames.push_back(f);
    }
    const int last = gl.first_frame + gl.frames - 1;
    if (out.tasks.empty() || out.tasks.back().task != L.task) {
      GeneratedTask t;
      t.task = L.task;
      t.first_frame = gl.first_frame;
      t.interaction_frame = L.phase == 0 ? last : gl.first_frame;
      out.tasks.push_back(t);
    }
    out.tasks.back().last_frame = last;
    if (L.phase == 0) out.tasks.back().interaction_frame = last;
    for (std::size_t f = skip; f < L.roots.size(); ++f) {
      poses.push_back(world_pose(L.roots[f], L.poses[f], floor));
      out.roots.push_back(L.roots[f]);
      out.actions.push_back(L.actions[f]);
      out.contacts.push_back(L.contacts[f]);
      out.frame_task.push_back(L.task);
    }
    out.legs.push_back(std::move(gl));
  }
  if (!out.tasks.empty()) out.interaction_frame = out.tasks.front().interaction_frame;
  out.clip = clip_from_joints(poses, kFps, fit_rotations);
  return out;
}

}  // namespace waymark
