// Where the raw feet slide: the motion-infilling stage alone, given everything from real takes.
// For every infilling window of the named takes in a features folder (`waymark dataset build`)
// this samples the infilling network exactly as generation does (sample_inpainted: DDIM with
// the window's two milestone poses inpainted at frames 15 and 75), with the take's own
// conditions — its trajectory windows, contact labels, env and object grid — and measures
// foot sliding (motion/metrics.h: the lower foot's horizontal displacement) on the frames
// between the milestones that walk in the real take: for the sampled joint positions on the
// take's real roots, for the clip a BVH of them holds (motion/skeleton.h, clip_from_joints:
// the rotations as predicted, and fitted to the positions, as `generate` writes them), and for
// the take's own poses on the same frames. Sliding near the take's own says the
// infilling network plants feet when its conditions are real (so raw sliding in `generate`
// comes from what the earlier stages hand it); sliding near `generate --raw`'s says the
// network itself does not. (Each window on its own: `generate` blends overlapping windows.)
// The last lines compare the frame-to-frame jitter of the sampled ankles and feet with the takes'
// (how far each lies from the midpoint of the frames before and after) and give the sampled
// sliding once a centred 5-frame average has smoothed the joints (what is left is a glide, not
// jitter), the sampled shins' mean length with the takes', how far the two feet
// are apart in height on the walking frames (a stepping gait lifts one: the real takes' figure;
// feet that glide stay level), and how far a second draw (seed + 1) lies from the first
// against how far the first lies from the take, over the joints of the frames between the
// milestones — a network that samples little more than the mean of its conditions gives a
// second draw much nearer the first than the take is. Then the sliding split in two, for the
// BVH clip with the rotations as predicted (what `generate --raw` writes) and for the takes:
// the slower foot's sliding (a stance foot that glides) and how often the lower foot — the one
// the metric follows — is the slower one (a swing foot skimming below the stance foot). The
// very last line: the network's x̂₀ error (L1, normalized space, frames between the
// milestones, no self-conditioning) given the take's own poses noised to t = 0 … 999 — a
// network that reads x_t errs less at low t
// (docs/design-notes.md: the first milestone-point model erred as much at t = 0 as at 200).
//   build/bench/infill_real FEATURES_DIR INFILLING.safetensors TAKE[,TAKE...] [--steps N] [--spacing P]
//                           [--seed N] [--contacts real|on|off|self|stride-real|stride-self]
// --contacts on sets both ankle labels of every frame to 1, as the shipped trajectory stage
// predicts them (docs/benchmark/history.md, 2026-12-21, thirteenth session); off sets them to
// 0; self samples once with them on and then again with each ankle labelled from that first
// draw's foot (low and slow, ContactThresholds); stride-self does the same with labels from
// the first draw's stride (motion/foot_contact.h, stride_ankle_labels: what `generate
// --ankle-labels stride` does), stride-real with labels from the take's own stride. --spacing P
// spaces the DDIM timesteps as ddim_timesteps does (2: more of them at low noise, where a
// network that reads x_t would decide the fine detail); the shipped network, which reads
// nothing from x_t, gives the same figures at 1 and 2 (1.190 and 1.187 cm/frame, 2026-12-23).
// --chain real|generated runs the infilling stage itself (infill_motion) over legs cut from the
// takes instead of one window at a time, with the take's milestone poses or with ones sampled by
// the milestone-pose network (--milestone-model, models/milestone_poses.safetensors by default):
// see run_chain. Between the two and the per-window figures, what the blending of windows and
// what the generated milestone poses add to the raw sliding. --root-smooth SIGMA smooths the
// takes' roots by a Gaussian of SIGMA frames first (motion/representation.h, smooth_roots; the
// states' trajectory windows from them, the sampled joints placed on them), as `generate`
// smooths its trajectory for an infilling model trained on smoothed roots; by default the
// model's own `waymark_root_smoothing` (0 for a model trained on the pelvis as it is), or none
// where the features file's roots are smoothed already (its `root_smoothing`: a model trained
// on them reads them as they are, with their poses). Real
// roots smoothed by 8 frames take the shipped model's BVH sliding from 1.04 to 1.40 cm/frame,
// `generate --raw`'s level (docs/benchmark/history.md, twenty-seventh session).
// --trajectory-model TRAJECTORY.safetensors (with --chain): the roots between the takes'
// milestones are the trajectory stage's (complete_trajectories on the take's milestones, their
// states and env, the windows' object grids; smoothed by --trajectory-smooth SIGMA, by default
// the infilling model's own smoothing, as `generate` does), and a last line says how far they lie
// from the take's. --trajectory-mix then takes one part of each: take-timing (the stage's course
// walked with the take's speed along it), take-course (the take's course with the stage's
// timing), take-facing / stage-facing (the stage's positions with the take's facing / the
// reverse), take-bent (the take's roots bent 10 cm sideways mid-segment, no stage) and
// take-bent-turned (the same with the facing turned along). With the rs8 candidate on its own
// features, 2026-12-24 (BVH sliding, seed 1): the take's roots 0.98, the stage's 1.33 (what
// `generate --raw` gives), take-course 1.07, take-timing 1.31: the course, not the timing.
#include <algorithm>
#include <cstdlib>
#include <exception>
#include <iomanip>
#include <iostream>
#include <map>
#include <optional>
#include <random>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/safetensors.h"
#include "motion/foot_contact.h"
#include "motion/metrics.h"
#include "motion/rotation.h"
#include "motion/stage_layout.h"
#include "pipeline/stages/stages.h"

namespace fs = std::filesystem;

