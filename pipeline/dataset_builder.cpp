#include "pipeline/dataset_builder.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <sstream>

#include "core/atomic_file.h"
#include "core/error.h"
#include "core/hash.h"
#include "core/packed_columns.h"
#include "core/parallel.h"
#include "core/safetensors.h"
#include "core/smoothing.h"
#include "diffusion/rng.h"
#include "motion/dataset.h"
#include "motion/metrics.h"
#include "motion/representation.h"
#include "motion/stage_layout.h"
#include "scene/features.h"
#include "scene/mesh_checks.h"
#include "scene/mesh_io.h"
#include "scene/voxelize.h"

namespace waymark {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

// Per-take features, computed independently (in parallel) and concatenated in take order.
struct TakeFeatures {
  std::string name;
  std::string skip_reason;
  std::size_t frames = 0;
  std::vector<float> root, pose, state, env, actions;  // row-major per frame
  // Object grids I, keyed by local frame index of the reference root.
  std::map<int, std::vector<float>> grids;
  // Samples with take-local frame indices.
  std::vector<std::pair<int, int>> goal_pose;  // (frame, action)
  struct Sequence {
    std::vector<int> frames;  // milestone frames
    int phase;                // 0 approach, 1 leave
  };
  std::vector<Sequence> sequences;
  std::vector<int> segments;        // start frames of 61-frame trajectory segments
  std::vector<int> windows;         // start frames of 91-frame infilling windows
  std::vector<float> milestone_x;   // per sequence: 19 × 134, zero padded
  std::vector<float> trajectory_x;  // per segment: 61 × 134
};

FloorFrame frame_of(const Root& r) { return {r.position, r.facing}; }

// A number as the metadata holds it (root_smoothing "8", "7.5"; bend "0.08").
std::string number_text(double sigma) {
  std::ostringstream s;
  s << sigma;
  return s.str();
}

// The bend augmentation's offsets are white noise smoothed by a Gaussian of this many frames
// (then scaled to the asked rms over the take): about a second from one bend to the next.
constexpr double kBendSigma = 20.0;

// Roots moved by smooth random offsets (DatasetBuildOptions::bent_copies): sideways and along
// each root's facing by `metres` rms, facing turned by `degrees` rms; a pure function of `seed`.
void bend_roots(std::vector<Root>& roots, double metres, double degrees, std::uint64_t seed) {
  const std::size_t n = roots.size();
  if (n < 3) return;
  std::vector<Eigen::Vector3d> w(n);
  for (std::size_t i = 0; i < n; ++i)
    for (int c = 0; c < 3; ++c) w[i][c] = counter_normal(seed, static_cast<std::uint64_t>(c), i);
  gaussian_smooth<Eigen::Vector3d>(
      n, [&](std::size_t i) { return w[i]; }, [&](std::size_t i, const Eigen::Vector3d& v) { w[i] = v; }, kBendSigma,
      static_cast<int>(3 * kBendSigma));
  Eigen::Vector3d ms = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& v : w) ms += v.cwiseProduct(v);
  const Eigen::Vector3d scale = (ms / static_cast<double>(n)).cwiseSqrt().cwiseMax(1e-12).cwiseInverse();
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d u = w[i].cwiseProduct(scale);
    Root& r = roots[i];
    const Eigen::Vector2d right(r.facing.y(), -r.facing.x());
    r.position += metres * (u.x() * right + u.y() * r.facing);
    r.facing = Eigen::Rotation2Dd(degrees * M_PI / 180.0 * u.z()) * r.facing;
  }
}

// The name of a take's copy: NAME, NAME~mirrored, NAME~bent1, NAME~mirrored~bent1, …
std::string copy_name(const std::string& take, bool mirror, int bent) {
  return take + (mirror ? kMirroredTakeSuffix : "") + (bent > 0 ? kBentTakeSuffix + std::to_string(bent) : "");
}

