#include "training/trainer.h"

#include <chrono>
#include <cmath>
#include <fstream>

#include "core/error.h"
#include "diffusion/schedule.h"
#include "motion/dataset.h"
#include "motion/representation.h"
#include "motion/skeleton.h"
#include "motion/stage_layout.h"

namespace waymark {
namespace fs = std::filesystem;

namespace {

using Clock = std::chrono::steady_clock;

torch::Tensor alpha_bar_table(int steps, const torch::Device& device) {
  const NoiseSchedule sch = NoiseSchedule::cosine(steps);
  return torch::tensor(std::vector<float>(sch.alpha_bar.begin(), sch.alpha_bar.end())).to(device);
}

TorchConditions conditions_of(const StageData& b) {
  TorchConditions c;
  c.prefix = b.prefix;
  c.frame = b.frame;
  return c;
}

// Zeroes every condition of a sample with probability p (classifier-free guidance training);
// frame_only: the per-token (frame) conditions alone (TrainOptions::frame_dropout, beyond the
// paper). Draws nothing when p is 0, so runs without it keep their random stream.
void drop_conditions(TorchConditions& c, double p, std::int64_t batch, bool frame_only = false) {
  if (p <= 0 || (frame_only && !c.frame.defined())) return;
  const auto device = c.prefix.empty() ? (c.frame.defined() ? c.frame.device() : torch::Device(torch::kCPU))
                                        : c.prefix.front().device();
  auto keep = (torch::rand({batch}) >= p).to(torch::kFloat32).to(device);
  if (!frame_only)
    for (auto& t : c.prefix) t = t * keep.view({-1, 1});
  if (c.frame.defined()) c.frame = c.frame * keep.view({-1, 1, 1});
}

torch::Tensor masked_l1(const torch::Tensor& pred, const torch::Tensor& x, const torch::Tensor& pad) {
  if (!pad.defined()) return torch::l1_loss(pred, x);
  auto w = (~pad).to(torch::kFloat32).unsqueeze(-1);  // [B, T, 1]
  return ((pred - x).abs() * w).sum() / (w.sum() * x.size(2)).clamp_min(1);
}

}  // namespace

torch::Tensor hypotheses_of(const TorchStageNetwork& net, const torch::Tensor& pred) {
  const auto K = net->arch.hypotheses;
  return pred.view({pred.size(0), pred.size(1), K, pred.size(2) / K});
}

torch::Tensor pick_hypotheses(const torch::Tensor& all, const torch::Tensor& k) {
  const auto idx = k.view({-1, 1, 1, 1}).expand({all.size(0), all.size(1), 1, all.size(3)});
  return all.gather(2, idx).squeeze(2);
}

torch::Tensor hypothesis_l1(const torch::Tensor& all, const torch::Tensor& x, const torch::Tensor& pad) {
  const auto e = (all - x.unsqueeze(2)).abs().mean(-1);  // [B, N, K]
  if (!pad.defined()) return e.mean(1);
  const auto w = (~pad).to(torch::kFloat32).unsqueeze(-1);  // [B, N, 1]
  return (e * w).sum(1) / w.sum(1).clamp_min(1);
}

std::vector<double> hypothesis_weights(const TorchStageNetwork& net) {
  const int K = net->arch.hypotheses;
  if (K <= 1) return {1.0};
  const auto w = net->hypothesis_wins.detach().to(torch::kCPU).to(torch::kFloat64).contiguous();
  std::vector<double> v(w.data_ptr<double>(), w.data_ptr<double>() + K);
  double sum = 0;
  for (double& x : v) sum += x = std::max(x, 0.0);
  for (double& x : v) x = sum > 0 ? x / sum : 1.0 / K;
  return v;
}

namespace {

// Each sample's hypothesis drawn with the network's weights ([B] int64 on `device`).
torch::Tensor draw_hypotheses(const TorchStageNetwork& net, std::int64_t batch, const torch::Device& device) {
  const std::vector<double> w = hypothesis_weights(net);
  return torch::multinomial(torch::tensor(w, torch::kFloat64), batch, /*replacement=*/true).to(device);
}

// One x̂₀ per sample: the network's own where it has one hypothesis, else a drawn one.
torch::Tensor sampled_x0(const TorchStageNetwork& net, const torch::Tensor& pred) {
  if (net->arch.hypotheses <= 1) return pred;
  return pick_hypotheses(hypotheses_of(net, pred), draw_hypotheses(net, pred.size(0), pred.device()));
}

struct Loop {
  const TrainOptions& opt;
  torch::nn::Module& module;
  torch::optim::Optimizer& optimizer;
  TrainResult result;
  int start = 0;
  Clock::time_point t0 = Clock::now();
  std::vector<torch::Tensor> ema;  // the parameters' moving average (opt.ema_decay > 0)