namespace waymark {
namespace {

int usage() {
  std::cerr << "usage: infill_real FEATURES_DIR INFILLING.safetensors TAKE[,TAKE...] [--steps N] [--spacing P] [--seed N]\n"
               "                   [--contacts real|on|off|self|stride-real|stride-self]\n"
               "       infill_real FEATURES_DIR INFILLING.safetensors TAKE[,TAKE...] --chain real|generated\n"
               "                   [--milestone-model MILESTONE_POSES.safetensors] [--steps N] [--seed N]\n"
               "                   [--root-smooth SIGMA] [--trajectory-model TRAJECTORY.safetensors\n"
               "                   [--trajectory-mix take-timing|take-course]]\n";
  return 2;
}

// Joint positions of pose rows (root frame) placed on roots (x, z, fx, fz rows); rotations
// from the forward and up vectors.
std::vector<GlobalPose> placed(const float* pose, const float* root, std::size_t n) {
  std::vector<GlobalPose> out(n);
  for (std::size_t t = 0; t < n; ++t) {
    Root r;
    r.position = {root[4 * t], root[4 * t + 1]};
    r.facing = Eigen::Vector2d(root[4 * t + 2], root[4 * t + 3]).normalized();
    for (int j = 0; j < kJoints; ++j) {
      const float* p = pose + t * kPoseDim + pose_offset(j, kPosePosition);
      out[t].position[static_cast<std::size_t>(j)] = from_root_frame(r, Eigen::Vector3d(p[0], p[1], p[2]));
      const float* f = pose + t * kPoseDim + pose_offset(j, kPoseForward);
      const float* u = pose + t * kPoseDim + pose_offset(j, kPoseUp);
      out[t].rotation[static_cast<std::size_t>(j)] =
          rotation_from_forward_up(dir_from_root_frame(r, Eigen::Vector3d(f[0], f[1], f[2])),
                                   dir_from_root_frame(r, Eigen::Vector3d(u[0], u[1], u[2])));
    }
  }
  return out;
}

// Frame i's slower foot's sliding (cm, added to `slide`) and whether the lower foot — the one
// foot_slide_cm follows, by the same `≤` — is the slower (1 added to `lower_is_slower`).
void slower_foot(const std::vector<GlobalPose>& g, std::size_t i, double& slide, double& lower_is_slower) {
  double v[2];
  for (int side = 0; side < 2; ++side) {
    const auto f = static_cast<std::size_t>(side == 0 ? kLeftFoot : kRightFoot);
    const Eigen::Vector3d d = g[i].position[f] - g[i - 1].position[f];
    v[side] = 100 * std::hypot(d.x(), d.z());
  }
  slide += std::min(v[0], v[1]);
  const int lower = g[i].position[kLeftFoot].y() <= g[i].position[kRightFoot].y() ? 0 : 1;
  lower_is_slower += v[lower] <= v[1 - lower] ? 1.0 : 0.0;
}

// A take of the features file if it is one of `wanted` (then taken off it): its first row, its
// frames, and which of them walk, judged on the whole real take (its standing height).
struct TakeRows {
  std::size_t first = 0, n = 0;
  std::vector<char> walks;
};
std::optional<TakeRows> wanted_take(const nlohmann::json& take, std::set<std::string>& wanted,
                                    const std::vector<float>& pose, const std::vector<float>& root) {
  if (!wanted.erase(take["name"].get<std::string>())) return std::nullopt;
  TakeRows t;
  t.first = take["first_row"].get<std::size_t>();
  t.n = take["frames"].get<std::size_t>();
  t.walks = walking_frames(placed(&pose[t.first * kPoseDim], &root[t.first * 4], t.n), kFps);
  return t;
}

// `course` walked with the timing of `timing` (same length, milestones every kSegment frames):
// within each segment, frame f lies where `course` has covered the fraction of its arc length
// that `timing` has covered by f. Facing from `course` at the same place. Segments that hardly
// move (under 5 cm either way) keep `course` as it is.
std::vector<Root> retimed(const std::vector<Root>& course, const std::vector<Root>& timing) {
  std::vector<Root> out = course;
  for (std::size_t s0 = 0; s0 + kSegment < course.size(); s0 += kSegment) {
    auto arcs = [&](const std::vector<Root>& r) {
      std::vector<double> a(kSegment + 1, 0.0);
      for (int f = 1; f <= kSegment; ++f)
        a[static_cast<std::size_t>(f)] = a[static_cast<std::size_t>(f - 1)] +
                                         (r[s0 + static_cast<std::size_t>(f)].position - r[s0 + static_cast<std::size_t>(f) - 1].position).norm();
      return a;
    };
    const std::vector<double> ac = arcs(course), at = arcs(timing);
    if (ac.back() < 0.05 || at.back() < 0.05) continue;
    for (int f = 1; f < kSegment; ++f) {
      const double want = at[static_cast<std::size_t>(f)] / at.back() * ac.back();
      const auto it = std::upper_bound(ac.begin(), ac.end(), want);
      const std::size_t j = std::clamp<std::size_t>(static_cast<std::size_t>(it - ac.begin()), 1, kSegment);
      const double len = ac[j] - ac[j - 1];
      const double u = len > 1e-9 ? std::clamp((want - ac[j - 1]) / len, 0.0, 1.0) : 0.0;
      out[s0 + static_cast<std::size_t>(f)] = blend_roots(course[s0 + j - 1], course[s0 + j], u);
    }
  }
  return out;
}

// --chain: the takes' frames infilled as `generate` infills a leg. Each take from its first
// window's first milestone on, milestones 60 frames apart for as long as a window starts 15
// frames before one, cut into legs of up to kMaxMilestones milestones; each leg has the take's
// roots, states (both ankle labels on, as the trajectory stage hands them), env and, per window,
// the object grid the features file holds. Milestone poses: the take's own (real) or sampled by
// the milestone-pose network from the take's start and goal poses and per-milestone conditions
// (generated, sample_milestone_poses). Then infill_motion: windows, the stride pass, the
// blending of overlapping windows, the smoothing and the ends' easing — everything `generate`
// does after its trajectory. Measured on the BVH clip (rotations as predicted, what `generate
// --raw` writes) over the frames that walk in the take.
int run_chain(const SafetensorsFile& frames, const SafetensorsFile& grids, const SafetensorsFile& windows,
              const StageNetwork& net, const StageNetwork* milestone_net, const StageNetwork* trajectory_net,
              std::set<std::string> wanted, const GenerateOptions& o, double root_smooth, double model_smooth,
              const std::string& mix, const std::string& src) {
  const std::vector<float> root = frames.at("root", src).to_float(), pose = frames.at("pose", src).to_float(),
                           state = frames.at("state", src).to_float(), env = frames.at("env", src).to_float(),
                           action = frames.at("actions", src).to_float();
  const std::vector<std::int64_t> take_of = frames.at("take", src).to_int();
  const std::vector<float> I = grids.at("I", "object_grids").to_float();
  const std::vector<std::int64_t> starts = windows.at("window_start", "infilling").to_int(),
                                  grid_index = windows.at("grid_index", "infilling").to_int();
  const nlohmann::json takes = nlohmann::json::parse(frames.metadata.at("takes"));
  auto row_of = [](const std::vector<float>& v, std::size_t row, int dim) {
    return Eigen::Map<const Eigen::VectorXf>(&v[row * static_cast<std::size_t>(dim)], dim).cast<double>().eval();
  };
  auto root_of = [&](std::size_t row) {
    Root q;
    q.position = {root[4 * row], root[4 * row + 1]};
    q.facing = Eigen::Vector2d(root[4 * row + 2], root[4 * row + 3]).normalized();
    return q;
  };
  double slide_bvh = 0, slide_joints = 0, slide_real = 0, slower_bvh = 0, lower_slower_bvh = 0, slower_real = 0,
         lower_slower_real = 0;
  std::size_t walked = 0, leg_count = 0;
  // --trajectory-model: the generated trajectory against the take's roots (smoothed as they
  // are given), over the walking frames: position (m) and speed (m/s) apart, rms; the mean
  // speeds; the angle (degrees) between facing and the direction of travel where the root
  // moves faster than kMovingSpeed.
  constexpr double kMovingSpeed = 0.3;
  double gap_position = 0, gap_facing = 0, gap_speed = 0, speed_gen = 0, speed_take = 0, crab_gen = 0, crab_take = 0;
  std::size_t moving_gen = 0, moving_take = 0;
  std::cout << "take                       legs  walking frames  sliding sampled  BVH, predicted  sliding real (cm/frame)\n";
  for (std::size_t k = 0; k < takes.size(); ++k) {
    const std::string name = takes[k]["name"];
    const std::optional<TakeRows> take_rows = wanted_take(takes[k], wanted, pose, root);
    if (!take_rows) continue;
    const std::size_t first = take_rows->first, n = take_rows->n;
    const std::vector<char>& walks = take_rows->walks;
    std::map<std::int64_t, std::size_t> window_at;  // window start row → window
    for (std::size_t w = 0; w < starts.size(); ++w)
      if (static_cast<std::size_t>(take_of[static_cast<std::size_t>(starts[w])]) == k) window_at[starts[w]] = w;
    if (window_at.empty()) continue;
    // Milestone rows and the window of each segment.
    const std::int64_t a0 = window_at.begin()->first + kInfillContext;
    std::vector<std::size_t> seg_window;
    while (window_at.count(a0 + kSegment * static_cast<std::int64_t>(seg_window.size()) - kInfillContext))
      seg_window.push_back(window_at.at(a0 + kSegment * static_cast<std::int64_t>(seg_window.size()) - kInfillContext));
    // The take's roots, or (--root-smooth) the same smoothed by a Gaussian: a path without the
    // steps' sway and surge, as the trajectory stage's; states from them.
    std::vector<Root> take_roots(n);
    std::vector<ActionWeights> take_actions(n);
    for (std::size_t f = 0; f < n; ++f) {
      take_roots[f] = root_of(first + f);
      for (int a = 0; a < kActions; ++a)
        take_actions[f][static_cast<std::size_t>(a)] = action[(first + f) * kActions + static_cast<std::size_t>(a)];
    }
    smooth_roots(take_roots, root_smooth);
    // The interaction's place, for the trajectory stage's relabelling of seated frames far from
    // it (interaction_reach): the root of the take's most seated or lying frame.
    std::size_t seated = 0;
    for (std::size_t f = 1; f < n; ++f)
      if (take_actions[f][kSit] + take_actions[f][kLie] > take_actions[seated][kSit] + take_actions[seated][kLie]) seated = f;
    const Eigen::Vector2d anchor = take_roots[seated].position;
    std::vector<Leg> legs;
    for (std::size_t s0 = 0; s0 < seg_window.size(); s0 += kMaxMilestones - 1) {
      const std::size_t segs = std::min<std::size_t>(kMaxMilestones - 1, seg_window.size() - s0);
      if (segs < 2) break;  // a leg has at least three milestones (kMinMilestones)
      Leg L;
      L.sample = static_cast<int>(k);
      L.index = static_cast<int>(legs.size());
      L.K = static_cast<int>(segs + 1);
      const auto m0 = static_cast<std::size_t>(a0) + s0 * kSegment;
      for (std::size_t f = 0; f <= segs * kSegment && !trajectory_net; ++f) {
        L.roots.push_back(take_roots[m0 + f - first]);
        L.actions.push_back(take_actions[m0 + f - first]);
        Vec st = row_of(state, m0 + f, kStateDim);
        if (root_smooth > 0) st.head(kWindowDim) = trajectory_window(take_roots, take_actions, m0 + f - first);
        st[kStateContacts + 3] = st[kStateContacts + 4] = 1.0;
        L.states.push_back(st);
        L.env.push_back(row_of(env, m0 + f, kEnvDim));
      }
      for (std::size_t q = 0; q < segs; ++q) {
        const auto g = static_cast<std::size_t>(grid_index[seg_window[s0 + q]]);
        L.window_grids.push_back(row_of(I, g, kObjectGridDim));
      }
      L.grid_start = L.window_grids.front();
      if (trajectory_net) {
        // The trajectory stage's inputs: the take's milestones with their states and env.
        for (std::size_t q = 0; q <= segs; ++q) {
          const std::size_t f = m0 + q * kSegment;
          L.milestones.push_back(take_roots[f - first]);
          Vec st = row_of(state, f, kStateDim);
          if (root_smooth > 0) st.head(kWindowDim) = trajectory_window(take_roots, take_actions, f - first);
          L.milestone_states.push_back(st);
          L.milestone_env.push_back(row_of(env, f, kEnvDim));
        }
        L.start = L.milestones.front();
        L.goal = L.milestones.back();
        L.anchor = anchor;
      }
      L.start_pose = row_of(pose, m0, kPoseDim);
      L.goal_pose = row_of(pose, m0 + segs * kSegment, kPoseDim);
      if (!milestone_net)
        for (std::size_t q = 0; q <= segs; ++q) L.milestone_poses.push_back(row_of(pose, m0 + q * kSegment, kPoseDim));
      legs.push_back(std::move(L));
    }
    if (legs.empty()) continue;
    const SceneFeatures no_scene;
    StageContext ctx{o, no_scene, nullptr};
    if (trajectory_net) {
      ctx.root_smoothing = model_smooth;  // as `generate` smooths for this infilling model
      complete_trajectories(*trajectory_net, legs, ctx);
      for (std::size_t l = 0; l < legs.size(); ++l) {
        Leg& L = legs[l];
        const std::size_t m0 = static_cast<std::size_t>(a0) + l * (kMaxMilestones - 1) * kSegment;
        if (!mix.empty()) {
          double side = 1.0;
          // --trajectory-mix: one trajectory's course walked with the other's timing, segment
          // by segment (the fraction of the segment's arc length covered at each frame).
          std::vector<Root> take_leg(take_roots.begin() + static_cast<std::ptrdiff_t>(m0 - first),
                                     take_roots.begin() + static_cast<std::ptrdiff_t>(m0 - first + L.roots.size()));
          const std::vector<Root>& course = mix == "take-timing" ? L.roots : take_leg;
          const std::vector<Root>& timing = mix == "take-timing" ? take_leg : L.roots;
          if (mix == "take-bent" || mix == "take-bent-turned") {
            // The take's roots bent sideways between its milestones by 10 cm at each segment's
            // middle (a half sine, to the left or right by segment), facing as the take's: does
            // any course other than the take's own cost as much as the stage's?
            std::mt19937 bend(static_cast<unsigned>(o.seed * 1000 + k * 10 + l));
            for (std::size_t f = 0; f < L.roots.size(); ++f) {
              if (f % kSegment == 0 && bend() % 2) side = -side;
              const Eigen::Vector2d& fw = take_leg[f].facing;
              L.roots[f] = take_leg[f];
              L.roots[f].position += side * 0.10 * std::sin(M_PI * static_cast<double>(f % kSegment) / kSegment) *
                                     Eigen::Vector2d(-fw.y(), fw.x());
            }
            // take-bent-turned: facing turned with the direction of travel where the take walks.
            if (mix == "take-bent-turned") {
              std::vector<Root> bent = L.roots;
              for (std::size_t f = 1; f + 1 < L.roots.size(); ++f) {
                const Eigen::Vector2d vt = take_leg[f + 1].position - take_leg[f - 1].position,
                                      vb = bent[f + 1].position - bent[f - 1].position;
                if (vt.norm() * kFps / 2 < kMovingSpeed) continue;
                const double turn = std::atan2(vb.y(), vb.x()) - std::atan2(vt.y(), vt.x());
                const Eigen::Vector2d& q = take_leg[f].facing;
                L.roots[f].facing = Eigen::Rotation2Dd(turn) * q;
              }
            }
          } else if (mix == "take-facing" || mix == "stage-facing") {
            // One trajectory's positions with the other's facing.
            for (std::size_t f = 0; f < L.roots.size(); ++f)
              if (mix == "take-facing") L.roots[f].facing = take_leg[f].facing;
              else L.roots[f].position = take_leg[f].position;
          } else {
            L.roots = retimed(course, timing);
          }
          L.states.clear();
          for (std::size_t f = 0; f < L.roots.size(); ++f)
            L.states.push_back(state_vector(trajectory_window(L.roots, L.actions, f), L.contacts[f]));
        }
        for (std::size_t f = 0; f < L.roots.size(); ++f) {
          // env is the take's on the same frame (no scene here to read it from).
          L.env.push_back(row_of(env, m0 + f, kEnvDim));
          const std::size_t t = m0 + f - first;
          if (f == 0 || !walks[t]) continue;
          const Root &g = L.roots[f], &r = take_roots[t];
          gap_position += (g.position - r.position).squaredNorm();
          const double turn = std::atan2(r.facing.x() * g.facing.y() - r.facing.y() * g.facing.x(), r.facing.dot(g.facing));
          gap_facing += turn * turn;
          const Eigen::Vector2d vg = (g.position - L.roots[f - 1].position) * kFps,
                                vr = (r.position - take_roots[t - 1].position) * kFps;
          gap_speed += (vg.norm() - vr.norm()) * (vg.norm() - vr.norm());
          speed_gen += vg.norm();
          speed_take += vr.norm();
          auto crab = [](const Eigen::Vector2d& v, const Root& q, double& sum, std::size_t& count) {
            if (v.norm() <= kMovingSpeed) return;
            sum += std::acos(std::clamp(v.normalized().dot(q.facing.normalized()), -1.0, 1.0)) * 180.0 / M_PI;
            ++count;
          };
          crab(vg, g, crab_gen, moving_gen);
          crab(vr, r, crab_take, moving_take);
        }
      }
    }
    if (milestone_net) sample_milestone_poses(*milestone_net, legs, ctx);
    infill_motion(net, legs, ctx);
    double sb = 0, sj = 0, sr = 0;
    std::size_t m = 0;
    for (std::size_t l = 0; l < legs.size(); ++l) {
      const Leg& L = legs[l];
      const std::size_t nf = L.roots.size(), m0 = static_cast<std::size_t>(a0) + l * (kMaxMilestones - 1) * kSegment;
      std::vector<float> xs, rs;
      for (std::size_t f = 0; f < nf; ++f) {
        for (int d = 0; d < kPoseDim; ++d) xs.push_back(static_cast<float>(L.poses[f][d]));
        rs.insert(rs.end(), {static_cast<float>(L.roots[f].position.x()), static_cast<float>(L.roots[f].position.y()),
                             static_cast<float>(L.roots[f].facing.x()), static_cast<float>(L.roots[f].facing.y())});
      }
      const std::vector<GlobalPose> gen = placed(xs.data(), rs.data(), nf);
      const std::vector<GlobalPose> gen_fk = forward_kinematics(clip_from_joints(gen, kFps, RotationFit::None));
      const std::vector<GlobalPose> real = placed(&pose[m0 * kPoseDim], &root[m0 * 4], nf);
      for (std::size_t i = 1; i < nf; ++i) {
        if (!walks[m0 - first + i]) continue;
        sb += foot_slide_cm(gen_fk, i);
        sj += foot_slide_cm(gen, i);
        sr += foot_slide_cm(real, i);
        slower_foot(gen_fk, i, slower_bvh, lower_slower_bvh);
        slower_foot(real, i, slower_real, lower_slower_real);
        ++m;
      }
    }
    std::cout << std::left << std::setw(24) << name << std::right << std::setw(7) << legs.size() << std::setw(16) << m
              << std::fixed << std::setprecision(3) << std::setw(17) << (m ? sj / m : 0.0) << std::setw(16)
              << (m ? sb / m : 0.0) << std::setw(14) << (m ? sr / m : 0.0) << "\n";
    slide_bvh += sb;
    slide_joints += sj;
    slide_real += sr;
    walked += m;
    leg_count += legs.size();
  }
  for (const std::string& s : wanted) std::cerr << "infill_real: " << s << ": no such take in " << src << "\n";
  const double per = walked ? 1.0 / static_cast<double>(walked) : 0.0;
  std::cout << std::left << std::setw(24) << "all" << std::right << std::setw(7) << leg_count << std::setw(16)
            << walked << std::fixed << std::setprecision(3) << std::setw(17) << slide_joints * per << std::setw(16)
            << slide_bvh * per << std::setw(14) << slide_real * per << "\n";
  std::cout << "the BVH's sliding split, walking frames: the slower foot slides " << slower_bvh * per
            << " cm/frame (real " << slower_real * per << "), the lower foot is the slower on "
            << std::setprecision(1) << 100 * lower_slower_bvh * per << " % (real " << 100 * lower_slower_real * per
            << " %)\n";
  if (trajectory_net)
    std::cout << "the trajectory stage's roots against the take's, walking frames: " << std::setprecision(3)
              << std::sqrt(gap_position * per) << " m and " << std::setprecision(1)
              << std::sqrt(gap_facing * per) * 180.0 / M_PI << " degrees apart (rms), speed " << std::setprecision(3)
              << speed_gen * per << " m/s (take "
              << speed_take * per << "), " << std::sqrt(gap_speed * per) << " m/s apart (rms); facing off the "
              << "direction of travel " << std::setprecision(1)
              << (moving_gen ? crab_gen / static_cast<double>(moving_gen) : 0.0) << " degrees (take "
              << (moving_take ? crab_take / static_cast<double>(moving_take) : 0.0) << ")\n";
  return wanted.empty() ? 0 : 1;
}

int run(int argc, char** argv) {
  std::vector<std::string> args(argv + 1, argv + argc), paths;
  int steps = 10;
  double spacing = 1.0;
  std::uint64_t seed = 1;
  std::string contacts_mode = "real";
  std::string chain, milestone_model = "models/milestone_poses.safetensors", trajectory_model, mix;
  double root_smooth = -1;  // -1: what the infilling model's own needs beyond the features'
  double trajectory_smooth = -1;  // -1: the infilling model's own
  for (std::size_t i = 0; i < args.size(); ++i) {
    if ((args[i] == "--steps" || args[i] == "--seed" || args[i] == "--contacts" || args[i] == "--spacing" ||
         args[i] == "--chain" || args[i] == "--milestone-model" || args[i] == "--root-smooth" ||
         args[i] == "--trajectory-model" || args[i] == "--trajectory-mix" || args[i] == "--trajectory-smooth") &&
        i + 1 < args.size()) {
      const std::string k = args[i], v = args[++i];
      if (k == "--chain") {
        if (v != "real" && v != "generated") return usage();
        chain = v;
      }
      if (k == "--milestone-model") milestone_model = v;
      if (k == "--trajectory-model") trajectory_model = v;
      if (k == "--trajectory-smooth") {
        trajectory_smooth = std::atof(v.c_str());
        if (trajectory_smooth < 0) return usage();
      }
      if (k == "--trajectory-mix") {
        if (v != "take-timing" && v != "take-course" && v != "take-facing" && v != "stage-facing" && v != "take-bent" &&
            v != "take-bent-turned")
          return usage();
        mix = v;
      }
      if (k == "--root-smooth") {
        root_smooth = std::atof(v.c_str());
        if (root_smooth < 0) return usage();
      }
      if (k == "--steps") steps = std::atoi(v.c_str());
      if (k == "--spacing") spacing = std::atof(v.c_str());
      if (k == "--seed") seed = std::strtoull(v.c_str(), nullptr, 10);
      if (k == "--contacts") {
        if (v != "real" && v != "on" && v != "off" && v != "self" && v != "stride-real" && v != "stride-self") return usage();
        contacts_mode = v;
      }
    } else if (!args[i].empty() && args[i][0] == '-') {
      return usage();
    } else {
      paths.push_back(args[i]);
    }
  }
  if ((root_smooth >= 0 || !trajectory_model.empty()) && chain.empty()) return usage();
  if (!mix.empty() && trajectory_model.empty()) return usage();
  if (paths.size() != 3 || steps < 1 || !(spacing >= 1.0 && spacing <= 8.0)) return usage();
  const fs::path features = paths[0];
  std::set<std::string> wanted;
  {
    std::stringstream ss(paths[2]);
    for (std::string s; std::getline(ss, s, ',');)
      if (!s.empty()) wanted.insert(s);
  }
  const SafetensorsFile frames = read_safetensors(features / "frames.safetensors");
  const SafetensorsFile windows = read_safetensors(features / "infilling.safetensors");
  const SafetensorsFile grids = read_safetensors(features / "object_grids.safetensors");
  const std::string src = (features / "frames.safetensors").string();
  const StageNetwork net = StageNetwork::load(paths[1]);

  GenerateOptions o;
  o.seed = seed;
  o.threads = 0;
  if (!chain.empty()) {
    if (contacts_mode != "real" || spacing != 1.0) return usage();
    // The model's smoothing (root_smoothing_of), less what the features file has already had
    // (its `root_smoothing`, `waymark dataset build --root-smoothing`): none again.
    const double model_smooth = trajectory_smooth >= 0 ? trajectory_smooth : root_smoothing_of(net, paths[1]);
    const auto had = frames.metadata.find("root_smoothing");
    const double features_smooth = had == frames.metadata.end() ? 0.0 : std::atof(had->second.c_str());
    if (root_smooth < 0) root_smooth = features_smooth > 0 ? 0.0 : model_smooth;
    o.steps = steps;
    const std::optional<StageNetwork> milestone_net =
        chain == "generated" ? std::optional<StageNetwork>(StageNetwork::load(milestone_model)) : std::nullopt;
    const std::optional<StageNetwork> trajectory_net =
        trajectory_model.empty() ? std::nullopt : std::optional<StageNetwork>(StageNetwork::load(trajectory_model));
    return run_chain(frames, grids, windows, net, milestone_net ? &*milestone_net : nullptr,
                     trajectory_net ? &*trajectory_net : nullptr, wanted, o, root_smooth, model_smooth, mix, src);
  }
  const std::vector<float> root = frames.at("root", src).to_float(), pose = frames.at("pose", src).to_float(),
                           state = frames.at("state", src).to_float(), env = frames.at("env", src).to_float();
  const std::vector<std::int64_t> take_of = frames.at("take", src).to_int();
  const std::vector<float> I = grids.at("I", "object_grids").to_float();
  const std::vector<std::int64_t> starts = windows.at("window_start", "infilling").to_int(),
                                  grid_index = windows.at("grid_index", "infilling").to_int();
  const nlohmann::json takes = nlohmann::json::parse(frames.metadata.at("takes"));
  double slide_gen = 0, slide_real = 0, slide_fk = 0, slide_fit = 0;
  // The legs' proportions: a loss on the feet alone can move ankles off their shins.
  double shin_gen = 0, shin_real = 0;
  // Frame-to-frame jitter of the ankles and feet (cm off the midpoint of their neighbouring
  // frames), sampled and real, and the sampled sliding once a 5-frame average has taken it out.
  double jitter_gen = 0, jitter_real = 0, slide_smoothed = 0;
  std::size_t shins = 0;
  // Feet apart in height on walking frames (ankles, cm), sampled and real; the draws' spread.
  double lift_gen = 0, lift_real = 0, draw_gap = 0, take_gap = 0;
  // The slower foot's sliding and the frames whose lower foot is the slower: BVH clip, takes.
  double slower_fk = 0, slower_real = 0, lower_slower_fk = 0, lower_slower_real = 0;
  std::size_t gap_frames = 0;
  const std::vector<int> sweep_t = {0, 25, 50, 100, 200, 400, 700, 999};
  std::vector<double> sweep_err(sweep_t.size(), 0.0);
  int sweep_windows = 0;
  GenerateOptions o2 = o;
  o2.seed = seed + 1;
  std::size_t walked = 0, used_windows = 0;
  std::cout << "take                    windows  walking frames  sliding sampled  BVH, predicted     BVH, fitted  sliding real (cm/frame)\n";
  for (std::size_t k = 0; k < takes.size(); ++k) {
    const std::string name = takes[k]["name"];
    const std::optional<TakeRows> take_rows = wanted_take(takes[k], wanted, pose, root);
    if (!take_rows) continue;
    const std::size_t first = take_rows->first;
    const std::vector<char>& walks = take_rows->walks;
    std::vector<std::size_t> mine;
    for (std::size_t w = 0; w < starts.size(); ++w)
      if (static_cast<std::size_t>(take_of[static_cast<std::size_t>(starts[w])]) == k) mine.push_back(w);
    if (mine.empty()) continue;
    const int W = static_cast<int>(mine.size());
    const int last = kInfillWindow - 1 - kInfillContext;
    std::vector<Vec> pose_first, pose_last, grid, frame;
    std::vector<std::uint64_t> ids;
    RowMatrix fixed = RowMatrix::Zero(W * kInfillWindow, kPoseDim), mask = fixed;
    auto pose_row = [&](std::size_t row) {
      return Eigen::Map<const Eigen::VectorXf>(&pose[row * kPoseDim], kPoseDim).cast<double>().eval();
    };
    for (int w = 0; w < W; ++w) {
      const auto s = static_cast<std::size_t>(starts[mine[static_cast<std::size_t>(w)]]);
      ids.push_back(stream_id(static_cast<int>(mine[static_cast<std::size_t>(w)]), kInfillingStream, 0));
      pose_first.push_back(pose_row(s + kInfillContext));
      pose_last.push_back(pose_row(s + static_cast<std::size_t>(last)));
      const auto g = static_cast<std::size_t>(grid_index[mine[static_cast<std::size_t>(w)]]);
      grid.push_back(Eigen::Map<const Eigen::VectorXf>(&I[g * kObjectGridDim], kObjectGridDim).cast<double>());
      for (int i = 0; i < kInfillWindow; ++i) {
        const std::size_t u = s + static_cast<std::size_t>(i);
        Vec st = Eigen::Map<const Eigen::VectorXf>(&state[u * kStateDim], kStateDim).cast<double>();
        // A first draw for self and stride-self reads both ankles on, as the trajectory stage hands them.
        if (contacts_mode == "on" || contacts_mode == "self" || contacts_mode == "stride-self")
          st[kStateContacts + 3] = st[kStateContacts + 4] = 1.0;
        if (contacts_mode == "off") st[kStateContacts + 3] = st[kStateContacts + 4] = 0.0;
        frame.push_back(concat(st, Eigen::Map<const Eigen::VectorXf>(&env[u * kEnvDim], kEnvDim).cast<double>()));
      }
      fixed.row(w * kInfillWindow + kInfillContext) = pose_first.back().cast<float>().transpose();
      fixed.row(w * kInfillWindow + last) = pose_last.back().cast<float>().transpose();
      mask.row(w * kInfillWindow + kInfillContext).setOnes();
      mask.row(w * kInfillWindow + last).setOnes();
    }
    Conditions c;
    c.prefix = {rows_of(pose_first, kPoseDim), rows_of(pose_last, kPoseDim), rows_of(grid, kObjectGridValues)};
    c.frame = rows_of(frame, kFrameCondDim);
    if (contacts_mode == "stride-real" || contacts_mode == "stride-self") {
      RowMatrix x1;
      if (contacts_mode == "stride-self") x1 = sample_inpainted(net, c, W, kInfillWindow, nullptr, ids, fixed, mask, o, steps, spacing);
      for (int w = 0; w < W; ++w) {
        const auto s0 = static_cast<std::size_t>(starts[mine[static_cast<std::size_t>(w)]]);
        std::vector<float> xs(static_cast<std::size_t>(kInfillWindow) * kPoseDim);
        for (int i = 0; i < kInfillWindow; ++i)
          for (int d = 0; d < kPoseDim; ++d)
            xs[static_cast<std::size_t>(i) * kPoseDim + static_cast<std::size_t>(d)] =
                contacts_mode == "stride-self" ? x1(w * kInfillWindow + i, d)
                                               : pose[(s0 + static_cast<std::size_t>(i)) * kPoseDim + static_cast<std::size_t>(d)];
        std::vector<Vec> rows;
        std::vector<Root> roots;
        for (int i = 0; i < kInfillWindow; ++i) {
          const auto iu = static_cast<std::size_t>(i);
          rows.push_back(Eigen::Map<const Eigen::VectorXf>(&xs[iu * kPoseDim], kPoseDim).cast<double>());
          const float* r = &root[(s0 + iu) * 4];
          Root q;
          q.position = {r[0], r[1]};
          q.facing = Eigen::Vector2d(r[2], r[3]).normalized();
          roots.push_back(q);
        }
        const auto lab = stride_ankle_labels(rows, roots, kFps);
        for (int i = 0; i < kInfillWindow; ++i)
          for (int side = 0; side < 2; ++side)
            frame[static_cast<std::size_t>(w * kInfillWindow + i)][kStateContacts + 3 + side] =
                lab[static_cast<std::size_t>(i)][static_cast<std::size_t>(side)];
      }
      c.frame = rows_of(frame, kFrameCondDim);
    }
    if (contacts_mode == "self") {
      // A first pass with both ankles on, then each ankle's label from that pass's own foot by
      // the data's rule (contacts_at: low and slow), over the floor.
      const RowMatrix x1 = sample_inpainted(net, c, W, kInfillWindow, nullptr, ids, fixed, mask, o, steps, spacing);
      const auto floor_distance = [](const Eigen::Vector3d& p) { return std::max(0.0, p.y()); };
      for (int w = 0; w < W; ++w) {
        const auto s0 = static_cast<std::size_t>(starts[mine[static_cast<std::size_t>(w)]]);
        std::vector<float> xs(static_cast<std::size_t>(kInfillWindow) * kPoseDim);
        for (int i = 0; i < kInfillWindow; ++i)
          for (int d = 0; d < kPoseDim; ++d)
            xs[static_cast<std::size_t>(i) * kPoseDim + static_cast<std::size_t>(d)] = x1(w * kInfillWindow + i, d);
        const std::vector<GlobalPose> g = placed(xs.data(), &root[s0 * 4], kInfillWindow);
        for (int i = 0; i < kInfillWindow; ++i) {
          const auto on = contacts_at(g, static_cast<std::size_t>(i), kFps, floor_distance);
          for (int side = 0; side < 2; ++side)
            frame[static_cast<std::size_t>(w * kInfillWindow + i)][kStateContacts + 3 + side] = on[3 + static_cast<std::size_t>(side)];
        }
      }
      c.frame = rows_of(frame, kFrameCondDim);
    }
    const RowMatrix x = sample_inpainted(net, c, W, kInfillWindow, nullptr, ids, fixed, mask, o, steps, spacing);
    const RowMatrix x2 = sample_inpainted(net, c, W, kInfillWindow, nullptr, ids, fixed, mask, o2, steps, spacing);
    {
      RowMatrix x0(W * kInfillWindow, kPoseDim);
      for (int w = 0; w < W; ++w) {
        const auto s0 = static_cast<std::size_t>(starts[mine[static_cast<std::size_t>(w)]]);
        for (int i = 0; i < kInfillWindow; ++i)
          x0.row(w * kInfillWindow + i) =
              Eigen::Map<const Eigen::RowVectorXf>(&pose[(s0 + static_cast<std::size_t>(i)) * kPoseDim], kPoseDim);
      }
      const RowMatrix x0n = net.normalization().normalize(x0);
      const EncodedConditions enc = net.encode(c, W, kInfillWindow, 0);
      const NoiseSchedule sched = NoiseSchedule::cosine(net.architecture().train_steps);
      std::mt19937 gen(static_cast<unsigned>(seed));
      std::normal_distribution<float> nd;
      RowMatrix eps(x0n.rows(), x0n.cols());
      for (Eigen::Index r = 0; r < eps.rows(); ++r)
        for (Eigen::Index q = 0; q < eps.cols(); ++q) eps(r, q) = nd(gen);
      const RowMatrix zero = RowMatrix::Zero(x0n.rows(), x0n.cols());
      for (std::size_t q = 0; q < sweep_t.size(); ++q) {
        const double ab = sched.alpha_bar[static_cast<std::size_t>(sweep_t[q])];
        const RowMatrix xt = static_cast<float>(std::sqrt(ab)) * x0n + static_cast<float>(std::sqrt(1 - ab)) * eps;
        const RowMatrix pred = net.forward(xt, zero, std::vector<int>(static_cast<std::size_t>(W), sweep_t[q]), W,
                                           kInfillWindow, nullptr, &enc, 0);
        for (int w = 0; w < W; ++w)
          sweep_err[q] += (pred.middleRows(w * kInfillWindow + kInfillContext + 1, last - kInfillContext - 1) -
                           x0n.middleRows(w * kInfillWindow + kInfillContext + 1, last - kInfillContext - 1))
                              .cwiseAbs()
                              .mean();
      }
      sweep_windows += W;
    }
    double sg = 0, sr = 0, sk = 0, sf = 0;
    std::size_t m = 0;
    for (int w = 0; w < W; ++w) {
      const auto s = static_cast<std::size_t>(starts[mine[static_cast<std::size_t>(w)]]);
      std::vector<float> xs(static_cast<std::size_t>(kInfillWindow) * kPoseDim);
      for (int i = 0; i < kInfillWindow; ++i)
        for (int d = 0; d < kPoseDim; ++d) xs[static_cast<std::size_t>(i) * kPoseDim + static_cast<std::size_t>(d)] = x(w * kInfillWindow + i, d);
      const std::vector<GlobalPose> gen = placed(xs.data(), &root[s * 4], kInfillWindow);
      const std::vector<GlobalPose> gen_fk = forward_kinematics(clip_from_joints(gen, kFps, RotationFit::None));
      const std::vector<GlobalPose> gen_fit = forward_kinematics(clip_from_joints(gen, kFps, RotationFit::Legs));
      const std::vector<GlobalPose> real = placed(&pose[s * kPoseDim], &root[s * 4], kInfillWindow);
      std::vector<GlobalPose> gen_smooth = gen;
      for (std::size_t i = 0; i < gen.size(); ++i)
        for (std::size_t j = 0; j < kJoints; ++j) {
          Eigen::Vector3d sum = Eigen::Vector3d::Zero();
          const std::size_t lo = i < 2 ? 0 : i - 2, hi = std::min(gen.size() - 1, i + 2);
          for (std::size_t q = lo; q <= hi; ++q) sum += gen[q].position[j];
          gen_smooth[i].position[j] = sum / static_cast<double>(hi - lo + 1);
        }
      // Frames kInfillContext + 1 … last (those measured below) have a neighbour on each side.
      auto jitter = [](const std::vector<GlobalPose>& g, std::size_t i) {
        double sum = 0;
        for (int j : {kLeftAnkle, kLeftFoot, kRightAnkle, kRightFoot}) {
          const auto ju = static_cast<std::size_t>(j);
          sum += 100 * (g[i].position[ju] - 0.5 * (g[i - 1].position[ju] + g[i + 1].position[ju])).norm();
        }
        return sum / 4;
      };
      for (int i = kInfillContext + 1; i < last; ++i)
        for (int j = 0; j < kJoints; ++j)
          for (int d = 0; d < 3; ++d) {
            const int col = pose_offset(j, kPosePosition + d), row = w * kInfillWindow + i;
            draw_gap += std::abs(x(row, col) - x2(row, col));
            take_gap += std::abs(x(row, col) - pose[(s + static_cast<std::size_t>(i)) * kPoseDim + static_cast<std::size_t>(col)]);
            ++gap_frames;
          }
      for (int i = 0; i < kInfillWindow; ++i)
        for (auto [kn, an] : {std::pair{kLeftKnee, kLeftAnkle}, std::pair{kRightKnee, kRightAnkle}}) {
          const auto ku = static_cast<std::size_t>(kn), au = static_cast<std::size_t>(an), iu = static_cast<std::size_t>(i);
          shin_gen += (gen[iu].position[au] - gen[iu].position[ku]).norm();
          shin_real += (real[iu].position[au] - real[iu].position[ku]).norm();
          ++shins;
        }
      for (int i = kInfillContext + 1; i <= last; ++i) {
        const std::size_t f = s - first + static_cast<std::size_t>(i);
        if (!walks[f]) continue;
        sg += foot_slide_cm(gen, static_cast<std::size_t>(i));
        sr += foot_slide_cm(real, static_cast<std::size_t>(i));
        sk += foot_slide_cm(gen_fk, static_cast<std::size_t>(i));
        sf += foot_slide_cm(gen_fit, static_cast<std::size_t>(i));
        const auto iu = static_cast<std::size_t>(i);
        slide_smoothed += foot_slide_cm(gen_smooth, iu);
        jitter_gen += jitter(gen, iu);
        jitter_real += jitter(real, iu);
        lift_gen += std::abs(gen[iu].position[kLeftAnkle].y() - gen[iu].position[kRightAnkle].y());
        lift_real += std::abs(real[iu].position[kLeftAnkle].y() - real[iu].position[kRightAnkle].y());
        slower_foot(gen_fk, iu, slower_fk, lower_slower_fk);
        slower_foot(real, iu, slower_real, lower_slower_real);
        ++m;
      }
    }
    std::cout << std::left << std::setw(24) << name << std::right << std::setw(7) << W << std::setw(16) << m
              << std::fixed << std::setprecision(3) << std::setw(17) << (m ? sg / m : 0.0) << std::setw(16)
              << (m ? sk / m : 0.0) << std::setw(16) << (m ? sf / m : 0.0) << std::setw(14) << (m ? sr / m : 0.0)
              << "\n";
    slide_fk += sk;
    slide_fit += sf;
    slide_gen += sg;
    slide_real += sr;
    walked += m;
    used_windows += static_cast<std::size_t>(W);
  }
  for (const std::string& s : wanted) std::cerr << "infill_real: " << s << ": no such take in " << src << "\n";
  std::cout << std::left << std::setw(24) << "all" << std::right << std::setw(7) << used_windows << std::setw(16)
            << walked << std::fixed << std::setprecision(3) << std::setw(17)
            << (walked ? slide_gen / static_cast<double>(walked) : 0.0) << std::setw(16)
            << (walked ? slide_fk / static_cast<double>(walked) : 0.0) << std::setw(16)
            << (walked ? slide_fit / static_cast<double>(walked) : 0.0) << std::setw(14)
            << (walked ? slide_real / static_cast<double>(walked) : 0.0) << "\n";
  const double per_walked = walked ? 1.0 / static_cast<double>(walked) : 0.0;
  std::cout << "ankles and feet off the midpoint of their neighbouring frames, walking frames: sampled "
            << std::setprecision(2) << jitter_gen * per_walked << " cm, real " << jitter_real * per_walked
            << " cm; the sampled joints' sliding after a 5-frame average: " << std::setprecision(3)
            << slide_smoothed * per_walked << " cm/frame\n";
  std::cout << "shin (knee to ankle), mean over every window frame: sampled " << std::setprecision(1)
            << (shins ? 100 * shin_gen / static_cast<double>(shins) : 0.0) << " cm, real "
            << (shins ? 100 * shin_real / static_cast<double>(shins) : 0.0) << " cm\n";
  std::cout << "ankles apart in height, walking frames: sampled " << std::setprecision(2)
            << (walked ? 100 * lift_gen / static_cast<double>(walked) : 0.0) << " cm, real "
            << (walked ? 100 * lift_real / static_cast<double>(walked) : 0.0) << " cm\n";
  std::cout << "the BVH's sliding split, walking frames: the slower foot slides " << std::setprecision(3)
            << slower_fk * per_walked << " cm/frame (real " << slower_real * per_walked
            << "), the lower foot is the slower on " << std::setprecision(1) << 100 * lower_slower_fk * per_walked
            << " % (real " << 100 * lower_slower_real * per_walked << " %)\n";
  std::cout << "joints between the milestones: a second draw " << std::setprecision(2)
            << (gap_frames ? 100 * draw_gap / static_cast<double>(gap_frames) : 0.0)
            << " cm from the first, the take "
            << (gap_frames ? 100 * take_gap / static_cast<double>(gap_frames) : 0.0) << " cm (mean per coordinate)\n";
  std::cout << "x̂₀ error (L1, normalized) given the take noised to t:" << std::setprecision(4);
  for (std::size_t k = 0; k < sweep_t.size(); ++k)
    std::cout << " " << sweep_t[k] << ": " << (sweep_windows ? sweep_err[k] / sweep_windows : 0.0);
  std::cout << "\n";
  return wanted.empty() ? 0 : 1;
}

}  // namespace
}  // namespace waymark

int main(int argc, char** argv) {
  try {
    return waymark::run(argc, argv);
  } catch (const std::exception& e) {
    std::cerr << "infill_real: " << e.what() << "\n";
    return 1;
  }
}