void append(std::vector<float>& out, const Eigen::VectorXd& v) {
  for (Eigen::Index i = 0; i < v.size(); ++i) out.push_back(static_cast<float>(v[i]));
}

// `mirror`: the take reflected in x = 0 (body, object and all), named with
// kMirroredTakeSuffix; actions, valid ranges and the goal frame are the take's own. `bent` > 0:
// the roots of bent copy number `bent` (bend_roots), named with kBentTakeSuffix.
TakeFeatures compute_take(const Take& take, const std::map<fs::path, std::pair<TriangleMesh, bool>>& meshes,
                          const DatasetBuildOptions& opt, bool mirror, int bent) {
  TakeFeatures tf;
  tf.name = copy_name(take.name, mirror, bent);
  if (!take.object || take.object->mesh.empty()) {
    tf.skip_reason = "no object mesh";
    return tf;
  }
  const std::size_t n = take.clip.frames.size();
  if (n < static_cast<std::size_t>(2 * kSegment + 1)) {
    tf.skip_reason = "shorter than two milestones (" + std::to_string(n) + " frames)";
    return tf;
  }
  const TakeObject& o = *take.object;
  const auto& [local, solid] = meshes.at(o.mesh);
  TriangleMesh object = transformed(local, o.rotation.toRotationMatrix(), o.scale, o.position);
  if (mirror) object = transformed(object, Eigen::Matrix3d::Identity(), Eigen::Vector3d(-1, 1, 1), Eigen::Vector3d::Zero());
  const Aabb3 box = bounds(object);

  // The object's distance field (contacts, I) as generation computes it; a 5 cm grid with
  // room for the 2 m sensor around every root for env.
  const DistanceField df = object_distance_field(object, solid, 0.0, 1);
  std::vector<GlobalPose> poses = forward_kinematics(take.clip);
  if (mirror)
    for (GlobalPose& p : poses) p = mirrored(p);
  std::vector<Root> roots = roots_of(poses);
  if (opt.root_smoothing > 0) smooth_roots(roots, opt.root_smoothing);
  if (bent > 0) {
    const std::string key = copy_name(take.name, mirror, bent);
    bend_roots(roots, opt.bend, opt.bend_yaw, std::stoull(fnv1a_hex_of_text(key), nullptr, 16));
  }

  auto distance = [&](const Eigen::Vector3d& p) { return std::min(df.at(p), p.y()); };
  tf.frames = n;
  for (std::size_t t = 0; t < n; ++t) {
    const Root& r = roots[t];
    tf.root.insert(tf.root.end(), {static_cast<float>(r.position.x()), static_cast<float>(r.position.y()),
                                   static_cast<float>(r.facing.x()), static_cast<float>(r.facing.y())});
    append(tf.pose, pose_vector(poses, roots, t, take.clip.fps));
    append(tf.state,
           state_vector(trajectory_window(roots, take.actions, t), contacts_at(poses, t, take.clip.fps, distance)));
    for (double a : take.actions[t]) tf.actions.push_back(static_cast<float>(a));
  }
  {
    // env: only the object is in these scenes, so only frames within reach of it can see
    // anything; the others are exactly zero and skip the lookups.
    const OccupancyGrid coarse = voxelize({{&object, solid}}, grid_around(box, 0.05, 0.5, 2.2), 1);
    tf.env.assign(n * kEnvDim, 0.0f);
    for (std::size_t t = 0; t < n; ++t) {
      const Eigen::Vector2d c(0.5 * (box.min.x() + box.max.x()), 0.5 * (box.min.z() + box.max.z()));
      const double reach = 2.35 + 0.5 * std::hypot(box.max.x() - box.min.x(), box.max.z() - box.min.z());
      if ((roots[t].position - c).norm() > reach) continue;
      Eigen::VectorXd e = cylinder_sensor(coarse, frame_of(roots[t]));
      for (int k = 0; k < kEnvDim; ++k) tf.env[t * kEnvDim + static_cast<std::size_t>(k)] = static_cast<float>(e[k]);
    }
  }
  auto grid_at = [&](int t) {
    if (!tf.grids.count(t)) {
      Eigen::VectorXd g = object_grid_feature(object, df, frame_of(roots[static_cast<std::size_t>(t)]));
      std::vector<float> v;
      append(v, g);
      tf.grids[t] = std::move(v);
    }
  };

  // Valid span: the union of the valid ranges (SAMP has one per take).
  int vb = static_cast<int>(n), ve = 0;
  for (const auto& [a, b] : take.valid) {
    vb = std::min(vb, a);
    ve = std::max(ve, b);
  }
  if (ve - vb < 2 * kSegment + 1) {
    tf.skip_reason = "valid range shorter than two milestones";
    return tf;
  }
  std::optional<std::size_t> inter = interaction_frame(take.actions);
  int g = take.goal_frame >= 0 ? take.goal_frame : (inter ? static_cast<int>(*inter) : -1);
  if (g < vb || g >= ve) {
    tf.skip_reason = "no interaction frame inside the valid range";
    return tf;
  }

  // Goal poses: interaction runs (sit + lie >= 0.5) without their first and last quarter.
  for (int t = vb; t < ve;) {
    auto w = [&](int f) {
      return take.actions[static_cast<std::size_t>(f)][kSit] + take.actions[static_cast<std::size_t>(f)][kLie];
    };
    if (w(t) < 0.5) {
      ++t;
      continue;
    }
    int e = t;
    while (e < ve && w(e) >= 0.5) ++e;
    const int len = e - t, a = t + len / 4, b = e - len / 4;
    for (int f = a; f < b; f += opt.goal_pose_stride) {
      const ActionWeights& aw = take.actions[static_cast<std::size_t>(f)];
      tf.goal_pose.emplace_back(f, aw[kLie] > aw[kSit] ? kLie : kSit);
      grid_at(f);
    }
    t = e;
  }

  // Milestone sequences: approach (ending at g) and leave (starting at g), K = 3..19.
  std::vector<int> seg_starts;
  for (int k = kMinMilestones; k <= kMaxMilestones; ++k) {
    const int s = g - kSegment * (k - 1);
    if (s >= vb) {
      TakeFeatures::Sequence q{{}, 0};
      for (int i = 0; i < k; ++i) q.frames.push_back(s + kSegment * i);
      tf.sequences.push_back(q);
    }
    const int e = g + kSegment * (k - 1);
    if (e < ve) {
      TakeFeatures::Sequence q{{}, 1};
      for (int i = 0; i < k; ++i) q.frames.push_back(g + kSegment * i);
      tf.sequences.push_back(q);
    }
  }
  for (const auto& q : tf.sequences) {
    const Root& start = roots[static_cast<std::size_t>(q.frames.front())];
    const Root& goal = roots[static_cast<std::size_t>(q.frames.back())];
    grid_at(q.frames.front());
    grid_at(q.frames.back());
    for (int i = 0; i < kMaxMilestones; ++i) {
      if (i >= static_cast<int>(q.frames.size())) {
        tf.milestone_x.insert(tf.milestone_x.end(), kMilestoneDim, 0.0f);
        continue;
      }
      const std::size_t t = static_cast<std::size_t>(q.frames[static_cast<std::size_t>(i)]);
      const Root& prev = roots[static_cast<std::size_t>(q.frames[static_cast<std::size_t>(std::max(0, i - 1))])];
      Eigen::Map<const Eigen::VectorXf> st(tf.state.data() + t * kStateDim, kStateDim);
      append(tf.milestone_x, milestone_point(roots[t], prev, start, goal, st.cast<double>()));
    }
    for (std::size_t i = 0; i + 1 < q.frames.size(); ++i) seg_starts.push_back(q.frames[i]);
  }
  std::sort(seg_starts.begin(), seg_starts.end());
  seg_starts.erase(std::unique(seg_starts.begin(), seg_starts.end()), seg_starts.end());
  for (int a : seg_starts) {
    tf.segments.push_back(a);
    grid_at(a);
    const Root& s = roots[static_cast<std::size_t>(a)];
    const Root& e = roots[static_cast<std::size_t>(a + kSegment)];
    for (int t = a; t <= a + kSegment; ++t) {
      Eigen::Map<const Eigen::VectorXf> st(tf.state.data() + static_cast<std::size_t>(t) * kStateDim, kStateDim);
      append(tf.trajectory_x,
             milestone_point(roots[static_cast<std::size_t>(t)], roots[static_cast<std::size_t>(std::max(a, t - 1))], s,
                             e, st.cast<double>()));
    }
  }
  for (int w = vb; w + kInfillWindow <= ve; w += opt.infill_stride) {
    tf.windows.push_back(w);
    grid_at(w + kInfillContext);
  }
  return tf;
}

