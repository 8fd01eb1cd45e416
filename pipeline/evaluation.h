#pragma once
// `waymark eval`: the motion metrics of metrics.md for a set of motions against a reference
// set (both in the BVH + JSON dataset format).
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

namespace waymark {

struct MotionSetMetrics {
  std::size_t takes = 0, frames = 0;
  double foot_sliding_cm = 0;  // pooled over the walk/idle frames of every take
  std::size_t sliding_frames = 0;
  double pe_cm = 0, re_deg = 0;  // means over takes with an interaction goal
  std::size_t goal_takes = 0;
  double success_rate = 0;                                  // interaction peaks > 0.7 and ends < 0.3
  double fd = 0;                                            // against the reference's Gaussian
  double fd_mean = 0;  // of fd, the means' term ‖μ − μ_ref‖² (the rest: the covariances')
  double apd_motion = 0, apd_trajectory = 0, apd_pose = 0;  // over pairs with the same object
  std::size_t apd_groups = 0;
};

// FD of one block of the features alone (its marginal Gaussians): where a set's distance
// lies. Blocks: "trajectory" (the 13 roots relative to the frame's), "pelvis" (the 13 pelvis
// positions in the root frame), "legs" (6D rotations of hips, knees, ankles, feet), "upper
// body" (6D of pelvis, spine, neck, head, collars and arms). The blocks' FDs need not add up
// to the whole (their cross-covariances are left out).
struct FdPart {
  std::string name;
  int dims = 0;
  double generated = 0;        // against the reference, as MotionSetMetrics::fd
  double generated_mean = 0;   // of it, the means' term (as MotionSetMetrics::fd_mean)
  double reference_halves = 0;  // the floor: even against odd takes of the reference
  // Total variance (trace of the covariance) of the block in each set: a generated set whose
  // motion is the average of what people do (too little variation) shows a smaller one.
  double generated_variance = 0, reference_variance = 0;
};

// FD of the frames of one phase (motion/metrics.h, motion_phases: approach, interaction,
// leaving) against the reference's frames of the same phase, on all the features: where in
// the motion a set's distance lies. Smaller sets than the whole, so each is biased upward
// more: read it against its own floor (the reference's even against odd takes, that phase).
struct FdPhase {
  std::string name;
  std::size_t generated_rows = 0, reference_rows = 0;  // FD samples of the phase in each set
  double generated = 0;         // 0 when a set has fewer than two samples of the phase
  double reference_halves = 0;  // the floor
};

struct EvalReport {
  MotionSetMetrics reference, generated;
  double fd_reference_halves = 0;  // FD between the even and the odd takes of the reference
  std::vector<FdPart> fd_parts;
  std::vector<FdPhase> fd_phases;  // approach, interaction, leaving
  std::vector<std::pair<std::string, std::string>> skipped;
};

struct EvalOptions {
  int fd_stride = 5;  // frames between FD feature samples
  int threads = 0;
  std::string bvh_units = "auto";
  std::string joint_map;  // --joint-map FILE.json (empty: none)
  std::function<void(const std::string&)> progress;  // stage lines; may be empty
};

EvalReport evaluate(const std::filesystem::path& reference, const std::filesystem::path& generated,
                    const EvalOptions& options = {});

}  // namespace waymark