  Loop(const TrainOptions& o, torch::nn::Module& m, torch::optim::Optimizer& optim)
      : opt(o), module(m), optimizer(optim) {
    if (opt.ema_decay > 0) {
      torch::NoGradGuard ng;
      for (const auto& p : module.parameters()) ema.push_back(p.detach().clone());
    }
    if (opt.resume) {
      if (opt.checkpoint.empty()) throw Error("--resume needs a checkpoint folder");
      const fs::path step_file = opt.checkpoint / "step.txt";
      if (!fs::exists(step_file))
        throw Error(opt.checkpoint.string() + ": no checkpoint to resume from (step.txt missing)");
      std::ifstream in(step_file);
      if (!(in >> start) || start < 0) throw Error(step_file.string() + ": malformed step count");
      torch::serialize::InputArchive am, ao;
      am.load_from((opt.checkpoint / "model.pt").string());
      module.load(am);
      ao.load_from((opt.checkpoint / "optimizer.pt").string());
      optimizer.load(ao);
      // The average goes on from the checkpoint's; a run saved without one starts it here.
      const fs::path ema_file = opt.checkpoint / "ema.pt";
      if (!ema.empty() && fs::exists(ema_file)) {
        torch::serialize::InputArchive ae;
        ae.load_from(ema_file.string());
        for (std::size_t i = 0; i < ema.size(); ++i) ae.read("p" + std::to_string(i), ema[i]);
      } else if (!ema.empty()) {
        torch::NoGradGuard ng;
        const auto ps = module.parameters();
        for (std::size_t i = 0; i < ema.size(); ++i) ema[i].copy_(ps[i]);
      }
    }
    result.first_step = start;
    torch::manual_seed(opt.seed + static_cast<std::uint64_t>(start));
  }

  void save(int step) {
    fs::create_directories(opt.checkpoint);
    torch::serialize::OutputArchive am, ao;
    module.save(am);
    am.save_to((opt.checkpoint / "model.pt.tmp").string());
    optimizer.save(ao);
    ao.save_to((opt.checkpoint / "optimizer.pt.tmp").string());
    fs::rename(opt.checkpoint / "model.pt.tmp", opt.checkpoint / "model.pt");
    fs::rename(opt.checkpoint / "optimizer.pt.tmp", opt.checkpoint / "optimizer.pt");
    if (!ema.empty()) {
      torch::serialize::OutputArchive ae;
      for (std::size_t i = 0; i < ema.size(); ++i) ae.write("p" + std::to_string(i), ema[i]);
      ae.save_to((opt.checkpoint / "ema.pt.tmp").string());
      fs::rename(opt.checkpoint / "ema.pt.tmp", opt.checkpoint / "ema.pt");
    }
    std::ofstream(opt.checkpoint / "step.txt.tmp") << step << "\n";
    fs::rename(opt.checkpoint / "step.txt.tmp", opt.checkpoint / "step.txt");
  }

  double elapsed() const { return std::chrono::duration<double>(Clock::now() - t0).count(); }

  // True when the time limit (if any) has run out; checked before each step.
  bool more(int step) {
    if (step >= opt.steps) return false;
    if (opt.time_limit_s > 0 && step > start && elapsed() >= opt.time_limit_s) {
      result.time_limited = true;
      return false;
    }
    return true;
  }

  // Sets the learning rate of `step` (cosine decay, trainer.h) before the optimizer steps.
  void set_lr(int step) {
    if (opt.lr_final_ratio == 1.0 && opt.warmup <= 0) return;
    double lr = opt.lr;
    if (step < opt.warmup) {
      lr *= (step + 1.0) / opt.warmup;
    } else {
      const double span = std::max(1, opt.steps - 1 - opt.warmup);
      double u = std::min(1.0, (step - opt.warmup) / span);
      if (opt.time_limit_s > 0) u = std::max(u, std::min(1.0, elapsed() / opt.time_limit_s));
      lr *= opt.lr_final_ratio + (1 - opt.lr_final_ratio) * 0.5 * (1 + std::cos(3.14159265358979323846 * u));
    }
    for (std::size_t i = 0; i < optimizer.param_groups().size(); ++i)
      optimizer.param_groups()[i].options().set_lr(lr * (i < group_scale.size() ? group_scale[i] : 1.0));
  }
  std::vector<double> group_scale;  // each parameter group's learning rate as a multiple of opt.lr

  void after_step(int step, double loss) {
    if (!ema.empty()) {
      torch::NoGradGuard ng;
      const auto ps = module.parameters();
      for (std::size_t i = 0; i < ema.size(); ++i) ema[i].mul_(opt.ema_decay).add_(ps[i].detach(), 1.0 - opt.ema_decay);
    }
    result.losses.push_back(loss);
    if (!std::isfinite(loss))
      throw Error("training diverged (loss is " + std::to_string(loss) + ") at step " + std::to_string(step + 1));
    const int done = step + 1;
    if (opt.progress && (done % opt.progress_every == 0 || done == opt.steps)) {
      const double secs = std::chrono::duration<double>(Clock::now() - t0).count();
      opt.progress(done, opt.steps, loss, (done - start) / std::max(secs, 1e-9));
    }
    if (!opt.checkpoint.empty() && (done % opt.checkpoint_every == 0 || done == opt.steps)) save(done);
  }

  // Puts the moving average into the module's parameters (the weights a run exports).
  void use_ema() {
    torch::NoGradGuard ng;
    const auto ps = module.parameters();
    for (std::size_t i = 0; i < ema.size(); ++i) ps[i].copy_(ema[i]);
  }