// Per-dimension statistics: mean/std (std 0 -> 1), then min/max of the z-scored values.
struct Stats {
  std::vector<float> mean, std, min, max;
};
Stats compute_stats(const std::vector<float>& rows, std::size_t dim, const std::vector<std::uint8_t>* mask = nullptr) {
  Stats s;
  std::vector<double> sum(dim, 0), sq(dim, 0);
  std::size_t n = 0;
  const std::size_t count = rows.size() / dim;
  for (std::size_t r = 0; r < count; ++r) {
    if (mask && !(*mask)[r]) continue;
    ++n;
    for (std::size_t d = 0; d < dim; ++d) {
      const double v = rows[r * dim + d];
      sum[d] += v;
      sq[d] += v * v;
    }
  }
  s.mean.resize(dim);
  s.std.resize(dim);
  s.min.assign(dim, 0);
  s.max.assign(dim, 0);
  if (n == 0) return s;
  for (std::size_t d = 0; d < dim; ++d) {
    const double m = sum[d] / n, var = std::max(0.0, sq[d] / n - m * m);
    s.mean[d] = static_cast<float>(m);
    const double sd = std::sqrt(var);
    s.std[d] = sd > 1e-8 ? static_cast<float>(sd) : 1.0f;
  }
  std::vector<double> lo(dim, 1e300), hi(dim, -1e300);
  for (std::size_t r = 0; r < count; ++r) {
    if (mask && !(*mask)[r]) continue;
    for (std::size_t d = 0; d < dim; ++d) {
      const double z = (rows[r * dim + d] - s.mean[d]) / s.std[d];
      lo[d] = std::min(lo[d], z);
      hi[d] = std::max(hi[d], z);
    }
  }
  for (std::size_t d = 0; d < dim; ++d) {
    s.min[d] = static_cast<float>(lo[d]);
    s.max[d] = static_cast<float>(hi[d]);
  }
  return s;
}

