#include "training/stage_data.h"

#include <nlohmann/json.hpp>

#include "core/error.h"
#include "core/packed_columns.h"
#include "core/safetensors.h"
#include "motion/skeleton.h"
#include "motion/stage_layout.h"

namespace waymark {
namespace fs = std::filesystem;

namespace {

struct Array {
  std::vector<float> v;
  std::int64_t rows = 0, cols = 0;
  const float* row(std::int64_t r) const { return v.data() + r * cols; }
};

Array array(const SafetensorsFile& f, const std::string& name, const std::string& source) {
  Array a;
  const Tensor packed = has_packed_columns(f, name) ? read_packed_tensor(f, name, source) : Tensor{};  // `dataset pack`
  const Tensor& t = has_packed_columns(f, name) ? packed : f.at(name, source);
  a.v = t.to_float();
  a.rows = t.shape.empty() ? 1 : t.shape[0];
  a.cols = a.rows ? static_cast<std::int64_t>(a.v.size()) / a.rows : 0;
  return a;
}

std::vector<std::int64_t> ints(const SafetensorsFile& f, const std::string& name, const std::string& source) {
  return f.at(name, source).to_int();
}

torch::Tensor to_tensor(std::vector<float>& v, std::vector<std::int64_t> shape) {
  return torch::from_blob(v.data(), shape, torch::kFloat32).clone();
}

Normalization stats(const SafetensorsFile& f, const std::string& source) {
  Normalization n;
  for (auto [k, dst] :
       {std::pair<const char*, Vecf*>{"mean", &n.mean}, {"std", &n.std}, {"min", &n.min}, {"max", &n.max}}) {
    const std::vector<float> v = f.at(std::string("stats.x.") + k, source).to_float();
    *dst = Eigen::Map<const Vecf>(v.data(), static_cast<Eigen::Index>(v.size()));
  }
  return n;
}

// Normalizes rows of width `dim` in place with n.
void normalize_rows(std::vector<float>& v, int dim, const Normalization& n) {
  for (std::size_t i = 0; i < v.size(); ++i) {
    const auto c = static_cast<Eigen::Index>(i % static_cast<std::size_t>(dim));
    const float range = n.max[c] - n.min[c] > 1e-8f ? n.max[c] - n.min[c] : 1.0f;
    v[i] = ((v[i] - n.mean[c]) / n.std[c] - n.min[c]) * (2.0f / range) - 1.0f;
  }
}

void append(std::vector<float>& dst, const float* src, std::int64_t n) { dst.insert(dst.end(), src, src + n); }

Root root_at(const Array& root, std::int64_t r) {
  Root o;
  o.position = {root.row(r)[0], root.row(r)[1]};
  o.facing = {root.row(r)[2], root.row(r)[3]};
  return o;
}

int interaction_action(const Array& actions, std::int64_t r) {
  return actions.row(r)[kLie] > actions.row(r)[kSit] ? kLie : kSit;
}

}  // namespace

StageData StageData::select(const torch::Tensor& index) const {
  StageData o;
  o.stage = stage;
  o.norm = norm;
  o.data_hash = data_hash;
  o.root_smoothing = root_smoothing;
  o.build_flags = build_flags;
  // `index` lives on the CPU (the take names are read through it); the tensors may not.
  const torch::Tensor cpu = index.to(torch::kCPU);
  const torch::Tensor on = x.defined() ? cpu.to(x.device()) : cpu;
  if (x.defined()) o.x = x.index_select(0, on);
  if (pad.defined()) o.pad = pad.index_select(0, on);
  for (const auto& p : prefix) o.prefix.push_back(p.index_select(0, on));
  if (frame.defined()) o.frame = frame.index_select(0, on);
  if (length.defined()) o.length = length.index_select(0, on);
  if (codes.defined()) o.codes = codes.index_select(0, on);
  auto acc = cpu.accessor<std::int64_t, 1>();
  for (std::int64_t i = 0; i < index.size(0); ++i) o.take.push_back(take[static_cast<std::size_t>(acc[i])]);
  return o;
}

StageData StageData::to(const torch::Device& device) const {
  StageData o = *this;
  auto move = [&](torch::Tensor& t) {
    if (t.defined()) t = t.to(device);
  };
  move(o.x);
  move(o.pad);
  for (auto& p : o.prefix) move(p);
  move(o.frame);
  move(o.length);
  move(o.codes);
  return o;
}

std::pair<StageData, StageData> split_holdout(const StageData& d, const std::vector<std::string>& holdout) {
  std::vector<std::int64_t> a, b;
  for (std::size_t i = 0; i < d.take.size(); ++i)
    (std::find(holdout.begin(), holdout.end(), source_take_name(d.take[i])) != holdout.end() ? b : a)
        .push_back(static_cast<std::int64_t>(i));
  if (a.empty()) throw Error("--holdout leaves no training samples");
  return {d.select(torch::tensor(a, torch::kInt64)),
          b.empty() ? StageData{} : d.select(torch::tensor(b, torch::kInt64))};
}

StageData load_stage_data(const fs::path& dir, const std::string& stage, const Normalization* normalization) {
  const std::string frames_src = (dir / "frames.safetensors").string();
  const std::string grids_src = (dir / "object_grids.safetensors").string();
  const std::string file_stage = stage.rfind("goal_pose", 0) == 0 ? "goal_pose" : stage;
  const std::string src = (dir / (file_stage + ".safetensors")).string();
  for (const auto& p : {frames_src, grids_src, src})
    if (!fs::exists(p)) throw Error(p + ": missing (run 'waymark dataset build DATA -o " + dir.string() + "' first)");
  const SafetensorsFile frames = read_safetensors(frames_src);
  const SafetensorsFile grids = read_safetensors(grids_src);
  const SafetensorsFile f = read_safetensors(src);
  const Array pose = array(frames, "pose", frames_src), state = array(frames, "state", frames_src),
              env = array(frames, "env", frames_src), actions = array(frames, "actions", frames_src),
              root = array(frames, "root", frames_src), I = array(grids, "I", grids_src);
  const std::vector<std::int64_t> take_of = ints(frames, "take", frames_src);
  std::vector<std::string> take_names;
  try {
    for (const auto& t : nlohmann::json::parse(frames.metadata.at("takes"))) take_names.push_back(t.at("name"));
  } catch (const std::exception& e) {
    throw Error(frames_src + ": __metadata__.takes is missing or malformed");
  }
  auto take_name = [&](std::int64_t row) {
    if (row < 0 || row >= pose.rows) throw Error(src + ": a frame index is outside " + frames_src);
    return take_names.at(static_cast<std::size_t>(take_of[static_cast<std::size_t>(row)]));
  };
  auto grid_row = [&](std::int64_t g) {
    if (g < 0 || g >= I.rows) throw Error(src + ": a grid index is outside " + grids_src);
    return I.row(g);
  };

  // The caller's statistics have the stage's width (parse_normalization checks it).
  auto norm_of = [&] { return normalization ? *normalization : stats(f, src); };
  StageData d;
  d.stage = stage;
  auto it = f.metadata.find("data_hash");
  d.data_hash = it == f.metadata.end() ? "" : it->second;
  it = f.metadata.find("root_smoothing");
  d.root_smoothing = it == f.metadata.end() ? "" : it->second;
  auto meta = [&](const char* key) {
    const auto m = f.metadata.find(key);
    return m == f.metadata.end() ? std::string() : m->second;
  };
  if (meta("mirrored") == "1") d.build_flags += " --mirror";
  if (!d.root_smoothing.empty()) d.build_flags += " --root-smoothing " + d.root_smoothing;
  if (!meta("bent_copies").empty()) {
    const std::string bend = meta("bend");  // "METRES,DEGREES"
    const std::size_t comma = bend.find(',');
    d.build_flags += " --bent-copies " + meta("bent_copies");
    if (comma != std::string::npos)
      d.build_flags += " --bend " + bend.substr(0, comma) + " --bend-yaw " + bend.substr(comma + 1);
  }
  const bool vq = stage == "goal_pose_vq";
  const StageLayout L = vq ? StageLayout{} : stage_layout(stage);
  std::vector<std::vector<float>> prefix(L.prefix.size());
  std::vector<float> x, frame;
  std::vector<std::uint8_t> pad;
  std::vector<std::int64_t> length;
  std::int64_t M = 0;

  if (stage == "goal_pose_vq" || stage == "goal_pose_gpt") {
    Array gx = array(f, "x", src);
    const auto fi = ints(f, "frame_index", src), gi = ints(f, "grid_index", src), act = ints(f, "action", src);
    M = gx.rows;
    d.norm = norm_of();
    for (std::int64_t m = 0; m < M; ++m) {
      const std::int64_t r = fi[static_cast<std::size_t>(m)];
      d.take.push_back(take_name(r));
      if (!vq) {
        append(prefix[0], env.row(r), kEnvValues);
        const int a = static_cast<int>(act[static_cast<std::size_t>(m)]);
        prefix[1].push_back(a == kLie ? 0.0f : 1.0f);
        prefix[1].push_back(a == kLie ? 1.0f : 0.0f);
        append(prefix[2], grid_row(gi[static_cast<std::size_t>(m)]), kObjectGridValues);
      }
    }
    normalize_rows(gx.v, kGoalPoseDim, d.norm);
    d.x = to_tensor(gx.v, {M, kGoalPoseDim});
  } else if (stage == "milestone_points" || stage == "milestone_poses") {
    const auto mf = ints(f, "milestone_frames", src), len = ints(f, "length", src), gs = ints(f, "grid_start", src);
    const Tensor& mask = f.at("mask", src);
    M = static_cast<std::int64_t>(len.size());
    d.norm = norm_of();
    std::vector<std::int64_t> phase, gg;
    Array mx;
    if (stage == "milestone_points") {
      phase = ints(f, "phase", src);
      gg = ints(f, "grid_goal", src);
      mx = array(f, "x", src);
    }
    for (std::int64_t m = 0; m < M; ++m) {
      const std::int64_t K = len[static_cast<std::size_t>(m)];
      if (K < kMinMilestones || K > kMaxMilestones) throw Error(src + ": a sequence length is outside 3..19");
      const std::int64_t* fr = mf.data() + m * kMaxMilestones;
      const std::int64_t f0 = fr[0], fk = fr[K - 1];
      d.take.push_back(take_name(f0));
      for (int k = 0; k < kMaxMilestones; ++k)
        pad.push_back(mask.data[static_cast<std::size_t>(m * kMaxMilestones + k)] ? 0 : 1);
      if (stage == "milestone_points") {
        append(x, mx.row(m), kMaxMilestones * kMilestoneDim);
        length.push_back(K);
        std::vector<float> onehot(kLengthClasses, 0.0f);
        onehot[static_cast<std::size_t>(K)] = 1.0f;
        append(prefix[0], onehot.data(), kLengthClasses);
        append(prefix[1], pose.row(f0), kPoseDim);
        append(prefix[2], pose.row(fk), kPoseDim);
        append(prefix[3], grid_row(gs[static_cast<std::size_t>(m)]), kObjectGridValues);
        append(prefix[4], grid_row(gg[static_cast<std::size_t>(m)]), kObjectGridValues);
        append(prefix[5], env.row(f0), kEnvValues);
        append(prefix[6], env.row(fk), kEnvValues);
        const int ph = static_cast<int>(phase[static_cast<std::size_t>(m)]);
        const int a = interaction_action(actions, ph == 0 ? fk : f0);
        const Vec s0 = transform_style(root_at(root, f0), root_at(root, fk), a, ph);
        const Vec s1 = transform_style(root_at(root, fk), root_at(root, f0), a, ph);
        for (int i = 0; i < kTransformStyleDim; ++i) {
          prefix[7].push_back(static_cast<float>(s0[i]));
          prefix[8].push_back(static_cast<float>(s1[i]));
        }
      } else {
        for (int k = 0; k < kMaxMilestones; ++k) {
          if (k < K) {
            append(x, pose.row(fr[k]), kPoseDim);
            append(frame, state.row(fr[k]), kStateDim);
            append(frame, env.row(fr[k]), kEnvValues);
          } else {
            x.insert(x.end(), kPoseDim, 0.0f);
            frame.insert(frame.end(), kFrameCondDim, 0.0f);
          }
        }
        append(prefix[0], pose.row(f0), kPoseDim);
        append(prefix[1], pose.row(fk), kPoseDim);
        append(prefix[2], grid_row(gs[static_cast<std::size_t>(m)]), kObjectGridValues);
      }
    }
    // Normalize only the real rows; padding stays 0.
    if (stage == "milestone_poses") {
      std::vector<float> tmp;
      for (std::int64_t i = 0; i < M * kMaxMilestones; ++i)
        if (!pad[static_cast<std::size_t>(i)]) {
          tmp.assign(x.begin() + i * kPoseDim, x.begin() + (i + 1) * kPoseDim);
          normalize_rows(tmp, kPoseDim, d.norm);
          std::copy(tmp.begin(), tmp.end(), x.begin() + i * kPoseDim);
        }
    } else {
      std::vector<float> tmp;
      for (std::int64_t i = 0; i < M * kMaxMilestones; ++i)
        if (!pad[static_cast<std::size_t>(i)]) {
          tmp.assign(x.begin() + i * kMilestoneDim, x.begin() + (i + 1) * kMilestoneDim);
          normalize_rows(tmp, kMilestoneDim, d.norm);
          std::copy(tmp.begin(), tmp.end(), x.begin() + i * kMilestoneDim);
        }
    }
  } else if (stage == "trajectory") {
    Array tx = array(f, "x", src);
    const auto sf = ints(f, "start_frame", src), gi = ints(f, "grid_index", src);
    M = tx.rows;
    d.norm = norm_of();
    for (std::int64_t m = 0; m < M; ++m) {
      const std::int64_t a = sf[static_cast<std::size_t>(m)], b = a + kSegment;
      d.take.push_back(take_name(b));
      const Eigen::Vector4d ab = relative_root(root_at(root, a), root_at(root, b)),
                            ba = relative_root(root_at(root, b), root_at(root, a));
      append(prefix[0], state.row(a), kStateDim);
      append(prefix[1], state.row(b), kStateDim);
      for (int i = 0; i < 4; ++i) {
        prefix[0].push_back(static_cast<float>(ab[i]));
        prefix[1].push_back(static_cast<float>(ba[i]));
      }
      append(prefix[2], grid_row(gi[static_cast<std::size_t>(m)]), kObjectGridValues);
      append(prefix[3], env.row(a), kEnvValues);
      append(prefix[4], env.row(b), kEnvValues);
    }
    x = std::move(tx.v);
    normalize_rows(x, kMilestoneDim, d.norm);
  } else if (stage == "infilling") {
    const auto ws = ints(f, "window_start", src), gi = ints(f, "grid_index", src);
    M = static_cast<std::int64_t>(ws.size());
    d.norm = norm_of();
    for (std::int64_t m = 0; m < M; ++m) {
      const std::int64_t w = ws[static_cast<std::size_t>(m)];
      d.take.push_back(take_name(w + kInfillWindow - 1));
      for (int i = 0; i < kInfillWindow; ++i) {
        append(x, pose.row(w + i), kPoseDim);
        append(frame, state.row(w + i), kStateDim);
        append(frame, env.row(w + i), kEnvValues);
      }
      append(prefix[0], pose.row(w + kInfillContext), kPoseDim);
      append(prefix[1], pose.row(w + kInfillWindow - 1 - kInfillContext), kPoseDim);
      append(prefix[2], grid_row(gi[static_cast<std::size_t>(m)]), kObjectGridValues);
    }
    normalize_rows(x, kPoseDim, d.norm);
  } else {
    (void)stage_layout(stage);  // throws the list of stages
  }
  if (M == 0) throw Error(src + ": no samples");
  if (!vq && stage != "goal_pose_gpt") d.x = to_tensor(x, {M, L.tokens, L.x_dim});
  if (!pad.empty()) d.pad = torch::from_blob(pad.data(), {M, L.tokens}, torch::kUInt8).clone().to(torch::kBool);
  for (std::size_t j = 0; j < prefix.size(); ++j)
    d.prefix.push_back(to_tensor(prefix[j], {M, static_cast<std::int64_t>(L.prefix[j])}));
  if (!frame.empty()) d.frame = to_tensor(frame, {M, L.tokens, L.frame_cond});
  if (!length.empty()) d.length = torch::tensor(length, torch::kInt64);
  return d;
}

}  // namespace waymark