  TrainResult finish() {
    result.seconds = elapsed();
    result.last_step = start + static_cast<int>(result.losses.size());
    if (result.time_limited && !opt.checkpoint.empty()) save(result.last_step);
    const std::size_t n = std::min<std::size_t>(100, result.losses.size());
    double s = 0;
    for (std::size_t i = result.losses.size() - n; i < result.losses.size(); ++i) s += result.losses[i];
    result.final_loss = n ? s / static_cast<double>(n) : 0;
    return result;
  }
};

// x̂₀ of one batch at random t (training mode decides dropout).
// fixed_t ≥ 0: every sample at that step instead of a random one.
torch::Tensor predict_x0(TorchStageNetwork& net, const StageData& b, const torch::Tensor& alpha_bar,
                         double cond_dropout, bool self_cond_allowed, double t_power,
                         TorchConditions* used = nullptr, int fixed_t = -1, double frame_dropout = 0) {
  const auto B = b.x.size(0);
  const auto T = net->arch.train_steps;
  // Drawn on the CPU (the same numbers on any device), then moved to the data's device.
  auto t = (fixed_t >= 0      ? torch::full({B}, fixed_t, torch::kInt64)
            : t_power == 1.0 ? torch::randint(T, {B}, torch::kInt64)
                             : (torch::rand({B}).pow(t_power) * T).floor().clamp(0, T - 1).to(torch::kInt64))
               .to(b.x.device());
  auto ab = alpha_bar.index_select(0, t).view({-1, 1, 1});
  auto noisy = ab.sqrt() * b.x + (1 - ab).sqrt() * torch::randn_like(b.x);
  if (b.pad.defined()) noisy = noisy.masked_fill(b.pad.unsqueeze(-1), 0.0);
  TorchConditions c = conditions_of(b);
  drop_conditions(c, cond_dropout, B);
  drop_conditions(c, frame_dropout, B, true);
  auto sc = torch::zeros_like(b.x);
  if (net->arch.self_condition && self_cond_allowed && torch::rand({1}).item<float>() < 0.5f) {
    torch::NoGradGuard ng;
    sc = sampled_x0(net, net->forward(noisy, sc, t, b.pad, c)).clamp(-1, 1).detach();
  }
  auto pred = net->forward(noisy, sc, t, b.pad, c);
  if (used) *used = std::move(c);
  return pred;
}

// The pose columns of the hips, knees, ankles and feet (all 12 values of each; int64 on `device`).
torch::Tensor leg_columns(const torch::Device& device) {
  std::vector<std::int64_t> cols;
  for (int j : {kLeftHip, kRightHip, kLeftKnee, kRightKnee, kLeftAnkle, kRightAnkle, kLeftFoot, kRightFoot})
    for (int v = 0; v < kPoseJointDim; ++v) cols.push_back(pose_offset(j, v));
  return torch::tensor(cols, torch::kInt64).to(device);
}

// One diffusion loss evaluation on a batch (training mode decides dropout).
torch::Tensor diffusion_batch_loss(TorchStageNetwork& net, const StageData& b, const torch::Tensor& alpha_bar,
                                   double cond_dropout, double length_weight, bool self_cond_allowed, double t_power,
                                   double foot_weight = 0, double bone_weight = 0, double fk_weight = 0,
                                   double fk_foot_weight = 0, double frame_dropout = 0, double velocity_weight = 0,
                                   double foot_min_speed = 0, double wta_epsilon = 0.05, double wta_legs = 0) {
  TorchConditions c;
  auto pred = predict_x0(net, b, alpha_bar, cond_dropout, self_cond_allowed, t_power, &c, -1, frame_dropout);
  torch::Tensor loss;
  if (net->arch.hypotheses > 1) {
    // Training: relaxed winner-takes-all (TrainOptions::wta_epsilon), the wins counted; held
    // out: the error of a hypothesis drawn with the weights, in expectation (what a sample errs).
    const auto all = hypotheses_of(net, pred);
    const auto err = hypothesis_l1(all, b.x, b.pad);  // [B, K]
    const int K = net->arch.hypotheses;
    torch::Tensor k;
    if (net->is_training()) {
      // The winner: the nearest over all values, the legs' error weighted in by wta_legs.
      auto judge = err.detach();
      if (wta_legs > 0) {
        const auto legs = leg_columns(all.device());
        judge = judge + wta_legs * hypothesis_l1(all.detach().index_select(3, legs), b.x.index_select(2, legs), b.pad);
      }
      k = std::get<1>(judge.min(1));
      loss = ((1 - wta_epsilon) * err.gather(1, k.unsqueeze(1)).squeeze(1) + wta_epsilon * err.mean(1)).mean();
      torch::NoGradGuard ng;
      net->hypothesis_wins.mul_(0.99).add_(torch::one_hot(k, K).to(torch::kFloat32).mean(0), 0.01);
    } else {
      const auto w = torch::tensor(hypothesis_weights(net), torch::kFloat64).to(torch::kFloat32).to(err.device());
      loss = (err * w.unsqueeze(0)).sum(1).mean();
      k = draw_hypotheses(net, pred.size(0), pred.device());
    }
    pred = pick_hypotheses(all, k);  // the pose terms below judge that hypothesis
  } else {
    loss = masked_l1(pred, b.x, b.pad);
  }
  if (net->arch.length_classes > 0 && b.length.defined())
    loss = loss + length_weight * torch::cross_entropy_loss(net->length_logits(c), b.length);
  if (foot_weight > 0) loss = loss + foot_weight * foot_drift_loss(pred, b.x, b.frame, b.norm, foot_min_speed);
  if (bone_weight > 0) loss = loss + bone_weight * bone_length_loss(pred, b.x, b.norm);
  if (fk_weight > 0) loss = loss + fk_weight * fk_consistency_loss(pred, b.x, b.norm);
  if (fk_foot_weight > 0) loss = loss + fk_foot_weight * rotation_foot_drift_loss(pred, b.x, b.frame, b.norm);
  if (velocity_weight > 0) loss = loss + velocity_weight * velocity_loss(pred, b.x, b.pad);
  return loss;
}

torch::Tensor batch_index(std::int64_t n, int batch) { return torch::randint(n, {batch}, torch::kInt64); }

// Field `field` (kPosePosition, kPoseForward, kPoseUp) of `joints` in `pose` ([B, N, 264]
// normalized), denormalized as Normalization::denormalize does (x · scale + offset):
// [B, N, joints, 3].
torch::Tensor joint_fields(const torch::Tensor& pose, const std::vector<int>& joints, int field,
                           const Normalization& norm) {
  std::vector<std::int64_t> cols;
  std::vector<float> scale, offset;
  for (int j : joints)
    for (int k = 0; k < 3; ++k) {
      const int c = pose_offset(j, field + k);
      cols.push_back(c);
      const float range = norm.max[c] - norm.min[c] > 1e-8f ? norm.max[c] - norm.min[c] : 1.0f;
      scale.push_back(range / 2.0f * norm.std[c]);
      offset.push_back((range / 2.0f + norm.min[c]) * norm.std[c] + norm.mean[c]);
    }
  const auto dev = pose.device();
  const auto idx = torch::tensor(cols, torch::kInt64).to(dev);
  const auto p = pose.index_select(2, idx) * torch::tensor(scale).to(dev) + torch::tensor(offset).to(dev);
  return p.view({pose.size(0), pose.size(1), static_cast<std::int64_t>(joints.size()), 3});
}
torch::Tensor joint_positions(const torch::Tensor& pose, const std::vector<int>& joints, const Normalization& norm) {
  return joint_fields(pose, joints, kPosePosition, norm);
}

// Rotation matrices [..., 3, 3] (columns x, up, forward) from forward and up vectors [..., 3],
// as rotation_from_forward_up (motion/rotation.h): up normalized, forward made orthogonal.
torch::Tensor rotations_from_forward_up(const torch::Tensor& f, const torch::Tensor& u) {
  const auto un = u / u.norm(2, -1, true).clamp_min(1e-8);
  auto fo = f - (f * un).sum(-1, true) * un;
  fo = fo / fo.norm(2, -1, true).clamp_min(1e-8);
  return torch::stack({torch::cross(un, fo, -1), un, fo}, -1);
}

const std::vector<int>& all_joints() {
  static const std::vector<int> j = [] {
    std::vector<int> v(kJoints);
    for (int i = 0; i < kJoints; ++i) v[i] = i;
    return v;
  }();
  return j;
}

// Children and their parents (the 21 bones), as index tensors on `dev`.
std::pair<torch::Tensor, torch::Tensor> bones_on(torch::Device dev) {
  std::vector<std::int64_t> child, parent;
  for (int j = 0; j < kJoints; ++j)
    if (kJointParents[j] >= 0) {
      child.push_back(j);
      parent.push_back(kJointParents[j]);
    }
  return {torch::tensor(child, torch::kInt64).to(dev), torch::tensor(parent, torch::kInt64).to(dev)};
}

// The two pose terms' inputs: poses and their data of one shape [B, N, 264], a pose normalization.
void check_pose_pair(const torch::Tensor& pose, const torch::Tensor& target, const Normalization& norm,
                     const char* term) {
  if (!pose.defined() || pose.dim() != 3 || pose.size(2) != kPoseDim || !target.defined() ||
      target.sizes() != pose.sizes())
    throw Error(std::string(term) + ": needs poses and their data [B, N, 264]");
  if (norm.mean.size() != kPoseDim) throw Error(std::string(term) + ": needs the stage's pose normalization (264 values)");
}

// The data's bones (parent to child joint, [B, N, 21, 3], in the order of bones_on) in their
// data parents' frames — mocap: rotations and joints agree exactly — turned by the predicted
// parent rotations of `pose`: where the pose's own rotations put each bone.
torch::Tensor bones_by_rotation(const torch::Tensor& pose, const torch::Tensor& target, const Normalization& norm) {
  const auto [ci, pi] = bones_on(pose.device());
  const auto& all = all_joints();
  auto parent_rotation = [&](const torch::Tensor& x) {
    return rotations_from_forward_up(joint_fields(x, all, kPoseForward, norm), joint_fields(x, all, kPoseUp, norm))
        .index_select(2, pi);  // [B, N, 21, 3, 3]
  };
  const auto data = target.detach();
  const auto p = joint_positions(data, all, norm);
  const auto bone = p.index_select(2, ci) - p.index_select(2, pi);
  const auto local = torch::matmul(parent_rotation(data).transpose(-1, -2), bone.unsqueeze(-1));
  return torch::matmul(parent_rotation(pose), local).squeeze(-1);
}

// The ankles and feet, left then right (foot_drift_loss's joints).
const std::vector<int>& foot_joints() {
  static const std::vector<int> j = {kLeftAnkle, kLeftFoot, kRightAnkle, kRightFoot};
  return j;
}

void check_foot_inputs(const torch::Tensor& pose, const torch::Tensor& target, const torch::Tensor& frame,
                       const Normalization& norm, const char* term) {
  if (!pose.defined() || pose.dim() != 3 || pose.size(2) != kPoseDim || !frame.defined() || frame.dim() != 3 ||
      frame.size(2) != kFrameCondDim || frame.size(1) != pose.size(1) || !target.defined() ||
      target.sizes() != pose.sizes())
    throw Error(std::string(term) +
                ": needs infilling poses and their data [B, N, 264] and frame conditions [B, N, 437]");
  if (norm.mean.size() != kPoseDim) throw Error(std::string(term) + ": needs the stage's pose normalization (264 values)");
}

// foot_drift_loss's measure (trainer.h) of foot positions `p` [B, N, 4, 3] (foot_joints, each in
// its frame's root frame): the planted drift between frames 5 apart.
torch::Tensor planted_drift(const torch::Tensor& p, const torch::Tensor& target, const torch::Tensor& frame,
                            const Normalization& norm, double min_root_speed = 0) {
  const std::int64_t N = p.size(1), gap = kWindowStep;
  const auto zero = p.sum() * 0.0;
  if (N <= gap) return zero;
  // Each joint's side's ankle contact label.
  const int side[4] = {kStateContacts + 3, kStateContacts + 3, kStateContacts + 4, kStateContacts + 4};
  const auto dev = p.device();
  // The data's ankles on the floor (each joint takes its side's ankle): [B, N, 4].
  const auto data_y = joint_positions(target.detach(), foot_joints(), norm).select(3, 1);
  const auto ankle_y = torch::stack({data_y.select(2, 0), data_y.select(2, 0), data_y.select(2, 2), data_y.select(2, 2)}, 2);
  const auto on_floor = (ankle_y <= kFootFloorHeight).to(p.scalar_type());
  const auto prev = p.slice(1, 0, N - gap), cur = p.slice(1, gap, N);
  // Frame i's window sample at offset −gap: root(i − gap) in root(i)'s frame (x, z, fx, fz).
  const int w0 = kWindowSampleDim * (kWindowCentre - 1);
  const auto rel = frame.slice(1, gap, N).slice(2, w0, w0 + 4).unsqueeze(2);  // [B, N − gap, 1, 4]
  const auto rx = rel.select(3, 0), rz = rel.select(3, 1), fx = rel.select(3, 2), fz = rel.select(3, 3);
  const auto px = prev.select(3, 0), py = prev.select(3, 1), pz = prev.select(3, 2);
  // relative_root's frame: x along right = (f.z, −f.x), z along the facing; the earlier root's
  // right axis is (fz, −fx) and its facing (fx, fz) in the later frame.
  const auto x = rx + px * fz + pz * fx, z = rz - px * fx + pz * fz;
  const auto d = ((x - cur.select(3, 0)).square() + (py - cur.select(3, 1)).square() +
                  (z - cur.select(3, 2)).square() + 1e-10)
                     .sqrt();
  std::vector<std::int64_t> side_cols(side, side + 4);
  const auto sidx = torch::tensor(side_cols, torch::kInt64).to(dev);
  const auto contact = frame.index_select(2, sidx).clamp(0, 1) * on_floor;  // [B, N, 4]
  auto w = contact.slice(1, 0, N - gap) * contact.slice(1, gap, N);
  // Only where the root moves at least min_root_speed between the two frames (m/s at the features' fps, kDatasetFps).
  if (min_root_speed > 0)
    w = w * ((rx.square() + rz.square()).sqrt() > min_root_speed * static_cast<double>(gap) / kDatasetFps).to(p.scalar_type());
  return (w * d).sum() / w.sum().clamp_min(1e-6) + zero;
}

}  // namespace

torch::Tensor bone_length_loss(const torch::Tensor& pose, const torch::Tensor& target, const Normalization& norm) {
  check_pose_pair(pose, target, norm, "bone_length_loss");
  const auto [ci, pi] = bones_on(pose.device());
  auto lengths = [&](const torch::Tensor& x) {
    const auto p = joint_positions(x, all_joints(), norm);
    return (p.index_select(2, ci) - p.index_select(2, pi)).square().sum(3).add(1e-10).sqrt();  // [B, N, bones]
  };
  return (lengths(pose) - lengths(target.detach())).abs().mean();
}

torch::Tensor fk_consistency_loss(const torch::Tensor& pose, const torch::Tensor& target, const Normalization& norm) {
  check_pose_pair(pose, target, norm, "fk_consistency_loss");
  const auto [ci, pi] = bones_on(pose.device());
  const auto p = joint_positions(pose, all_joints(), norm);
  const auto bone = p.index_select(2, ci) - p.index_select(2, pi);  // [B, N, 21, 3]
  return ((bone - bones_by_rotation(pose, target, norm)).square().sum(-1) + 1e-10).sqrt().mean();
}

torch::Tensor foot_drift_loss(const torch::Tensor& pose, const torch::Tensor& target, const torch::Tensor& frame,
                              const Normalization& norm, double min_root_speed) {
  check_foot_inputs(pose, target, frame, norm, "foot_drift_loss");
  return planted_drift(joint_positions(pose, foot_joints(), norm), target, frame, norm, min_root_speed);
}

torch::Tensor rotation_foot_positions(const torch::Tensor& pose, const torch::Tensor& target, const Normalization& norm) {
  check_pose_pair(pose, target, norm, "rotation_foot_positions");
  // Down each leg from the predicted pelvis: bone k of bones_on is the one of joint k + 1
  // (every joint but the pelvis has a parent, parents come first).
  const auto by_rotation = bones_by_rotation(pose, target, norm);
  const auto pelvis = joint_positions(pose, {kPelvis}, norm).select(2, 0);  // [B, N, 3]
  std::vector<torch::Tensor> at(kJoints);
  at[kPelvis] = pelvis;
  std::vector<torch::Tensor> out;
  for (int j : foot_joints()) {
    std::vector<int> chain;
    for (int k = j; k != kPelvis; k = kJointParents[static_cast<std::size_t>(k)]) chain.push_back(k);
    for (auto it = chain.rbegin(); it != chain.rend(); ++it) {
      const auto k = static_cast<std::size_t>(*it);
      if (!at[k].defined()) at[k] = at[static_cast<std::size_t>(kJointParents[k])] + by_rotation.select(2, *it - 1);
    }
    out.push_back(at[static_cast<std::size_t>(j)]);
  }
  return torch::stack(out, 2);
}

torch::Tensor rotation_foot_drift_loss(const torch::Tensor& pose, const torch::Tensor& target, const torch::Tensor& frame,
                                       const Normalization& norm) {
  check_foot_inputs(pose, target, frame, norm, "rotation_foot_drift_loss");
  return planted_drift(rotation_foot_positions(pose, target, norm), target, frame, norm);
}

torch::Tensor velocity_loss(const torch::Tensor& pose, const torch::Tensor& target, const torch::Tensor& pad) {
  if (pose.dim() != 3 || pose.sizes() != target.sizes())
    throw Error("velocity_loss: pose and target must be the same [B, N, D] shape");
  if (pose.size(1) < 2) return (pose * 0).sum();
  const auto d = (pose.slice(1, 1) - pose.slice(1, 0, -1)) - (target.slice(1, 1) - target.slice(1, 0, -1));
  if (!pad.defined()) return d.abs().mean();
  auto w = (~(pad.slice(1, 1) | pad.slice(1, 0, -1))).to(torch::kFloat32).unsqueeze(-1);  // [B, N-1, 1]
  return (d.abs() * w).sum() / (w.sum() * pose.size(2)).clamp_min(1);
}

torch::Tensor foot_jitter(const torch::Tensor& pose, const Normalization& norm) {
  const auto p = joint_positions(pose, {kLeftAnkle, kLeftFoot, kRightAnkle, kRightFoot}, norm);  // [B, N, 4, 3]
  if (p.size(1) < 3) return (p * 0).sum();
  return (p.slice(1, 1, -1) - 0.5 * (p.slice(1, 0, -2) + p.slice(1, 2))).norm(2, -1).mean();
}

namespace {

// The means over `data`, in batches of 64, of the n values `per_batch(batch, alpha_bar)` gives for
// each batch (each weighted by its samples), the network in eval mode and the noise seeded: the
// loop of every held-out measure below.
template <class PerBatch>
std::vector<double> held_out_means(TorchStageNetwork& net, const StageData& data, std::uint64_t seed, std::size_t n,
                                   PerBatch per_batch) {
  torch::NoGradGuard ng;
  const bool was_training = net->is_training();
  net->eval();
  torch::manual_seed(seed);
  const auto alpha_bar = alpha_bar_table(net->arch.train_steps, data.x.device());
  std::vector<double> sum(n, 0.0);
  std::int64_t count = 0;
  for (std::int64_t i = 0; i < data.size(); i += 64) {
    const auto idx = torch::arange(i, std::min<std::int64_t>(i + 64, data.size()), torch::kInt64);
    const std::vector<double> v = per_batch(data.select(idx), alpha_bar);
    for (std::size_t k = 0; k < n; ++k) sum[k] += v[k] * static_cast<double>(idx.size(0));
    count += idx.size(0);
  }
  if (was_training) net->train();
  for (double& x : sum) x = count ? x / static_cast<double>(count) : 0.0;
  return sum;
}

}  // namespace

PoseTerms validation_pose_terms(TorchStageNetwork& net, const StageData& data, std::uint64_t seed) {
  const auto m = held_out_means(net, data, seed, 7, [&](const StageData& b, const torch::Tensor& alpha_bar) {
    const auto pred = sampled_x0(net, predict_x0(net, b, alpha_bar, 0.0, false, 1.0));
    return std::vector<double>{foot_drift_loss(pred, b.x, b.frame, b.norm).item<double>(),
                               foot_drift_loss(b.x, b.x, b.frame, b.norm).item<double>(),
                               bone_length_loss(pred, b.x, b.norm).item<double>(),
                               fk_consistency_loss(pred, b.x, b.norm).item<double>(),
                               rotation_foot_drift_loss(pred, b.x, b.frame, b.norm).item<double>(),
                               foot_jitter(pred, b.norm).item<double>(),
                               foot_jitter(b.x, b.norm).item<double>()};
  });
  PoseTerms r;
  r.foot_drift = m[0];
  r.foot_drift_of_data = m[1];
  r.bone_error = m[2];
  r.fk_error = m[3];
  r.rotation_foot_drift = m[4];
  r.foot_jitter = m[5];
  r.foot_jitter_of_data = m[6];
  return r;
}

double diffusion_loss(TorchStageNetwork& net, const StageData& data, std::uint64_t seed) {
  return held_out_means(net, data, seed, 1, [&](const StageData& b, const torch::Tensor& alpha_bar) {
    return std::vector<double>{diffusion_batch_loss(net, b, alpha_bar, 0.0, 0.0, false, 1.0).item<double>()};
  })[0];
}

HypothesisSpread hypothesis_spread(TorchStageNetwork& net, const StageData& data, std::uint64_t seed) {
  const int K = net->arch.hypotheses;
  if (K <= 1) throw Error("hypothesis_spread: the network has one hypothesis");
  const auto m = held_out_means(net, data, seed, 2, [&](const StageData& b, const torch::Tensor& alpha_bar) {
    const auto all = hypotheses_of(net, predict_x0(net, b, alpha_bar, 0.0, false, 1.0));
    double apart = 0;
    for (int k = 1; k < K; ++k)
      for (int j = 0; j < k; ++j)
        apart += hypothesis_l1(all.select(2, k).unsqueeze(2), all.select(2, j), b.pad).mean().item<double>();
    return std::vector<double>{std::get<0>(hypothesis_l1(all, b.x, b.pad).min(1)).mean().item<double>(),
                               apart / (K * (K - 1) / 2)};
  });
  HypothesisSpread r;
  r.nearest = m[0];
  r.apart = m[1];
  return r;
}

std::vector<int> noise_sweep_steps(int train_steps) {
  std::vector<int> out;
  for (int t : {0, 100, 200, 400, 700, 999}) {
    const int s = std::min(train_steps - 1, static_cast<int>(std::lround(t * (train_steps - 1) / 999.0)));
    if (out.empty() || s > out.back()) out.push_back(s);
  }
  return out;
}

std::vector<double> validation_loss_by_t(TorchStageNetwork& net, const StageData& data, const std::vector<int>& steps,
                                         std::uint64_t seed) {
  std::vector<double> out;
  for (int t : steps) {
    if (t < 0 || t >= net->arch.train_steps) throw Error("validation_loss_by_t: step " + std::to_string(t) + " out of range");
    out.push_back(held_out_means(net, data, seed, 1, [&](const StageData& b, const torch::Tensor& alpha_bar) {
      const auto pred = sampled_x0(net, predict_x0(net, b, alpha_bar, 0.0, false, 1.0, nullptr, t));
      return std::vector<double>{masked_l1(pred, b.x, b.pad).item<double>()};
    })[0]);  // the same noise at every t
  }
  return out;
}

TrainResult train_diffusion_stage(TorchStageNetwork& net, const StageData& train, const StageData* val,
                                  const TrainOptions& opt) {
  if (opt.wta_legs > 0 && (net->arch.hypotheses <= 1 || net->arch.output_dim != kPoseDim))
    throw Error("--wta-legs needs several hypotheses (--hypotheses) on a pose stage (infilling, milestone poses)");
  if (!train.x.defined() || train.x.dim() != 3 || train.x.size(2) != net->arch.input_dim)
    throw Error("train: data must be [samples, tokens, " + std::to_string(net->arch.input_dim) + "]");
  const auto alpha_bar = alpha_bar_table(net->arch.train_steps, train.x.device());
  // The x_t kernel's tables (zero at the start) in their own group, at their own rate.
  std::vector<torch::Tensor> rest, kernel;
  for (const auto& p : net->named_parameters())
    (p.key().rfind("head.xt_kernel", 0) == 0 ? kernel : rest).push_back(p.value());
  std::vector<torch::optim::OptimizerParamGroup> groups{torch::optim::OptimizerParamGroup(rest)};
  if (!kernel.empty())
    groups.emplace_back(kernel, std::make_unique<torch::optim::AdamOptions>(opt.lr * opt.xt_kernel_lr_scale));
  torch::optim::Adam adam(groups, torch::optim::AdamOptions(opt.lr));
  Loop loop(opt, *net, adam);
  loop.group_scale = {1.0, opt.xt_kernel_lr_scale};
  net->train();
  for (int step = loop.start; loop.more(step); ++step) {
    const StageData b = train.select(batch_index(train.size(), opt.batch));
    auto loss = diffusion_batch_loss(net, b, alpha_bar, opt.cond_dropout, opt.length_weight, true, opt.t_power,
                                     opt.foot_weight, opt.bone_weight, opt.fk_weight, opt.fk_foot_weight,
                                     opt.frame_dropout, opt.velocity_weight, opt.foot_min_speed, opt.wta_epsilon,
                                     opt.wta_legs);
    adam.zero_grad();
    loss.backward();
    loop.set_lr(step);
    adam.step();
    loop.after_step(step, loss.item<double>());
  }
  net->eval();
  TrainResult r = loop.finish();
  if (!loop.ema.empty()) {
    if (val && val->size()) r.validation_loss_raw = diffusion_loss(net, *val, opt.seed + 7);
    loop.use_ema();
  }
  if (val && val->size()) r.validation_loss = diffusion_loss(net, *val, opt.seed + 7);
  return r;
}

torch::Tensor vq_codes(TorchPartVqVae& vq, const torch::Tensor& x) {
  torch::NoGradGuard ng;
  return vq->nearest(vq->encode(x));
}

namespace {
std::pair<torch::Tensor, torch::Tensor> vq_losses(TorchPartVqVae& vq, const torch::Tensor& x, double beta,
                                                  torch::Tensor* z_out, torch::Tensor* codes_out) {
  auto z = vq->encode(x);
  auto codes = vq->nearest(z.detach());
  // Gather the chosen code vectors: [B, P, L].
  const auto P = vq->codebooks.size(0);
  auto parts = torch::arange(P, torch::kInt64).unsqueeze(0).expand_as(codes);
  auto zq = vq->codebooks.index({parts, codes});
  auto st = z + (zq - z).detach();  // straight-through
  auto recon = torch::l1_loss(vq->decode(st), x);
  auto commit = beta * torch::mse_loss(z, zq.detach());
  if (z_out) *z_out = z;
  if (codes_out) *codes_out = codes;
  return {recon, commit};
}
}  // namespace

TrainResult train_vq(TorchPartVqVae& vq, const StageData& train, const StageData* val, const TrainOptions& opt) {
  torch::optim::AdamW optim(vq->parameters(), torch::optim::AdamWOptions(opt.lr).weight_decay(opt.weight_decay));
  Loop loop(opt, *vq, optim);
  vq->train();
  // Start the codebooks at encodings of real samples (avoids dead codes from the start).
  if (loop.start == 0) {
    torch::NoGradGuard ng;
    auto z = vq->encode(train.x.index_select(0, batch_index(train.size(), vq->arch.codes).to(train.x.device())));
    vq->codebooks.copy_(z.transpose(0, 1));
    vq->embed_sum.copy_(vq->codebooks);
  }
  for (int step = loop.start; loop.more(step); ++step) {
    const auto x = train.x.index_select(0, batch_index(train.size(), opt.batch).to(train.x.device()));
    torch::Tensor z, codes;
    auto [recon, commit] = vq_losses(vq, x, opt.beta, &z, &codes);
    auto loss = recon + commit;
    optim.zero_grad();
    loss.backward();
    loop.set_lr(step);
    optim.step();
    vq->ema_update(z, codes);
    loop.after_step(step, recon.item<double>());
  }
  vq->eval();
  TrainResult r = loop.finish();
  if (val && val->size()) {
    torch::NoGradGuard ng;
    r.validation_loss = vq_losses(vq, val->x, opt.beta, nullptr, nullptr).first.item<double>();
  }
  return r;
}

namespace {
torch::Tensor gpt_inputs(const torch::Tensor& codes, int k) {
  // Token i: one-hot of code i − 1 in slot i − 1; token 0 zeros.
  const auto B = codes.size(0), n = codes.size(1);
  auto in = torch::zeros({B, n, n * k}, codes.options().dtype(torch::kFloat32));
  for (std::int64_t i = 1; i < n; ++i)
    in.select(1, i).scatter_(1, (codes.select(1, i - 1) + (i - 1) * k).unsqueeze(1), 1.0);
  return in;
}

torch::Tensor gpt_loss(TorchStageNetwork& gpt, const StageData& b, double cond_dropout) {
  const int k = gpt->arch.output_dim;
  TorchConditions c = conditions_of(b);
  drop_conditions(c, cond_dropout, b.size());
  auto t = torch::zeros({b.size()}, b.codes.options().dtype(torch::kInt64));
  auto in = gpt_inputs(b.codes, k);
  auto logits = gpt->forward(in, torch::Tensor(), t, {}, c);  // [B, n, k]
  return torch::cross_entropy_loss(logits.reshape({-1, k}), b.codes.reshape({-1}));
}
}  // namespace

TrainResult train_gpt(TorchStageNetwork& gpt, const StageData& train, const StageData* val, const TrainOptions& opt) {
  if (!train.codes.defined()) throw Error("train_gpt: the samples have no codes");
  torch::optim::AdamW optim(gpt->parameters(), torch::optim::AdamWOptions(opt.lr).weight_decay(opt.weight_decay));
  Loop loop(opt, *gpt, optim);
  gpt->train();
  for (int step = loop.start; loop.more(step); ++step) {
    const StageData b = train.select(batch_index(train.size(), opt.batch));
    auto loss = gpt_loss(gpt, b, opt.cond_dropout);
    optim.zero_grad();
    loss.backward();
    loop.set_lr(step);
    optim.step();
    loop.after_step(step, loss.item<double>());
  }
  gpt->eval();
  TrainResult r = loop.finish();
  if (val && val->size() && val->codes.defined()) {
    torch::NoGradGuard ng;
    r.validation_loss = gpt_loss(gpt, *val, 0.0).item<double>();
  }
  return r;
}

std::vector<double> train_denoiser(TorchStageNetwork& net, const torch::Tensor& x0, const TrainOptions& opt) {
  StageData d;
  d.x = x0;
  for (std::int64_t i = 0; i < x0.size(0); ++i) d.take.push_back("fixed");
  TrainOptions o = opt;
  o.cond_dropout = 0;
  return train_diffusion_stage(net, d, nullptr, o).losses;
}

}  // namespace waymark