void put_stats(SafetensorsFile& f, const std::string& prefix, const Stats& s) {
  const auto dim = static_cast<std::int64_t>(s.mean.size());
  f.tensors["stats." + prefix + ".mean"] = make_f32(s.mean, {dim});
  f.tensors["stats." + prefix + ".std"] = make_f32(s.std, {dim});
  f.tensors["stats." + prefix + ".min"] = make_f32(s.min, {dim});
  f.tensors["stats." + prefix + ".max"] = make_f32(s.max, {dim});
}

}  // namespace

DatasetBuildSummary build_dataset(const fs::path& data_dir, const fs::path& out_dir, const DatasetBuildOptions& opt) {
  DatasetBuildSummary summary;
  DatasetRead read = read_dataset(data_dir, bvh_import_options(opt.bvh_units, opt.joint_map));
  summary.skipped = read.skipped;
  // Each object mesh once: loaded, and checked so that only solid meshes get interiors.
  std::map<fs::path, std::pair<TriangleMesh, bool>> meshes;
  for (const Take& t : read.takes)
    if (t.object && !t.object->mesh.empty() && !meshes.count(t.object->mesh)) {
      TriangleMesh m = load_mesh(t.object->mesh);
      const bool solid = check_mesh(m).solid();
      meshes.emplace(t.object->mesh, std::make_pair(std::move(m), solid));
    }
  // With mirroring, each take is followed by its mirror image (unit u = 2 i + 1); with bent
  // copies, each of those by its bent copies.
  const std::size_t bends = static_cast<std::size_t>(1 + std::max(0, opt.bent_copies));
  const std::size_t copies = (opt.mirror ? 2 : 1) * bends, units = read.takes.size() * copies;
  std::vector<TakeFeatures> feats(units);
  std::mutex progress_mutex;
  std::size_t done = 0;
  parallel_chunks(units, opt.threads, [&](std::size_t b, std::size_t e, int) {
    for (std::size_t u = b; u < e; ++u) {
      const Take& take = read.takes[u / copies];
      const bool mirror = (u % copies) / bends == 1;
      const int bent = static_cast<int>(u % bends);
      try {
        feats[u] = compute_take(take, meshes, opt, mirror, bent);
      } catch (const Error& err) {
        feats[u].name = copy_name(take.name, mirror, bent);
        feats[u].skip_reason = err.what();
      }
      if (opt.progress) {
        std::lock_guard<std::mutex> lock(progress_mutex);
        ++done;
        opt.progress("dataset: " + std::to_string(done) + "/" + std::to_string(units) + " " + feats[u].name);
      }
    }
  });

  // Concatenate in take order.
  std::vector<float> root, pose, state, env, actions, grids, mx, tx;
  std::vector<std::int32_t> take_of, frame_of_row;
  std::vector<std::int32_t> gp_frame, gp_grid, gp_action;
  std::vector<std::int32_t> ms_frames, ms_len, ms_phase, ms_grid_start, ms_grid_goal, tr_frame, tr_grid, in_start,
      in_grid;
  std::vector<std::uint8_t> ms_mask;
  std::vector<fs::path> inputs;
  json takes_json = json::array();
  std::int32_t grid_rows = 0;
  for (std::size_t u = 0; u < feats.size(); ++u) {
    TakeFeatures& tf = feats[u];
    const std::size_t i = u / copies;
    if (u % copies == 0) {
      inputs.push_back(read.takes[i].bvh);
      inputs.push_back(read.takes[i].sidecar);
    }
    if (!tf.skip_reason.empty()) {
      summary.skipped.emplace_back(tf.name, tf.skip_reason);
      continue;
    }
    const auto base = static_cast<std::int32_t>(root.size() / 4);
    const auto take_id = static_cast<std::int32_t>(summary.takes);
    takes_json.push_back(
        {{"name", tf.name}, {"first_row", base}, {"frames", tf.frames}, {"split", read.takes[i].split}});
    ++summary.takes;
    summary.frames += tf.frames;
    root.insert(root.end(), tf.root.begin(), tf.root.end());
    pose.insert(pose.end(), tf.pose.begin(), tf.pose.end());
    state.insert(state.end(), tf.state.begin(), tf.state.end());
    env.insert(env.end(), tf.env.begin(), tf.env.end());
    actions.insert(actions.end(), tf.actions.begin(), tf.actions.end());
    for (std::size_t t = 0; t < tf.frames; ++t) {
      take_of.push_back(take_id);
      frame_of_row.push_back(static_cast<std::int32_t>(t));
    }
    std::map<int, std::int32_t> grid_row;
    for (const auto& [t, g] : tf.grids) {
      grid_row[t] = grid_rows++;
      grids.insert(grids.end(), g.begin(), g.end());
    }
    for (const auto& [f, a] : tf.goal_pose) {
      gp_frame.push_back(base + f);
      gp_grid.push_back(grid_row.at(f));
      gp_action.push_back(a);
    }
    for (const auto& q : tf.sequences) {
      for (int k = 0; k < kMaxMilestones; ++k) {
        const bool in = k < static_cast<int>(q.frames.size());
        ms_frames.push_back(in ? base + q.frames[static_cast<std::size_t>(k)] : -1);
        ms_mask.push_back(in ? 1 : 0);
      }
      ms_len.push_back(static_cast<std::int32_t>(q.frames.size()));
      ms_phase.push_back(q.phase);
      ms_grid_start.push_back(grid_row.at(q.frames.front()));
      ms_grid_goal.push_back(grid_row.at(q.frames.back()));
    }
    mx.insert(mx.end(), tf.milestone_x.begin(), tf.milestone_x.end());
    for (int a : tf.segments) {
      tr_frame.push_back(base + a);
      tr_grid.push_back(grid_row.at(a));
    }
    tx.insert(tx.end(), tf.trajectory_x.begin(), tf.trajectory_x.end());
    for (int w : tf.windows) {
      in_start.push_back(base + w);
      in_grid.push_back(grid_row.at(w + kInfillContext));
    }
  }
  if (summary.takes == 0) throw Error(data_dir.string() + ": no usable takes (every take was skipped)");
  summary.data_hash = fnv1a_hex(inputs);
  // Mirrored features are other training data from the same files: another hash.
  if (opt.mirror) summary.data_hash = fnv1a_hex_of_text(summary.data_hash + "+mirrored");
  if (opt.root_smoothing > 0)
    summary.data_hash = fnv1a_hex_of_text(summary.data_hash + "+roots" + number_text(opt.root_smoothing));
  // Bent copies: "METRES,DEGREES" as the metadata holds them.
  const std::string bend_text = number_text(opt.bend) + "," + number_text(opt.bend_yaw);
  if (opt.bent_copies > 0)
    summary.data_hash =
        fnv1a_hex_of_text(summary.data_hash + "+bent" + std::to_string(opt.bent_copies) + "x" + bend_text);
  const auto N = static_cast<std::int64_t>(root.size() / 4);

  std::map<std::string, std::string> meta = {
      {"waymark_features", "1"}, {"data_hash", summary.data_hash}, {"fps", "30"}, {"mirrored", opt.mirror ? "1" : "0"}};
  if (opt.root_smoothing > 0) meta["root_smoothing"] = number_text(opt.root_smoothing);
  if (opt.bent_copies > 0) {
    meta["bent_copies"] = std::to_string(opt.bent_copies);
    meta["bend"] = bend_text;
  }
  std::vector<std::pair<std::string, SafetensorsFile>> files;
  {
    SafetensorsFile f;
    f.metadata = meta;
    f.metadata["takes"] = takes_json.dump();
    f.tensors["root"] = make_f32(root, {N, 4});
    f.tensors["pose"] = make_f32(pose, {N, kPoseDim});
    f.tensors["state"] = make_f32(state, {N, kStateDim});
    f.tensors["env"] = make_f16(env, {N, kEnvDim});  // fractions k/33: no precision lost in F16 worth noting
    f.tensors["actions"] = make_f32(actions, {N, kActions});
    f.tensors["take"] = make_i32(take_of, {N});
    f.tensors["frame"] = make_i32(frame_of_row, {N});
    put_stats(f, "pose", compute_stats(pose, kPoseDim));
    put_stats(f, "state", compute_stats(state, kStateDim));
    files.emplace_back("frames.safetensors", std::move(f));
  }
  {
    SafetensorsFile f;
    f.metadata = meta;
    f.tensors["I"] = make_f32(grids, {grid_rows, kObjectGridDim});
    put_stats(f, "I", compute_stats(grids, kObjectGridDim));
    files.emplace_back("object_grids.safetensors", std::move(f));
  }
  {
    SafetensorsFile f;
    f.metadata = meta;
    f.metadata["stage"] = "goal_pose";
    const auto M = static_cast<std::int64_t>(gp_frame.size());
    f.tensors["frame_index"] = make_i32(gp_frame, {M});
    f.tensors["grid_index"] = make_i32(gp_grid, {M});
    f.tensors["action"] = make_i32(gp_action, {M});
    // x = pose (264) + contacts (5) of each goal frame.
    std::vector<float> x;
    for (std::int32_t r : gp_frame) {
      const std::size_t u = static_cast<std::size_t>(r);
      x.insert(x.end(), pose.begin() + static_cast<long>(u * kPoseDim),
               pose.begin() + static_cast<long>((u + 1) * kPoseDim));
      x.insert(x.end(), state.begin() + static_cast<long>(u * kStateDim + kWindowDim),
               state.begin() + static_cast<long>((u + 1) * kStateDim));
    }
    f.tensors["x"] = make_f32(x, {M, kPoseDim + kContacts});
    put_stats(f, "x", compute_stats(x, kPoseDim + kContacts));
    summary.samples.emplace_back("goal_pose", gp_frame.size());
    files.emplace_back("goal_pose.safetensors", std::move(f));
  }
  {
    SafetensorsFile f;
    f.metadata = meta;
    f.metadata["stage"] = "milestone_points";
    const auto M = static_cast<std::int64_t>(ms_len.size());
    f.tensors["x"] = make_f32(mx, {M, kMaxMilestones, kMilestoneDim});
    f.tensors["mask"] = Tensor{DType::U8, {M, kMaxMilestones}, ms_mask};
    f.tensors["length"] = make_i32(ms_len, {M});
    f.tensors["phase"] = make_i32(ms_phase, {M});
    f.tensors["milestone_frames"] = make_i32(ms_frames, {M, kMaxMilestones});
    f.tensors["grid_start"] = make_i32(ms_grid_start, {M});
    f.tensors["grid_goal"] = make_i32(ms_grid_goal, {M});
    put_stats(f, "x", compute_stats(mx, kMilestoneDim, &ms_mask));
    summary.samples.emplace_back("milestone_points", ms_len.size());
    files.emplace_back("milestone_points.safetensors", std::move(f));

    SafetensorsFile p;
    p.metadata = meta;
    p.metadata["stage"] = "milestone_poses";
    p.tensors["milestone_frames"] = make_i32(ms_frames, {M, kMaxMilestones});
    p.tensors["mask"] = Tensor{DType::U8, {M, kMaxMilestones}, ms_mask};
    p.tensors["length"] = make_i32(ms_len, {M});
    p.tensors["grid_start"] = make_i32(ms_grid_start, {M});
    std::vector<float> mp;
    for (std::size_t i = 0; i < ms_frames.size(); ++i) {
      if (ms_frames[i] < 0) continue;
      const std::size_t u = static_cast<std::size_t>(ms_frames[i]);
      mp.insert(mp.end(), pose.begin() + static_cast<long>(u * kPoseDim),
                pose.begin() + static_cast<long>((u + 1) * kPoseDim));
    }
    put_stats(p, "x", compute_stats(mp, kPoseDim));
    summary.samples.emplace_back("milestone_poses", ms_len.size());
    files.emplace_back("milestone_poses.safetensors", std::move(p));
  }
  {
    SafetensorsFile f;
    f.metadata = meta;
    f.metadata["stage"] = "trajectory";
    const auto M = static_cast<std::int64_t>(tr_frame.size());
    f.tensors["x"] = make_f32(tx, {M, kSegment + 1, kMilestoneDim});
    f.tensors["start_frame"] = make_i32(tr_frame, {M});
    f.tensors["grid_index"] = make_i32(tr_grid, {M});
    put_stats(f, "x", compute_stats(tx, kMilestoneDim));
    summary.samples.emplace_back("trajectory", tr_frame.size());
    files.emplace_back("trajectory.safetensors", std::move(f));
  }
  {
    SafetensorsFile f;
    f.metadata = meta;
    f.metadata["stage"] = "infilling";
    const auto M = static_cast<std::int64_t>(in_start.size());
    f.tensors["window_start"] = make_i32(in_start, {M});
    f.tensors["grid_index"] = make_i32(in_grid, {M});
    std::vector<float> px;
    for (std::int32_t w : in_start)
      for (int t = 0; t < kInfillWindow; ++t) {
        const std::size_t u = static_cast<std::size_t>(w + t);
        px.insert(px.end(), pose.begin() + static_cast<long>(u * kPoseDim),
                  pose.begin() + static_cast<long>((u + 1) * kPoseDim));
      }
    put_stats(f, "x", compute_stats(px, kPoseDim));
    summary.samples.emplace_back("infilling", in_start.size());
    files.emplace_back("infilling.safetensors", std::move(f));
  }

  json sj;
  sj["waymark_features"] = 1;
  sj["data_dir"] = data_dir.filename().string();
  sj["data_hash"] = summary.data_hash;
  sj["mirrored"] = opt.mirror;
  if (opt.bent_copies > 0) sj["bent_copies"] = opt.bent_copies;
  sj["takes"] = summary.takes;
  sj["frames"] = summary.frames;
  json samples = json::object();
  for (const auto& [k, v] : summary.samples) samples[k] = v;
  sj["samples"] = samples;
  json skipped = json::array();
  for (const auto& [k, v] : summary.skipped) skipped.push_back({{"take", k}, {"reason", v}});
  sj["skipped"] = skipped;
  sj["object_grids"] = grid_rows;

  ensure_output_dir(out_dir);
  AtomicOutputSet out;
  for (auto& [name, f] : files) {
    out.add(out_dir / name, serialize_safetensors(f));
    summary.files.push_back(name);
  }
  out.add(out_dir / "summary.json", sj.dump(2) + "\n");
  summary.files.push_back("summary.json");
  out.commit();
  return summary;
}

DatasetPackSummary pack_dataset(const fs::path& in, const fs::path& out) {
  if (!fs::is_directory(in)) throw Error(in.string() + ": not a folder of feature files ('waymark dataset build')");
  std::error_code ec;
  if (fs::exists(out) && fs::equivalent(in, out, ec))
    throw Error(out.string() + ": the packed copy must go to another folder than the features");
  const char* names[] = {"frames",    "object_grids", "goal_pose", "milestone_points",
                         "trajectory", "milestone_poses", "infilling"};
  for (const char* n : names)
    if (!fs::exists(in / (std::string(n) + ".safetensors")))
      throw Error((in / (std::string(n) + ".safetensors")).string() + ": missing (run 'waymark dataset build' first)");
  ensure_output_dir(out);
  DatasetPackSummary summary;
  AtomicOutputSet outs;
  for (const char* n : names) {
    const fs::path src = in / (std::string(n) + ".safetensors");
    const SafetensorsFile f = read_safetensors(src);
    if (f.metadata.count("waymark_packed")) throw Error(src.string() + ": already packed");
    summary.bytes_in += static_cast<std::size_t>(fs::file_size(src));
    SafetensorsFile o;
    o.metadata = f.metadata;
    o.metadata["waymark_packed"] = "1";
    for (const auto& [name, t] : f.tensors) {
      if (t.dtype == DType::F32 && t.numel() >= 65536 && name.rfind("stats.", 0) != 0 && !t.shape.empty()) {
        put_packed_tensor(o, name, t);
      } else {
        o.tensors[name] = t;
      }
    }
    const std::string bytes = serialize_safetensors(o);
    summary.bytes_out += bytes.size();
    outs.add(out / src.filename(), bytes);
    summary.files.push_back(src.filename().string());
  }
  if (fs::exists(in / "summary.json")) {
    std::ifstream s(in / "summary.json", std::ios::binary);
    std::ostringstream ss;
    ss << s.rdbuf();
    outs.add(out / "summary.json", ss.str());
    summary.files.push_back("summary.json");
  }
  outs.commit();
  return summary;
}

}  // namespace waymark
