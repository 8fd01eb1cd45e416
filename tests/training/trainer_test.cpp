// The training loops on small synthetic data: the conditioned diffusion loop with a length
// head, the VQ-VAE and the GPT each cut their loss; checkpoints resume where they stopped;
// and `waymark train` end to end on a few SAMP takes (skipped without ../shared/data).
#include "motion/skeleton.h"
#include "training/trainer.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>

#include "core/error.h"
#include "core/safetensors.h"
#include "diffusion/model.h"
#include "diffusion/vq.h"
#include "motion/representation.h"
#include "motion/stage_layout.h"
#include "test_util.h"
#include "training/stage_data.h"

namespace waymark {
namespace {
namespace fs = std::filesystem;

double mean(const std::vector<double>& v, std::size_t from, std::size_t n) {
  double s = 0;
  for (std::size_t i = from; i < from + n; ++i) s += v[i];
  return s / static_cast<double>(n);
}

// 96 samples of 6 tokens × 4 values whose shape is set by a 3-value condition.
StageData synthetic(bool with_length) {
  StageData d;
  d.stage = "synthetic";
  auto c = torch::rand({96, 3}) * 2 - 1;
  auto tok = torch::arange(6).to(torch::kFloat32).view({1, 6, 1});
  auto ch = torch::arange(4).to(torch::kFloat32).view({1, 1, 4});
  d.x = 0.8 * torch::sin(0.5 * tok * (1 + c.select(1, 0).view({-1, 1, 1})) + ch + 2 * c.select(1, 1).view({-1, 1, 1}));
  d.prefix = {c};
  if (with_length) {
    // As in milestone_points: the first prefix token is K's one-hot (the length head replaces it).
    d.length = (c.select(1, 2) > 0).to(torch::kInt64) + 3;  // K 3 or 4 from the condition
    d.prefix.insert(d.prefix.begin(), torch::one_hot(d.length, 6).to(torch::kFloat32));
  }
  for (int i = 0; i < 96; ++i) d.take.push_back("t" + std::to_string(i % 4));
  return d;
}

// synthetic(false) with a random sign per sample on its last two values: half of each sample
// that no condition tells.
StageData signed_synthetic() {
  StageData d = synthetic(false);
  const auto sign = torch::randint(2, {96, 1, 1}).to(torch::kFloat32) * 2 - 1;
  d.x = d.x * torch::cat({torch::ones({96, 1, 2}), sign.expand({96, 1, 2})}, 2).expand({96, 6, 4});
  return d;
}

// The network's input layer (x_t and the self-condition) zero and frozen: it sees only its conditions.
void cut_off_input(TorchStageNetwork& net) {
  {
    torch::NoGradGuard ng;
    net->input->weight.zero_();
    net->input->bias.zero_();
  }
  net->input->weight.set_requires_grad(false);
  net->input->bias.set_requires_grad(false);
}

// The small tests' training: `steps` steps of batch 32 at lr 2e-3.
TrainOptions quick_options(int steps) {
  TrainOptions o;
  o.steps = steps;
  o.batch = 32;
  o.lr = 2e-3;
  return o;
}

Architecture small_arch(bool length) {
  Architecture a;
  a.stage = "synthetic";
  a.input_dim = a.output_dim = 4;
  a.d_model = 32;
  a.layers = 2;
  a.heads = 4;
  a.ff = 64;
  a.prefix = {3};
  a.max_tokens = 8;
  if (length) {
    a.prefix = {6, 3};
    a.length_classes = 6;
    a.length_min = 3;
  }
  return a;
}

TEST(Trainer, ConditionedDiffusionWithLengthHeadLearnsAndResumes) {
  torch::manual_seed(1);
  const StageData d = synthetic(true);
  auto [train, val] = split_holdout(d, {"t3"});
  EXPECT_EQ(train.size(), 72);
  EXPECT_EQ(val.size(), 24);
  {
    // A held-out take's mirror image (dataset build --mirror) is held out with it.
    StageData m = d;
    for (std::size_t i = 0; i < m.take.size(); i += 2) m.take[i] += kMirroredTakeSuffix;
    auto [mt, mv] = split_holdout(m, {"t3"});
    EXPECT_EQ(mt.size(), 72);
    EXPECT_EQ(mv.size(), 24);
    auto [nt, nv] = split_holdout(m, {"t3~mirrored"});  // a name, not a pattern
    EXPECT_EQ(nv.size(), 0);
    // So are its bent copies (dataset build --bent-copies), of the take and of its mirror.
    StageData bent = d;
    for (std::size_t i = 0; i < bent.take.size(); ++i)
      bent.take[i] += i % 3 == 0 ? std::string(kMirroredTakeSuffix) + kBentTakeSuffix + "2" : i % 3 == 1 ? std::string(kBentTakeSuffix) + "13" : "";
    auto [bt, bv] = split_holdout(bent, {"t3"});
    EXPECT_EQ(bt.size(), 72);
    EXPECT_EQ(bv.size(), 24);
  }
  EXPECT_EQ(source_take_name("walk~bent"), "walk~bent");  // no copy number: a name of its own
  EXPECT_EQ(source_take_name("walk~bent1x"), "walk~bent1x");
  EXPECT_EQ(source_take_name("~bent1"), "~bent1");
  test::TempDir dir;
  TorchStageNetwork net(small_arch(true), 0.0);
  TrainOptions o = quick_options(300);
  o.length_weight = 0.1;  // large enough to move the head in a few hundred steps
  o.checkpoint = dir / "ckpt";
  o.checkpoint_every = 150;
  const TrainResult r = train_diffusion_stage(net, train, &val, o);
  ASSERT_EQ(r.losses.size(), 300u);
  const double first = mean(r.losses, 0, 50), last = mean(r.losses, 250, 50);
  std::printf("  conditioned diffusion: loss %.4f -> %.4f, validation %.4f\n", first, last, r.validation_loss);
  EXPECT_LT(last, first / 1.5);
  EXPECT_GT(r.validation_loss, 0);
  ASSERT_TRUE(fs::exists(dir / "ckpt/step.txt"));
  EXPECT_EQ(test::read_text(dir / "ckpt/step.txt"), "300\n");
  // The length head learned K from the condition (3 vs 4): mostly right on the held-out set.
  double acc = 0;
  {
    torch::NoGradGuard ng;
    net->eval();
    TorchConditions c;
    c.prefix = val.prefix;
    const auto pred = net->length_logits(c).argmax(1);
    acc = (pred == val.length).to(torch::kFloat32).mean().item<double>();
  }
  std::printf("  length head accuracy on held-out samples: %.2f\n", acc);
  EXPECT_GT(acc, 0.75);
  // Resume: a new network continues from the checkpoint to 400 steps.
  TorchStageNetwork again(small_arch(true), 0.0);
  TrainOptions o2 = o;
  o2.steps = 400;
  o2.resume = true;
  const TrainResult r2 = train_diffusion_stage(again, train, &val, o2);
  EXPECT_EQ(r2.first_step, 300);
  EXPECT_EQ(r2.losses.size(), 100u);
  EXPECT_LT(mean(r2.losses, 0, 50), first / 1.5);  // it starts trained, not from scratch
  EXPECT_EQ(test::read_text(dir / "ckpt/step.txt"), "400\n");
}

TEST(Trainer, NoiseSweepIsFlatForANetworkThatIgnoresXtAndFallsForOneThatReadsIt) {
  EXPECT_EQ(noise_sweep_steps(1000), (std::vector<int>{0, 100, 200, 400, 700, 999}));
  EXPECT_EQ(noise_sweep_steps(50), (std::vector<int>{0, 5, 10, 20, 34, 49}));
  EXPECT_EQ(noise_sweep_steps(3), (std::vector<int>{0, 1, 2}));
  torch::manual_seed(2);
  const StageData d = synthetic(false);
  const std::vector<int> ts = noise_sweep_steps(1000);
  // x_t and t cut off (input and time weights zero): the same x̂₀ at every t, a flat row.
  TorchStageNetwork blind(small_arch(false), 0.0);
  {
    torch::NoGradGuard ng;
    blind->input->weight.zero_();
    blind->time->linear2->weight.zero_();
    blind->time->linear2->bias.zero_();
  }
  const std::vector<double> flat = validation_loss_by_t(blind, d, ts, 5);
  ASSERT_EQ(flat.size(), ts.size());
  for (double v : flat) EXPECT_NEAR(v, flat[0], 1e-6 * flat[0]);
  EXPECT_GT(flat[0], 0.05);
  // The posterior skip passes x_t at low noise: far below its own error at t = 999.
  Architecture a = small_arch(false);
  a.skip_sigma = 0.05;
  a.skip_posterior = true;
  TorchStageNetwork reads(a, 0.0);
  const std::vector<double> by_t = validation_loss_by_t(reads, d, ts, 5);
  std::printf("  x̂₀ L1 by t, x_t cut off: %.4f .. %.4f; posterior skip: %.4f (t 0) .. %.4f (t 999)\n", flat.front(),
              flat.back(), by_t.front(), by_t.back());
  EXPECT_LT(by_t.front(), 0.1 * by_t.back());
  EXPECT_LT(by_t[1], by_t.back());
  EXPECT_EQ(validation_loss_by_t(reads, d, ts, 5), by_t);  // the same draws for a seed
  EXPECT_THROW(validation_loss_by_t(reads, d, {1000}, 5), Error);
}

TEST(Trainer, PlainNetworkLearnsToReadXtWhereTheConditionLeavesTheDataOpen) {
  // Half of each sample is set by the condition, half is random (a sign per sample): x̂₀ can
  // only get that half from x_t, so a network that learnt anything from x_t errs far less at
  // t = 0 than at pure noise.
  torch::manual_seed(3);
  StageData d = signed_synthetic();
  TorchStageNetwork net(small_arch(false), 0.0);
  TrainOptions o = quick_options(250);
  train_diffusion_stage(net, d, nullptr, o);
  const std::vector<double> by_t = validation_loss_by_t(net, d, noise_sweep_steps(1000), 9);
  std::printf("  x̂₀ L1 by t: %.4f %.4f %.4f %.4f %.4f %.4f\n", by_t[0], by_t[1], by_t[2], by_t[3], by_t[4], by_t[5]);
  EXPECT_LT(by_t[0], 0.5 * by_t.back());
}

TEST(Trainer, HypothesesCommitToEachModeWhereOneHeadAveragesThem) {
  // Half of each sample carries a random sign that nothing the network sees tells (its input
  // layer, x_t and self-condition, is cut off): one head cannot tell the signs apart there and
  // errs by about the data's size; two hypotheses trained winner-takes-all take one sign each,
  // each winning about half of the samples, so for every sample one of them is close.
  struct Outcome {
    double nearest = 0, signed_half = 0, data = 0;  // L1 of the nearest hypothesis: all, the signed half; mean |x| there
    std::vector<double> weights;
  };
  auto run = [](int K) {
    torch::manual_seed(3);
    StageData d = signed_synthetic();
    Architecture a = small_arch(false);
    a.hypotheses = K;
    TorchStageNetwork net(a, 0.0);
    cut_off_input(net);
    TrainOptions o = quick_options(300);
    train_diffusion_stage(net, d, nullptr, o);
    torch::NoGradGuard ng;
    net->eval();
    const auto t = torch::full({96}, 500, torch::kInt64);
    TorchConditions c;
    c.prefix = d.prefix;
    const auto all = hypotheses_of(net, net->forward(torch::randn_like(d.x), torch::zeros_like(d.x), t, {}, c));
    Outcome r;
    r.nearest = std::get<0>(hypothesis_l1(all, d.x, {}).min(1)).mean().item<double>();
    r.signed_half =
        std::get<0>(hypothesis_l1(all.slice(3, 2, 4), d.x.slice(2, 2, 4), {}).min(1)).mean().item<double>();
    r.data = d.x.slice(2, 2, 4).abs().mean().item<double>();
    r.weights = hypothesis_weights(net);
    return r;
  };
  const Outcome one = run(1), two = run(2);
  std::printf("  signed half (mean |x| %.3f): one head errs %.4f, the nearest of two %.4f; all: %.4f, %.4f; weights %.2f %.2f\n",
              one.data, one.signed_half, two.signed_half, one.nearest, two.nearest, two.weights[0], two.weights[1]);
  EXPECT_GT(one.signed_half, 0.6 * one.data);
  EXPECT_LT(two.signed_half, 0.3 * one.signed_half);
  EXPECT_LT(two.nearest, 0.5 * one.nearest);
  EXPECT_GT(two.weights[0], 0.3);
  EXPECT_GT(two.weights[1], 0.3);
  EXPECT_NEAR(two.weights[0] + two.weights[1], 1.0, 1e-9);
  ASSERT_EQ(one.weights.size(), 1u);
}

TEST(Trainer, WtaLegsPartsTheHypothesesByWhatTheLegsDo) {
  // Poses (264 values) with two independent random signs nothing the network sees tells: a small
  // one on a left-knee value and a large one on ten spine, neck, head and shoulder values. Two hypotheses picked by
  // the error over all values part by the large sign and leave the knee averaged; with the legs
  // weighted in (--wta-legs) they part by the knee's sign instead.
  struct Outcome {
    double knee = 0, upper = 0;  // the nearest hypothesis' L1 on the knee value, on the ten others
  };
  const int knee = pose_offset(kLeftKnee, kPosePosition + 1);
  std::vector<std::int64_t> upper_cols;
  for (int j : {kSpine2, kSpine3, kNeck, kHead, kLeftShoulder})
    for (int v : {kPosePosition, kPosePosition + 1}) upper_cols.push_back(pose_offset(j, v));
  const auto upper = torch::tensor(upper_cols, torch::kInt64);
  auto run = [&](double legs) {
    torch::manual_seed(5);
    StageData d;
    d.stage = "synthetic";
    d.prefix = {torch::rand({96, 3}) * 2 - 1};
    d.x = torch::zeros({96, 6, kPoseDim});
    const auto sign = [] { return (torch::randint(2, {96, 1}).to(torch::kFloat32) * 2 - 1).expand({96, 6}); };
    d.x.select(2, knee).copy_(0.3 * sign());
    d.x.index_copy_(2, upper, (0.6 * sign()).unsqueeze(2).expand({96, 6, 10}).contiguous());
    for (int i = 0; i < 96; ++i) d.take.push_back("t" + std::to_string(i % 4));
    Architecture a = small_arch(false);
    a.input_dim = a.output_dim = kPoseDim;
    a.hypotheses = 2;
    TorchStageNetwork net(a, 0.0);
    cut_off_input(net);
    TrainOptions o = quick_options(300);
    o.wta_legs = legs;
    train_diffusion_stage(net, d, nullptr, o);
    torch::NoGradGuard ng;
    net->eval();
    TorchConditions c;
    c.prefix = d.prefix;
    const auto all = hypotheses_of(
        net, net->forward(torch::randn_like(d.x), torch::zeros_like(d.x), torch::full({96}, 500, torch::kInt64), {}, c));
    Outcome r;
    r.knee = std::get<0>(hypothesis_l1(all.slice(3, knee, knee + 1), d.x.slice(2, knee, knee + 1), {}).min(1))
                 .mean()
                 .item<double>();
    r.upper = std::get<0>(hypothesis_l1(all.index_select(3, upper), d.x.index_select(2, upper), {}).min(1))
                  .mean()
                  .item<double>();
    return r;
  };
  const Outcome plain = run(0), legs = run(50);
  std::printf("  nearest of two, knee (|x| 0.3) / upper body (0.6): by all values %.3f / %.3f, legs × 50 %.3f / %.3f\n",
              plain.knee, plain.upper, legs.knee, legs.upper);
  EXPECT_GT(plain.knee, 0.15);  // averaged: the knee's sign is not what parted them
  EXPECT_LT(plain.upper, 0.2);  // each hypothesis took one sign of the large values
  EXPECT_LT(legs.knee, 0.1);    // parted by the knee now
  EXPECT_GT(legs.upper, 0.25);  // and the large values averaged (nearest of two: 0.39)
  // Only with several hypotheses of a pose stage: refused for one hypothesis, and for two of a
  // stage whose values are not a pose.
  TrainOptions o = quick_options(1);
  o.wta_legs = 1;
  TorchStageNetwork single(small_arch(false), 0.0);
  EXPECT_THROW(train_diffusion_stage(single, signed_synthetic(), nullptr, o), Error);
  Architecture not_pose = small_arch(false);
  not_pose.hypotheses = 2;
  TorchStageNetwork two(not_pose, 0.0);
  EXPECT_THROW(train_diffusion_stage(two, signed_synthetic(), nullptr, o), Error);
}

TEST(Trainer, XtKernelReadsXtWhereTheTransformerCannot) {
  // As above, half of each sample only x_t can tell; the transformer's x_t input is cut off
  // (its input layer zero and frozen), so only the kernel's path reads x_t: with it the error at
  // t = 0 falls far below the one at pure noise, without it the sweep stays flat.
  auto by_t_of = [](int kernel) {
    torch::manual_seed(3);
    StageData d = signed_synthetic();
    Architecture a = small_arch(false);
    a.xt_kernel = kernel;
    a.xt_kernel_buckets = 4;
    TorchStageNetwork net(a, 0.0);
    cut_off_input(net);
    TrainOptions o = quick_options(250);
    o.xt_kernel_lr_scale = 10;
    train_diffusion_stage(net, d, nullptr, o);
    return validation_loss_by_t(net, d, noise_sweep_steps(1000), 9);
  };
  const std::vector<double> with = by_t_of(1), without = by_t_of(0);
  std::printf("  x̂₀ L1 by t with the kernel: %.4f .. %.4f; without: %.4f .. %.4f\n", with.front(), with.back(),
              without.front(), without.back());
  EXPECT_LT(with.front(), 0.5 * with.back());
  EXPECT_GT(without.front(), 0.9 * without.back());
}

TEST(Trainer, FrameDropoutMakesTheNetworkTakeFromXtWhatThePerTokenConditionsWouldTell) {
  // Each token is set by its own per-token condition. Trained with them, the network predicts
  // from them even at pure noise; trained with every sample's per-token conditions dropped, it
  // cannot, and learns to read x_t instead: far less error at t = 0 than at t = 999.
  torch::manual_seed(4);
  StageData d = synthetic(false);
  d.frame = torch::rand({96, 6, 2}) * 2 - 1;
  d.x = 0.8 * torch::cat({d.frame, -d.frame}, 2);
  Architecture a = small_arch(false);
  a.frame_cond = 2;
  std::vector<double> by_t[2];
  for (int dropped = 0; dropped < 2; ++dropped) {
    torch::manual_seed(5);
    TorchStageNetwork net(a, 0.0);
    TrainOptions o = quick_options(250);
    o.frame_dropout = dropped;
    train_diffusion_stage(net, d, nullptr, o);
    by_t[dropped] = validation_loss_by_t(net, d, noise_sweep_steps(1000), 9);
    std::printf("  per-token conditions %s: x̂₀ L1 %.4f (t 0) .. %.4f (t 999)\n", dropped ? "dropped" : "kept",
                by_t[dropped].front(), by_t[dropped].back());
  }
  EXPECT_LT(by_t[0].back(), 0.5 * by_t[1].back());   // the kept conditions tell it at pure noise
  EXPECT_LT(by_t[1].front(), 0.5 * by_t[1].back());  // without them, x_t does at low noise
}

// An infilling window built with the representation's own code: the root walks a curve while
// turning; each foot is planted at a fixed world place for half the window (contact label 1)
// and swings (label 0) for the other half.
struct FootWindow {
  torch::Tensor pose, frame;  // [1, 91, 264] normalized, [1, 91, 437]
  Normalization norm;
};
FootWindow foot_window(double drift_per_frame, double ankle_height = 0.08) {
  const int n = kInfillWindow;
  std::vector<Root> roots(n);
  std::vector<ActionWeights> actions(n);
  std::vector<GlobalPose> poses(n);
  for (int t = 0; t < n; ++t) {
    const double a = 0.02 * t;
    roots[t].position = {0.3 + 0.9 * std::sin(a), -0.2 + 0.02 * t};
    roots[t].facing = {std::sin(0.4 + 2 * a), std::cos(0.4 + 2 * a)};
    actions[t] = {0, 1, 0, 0, 0};
    for (auto& r : poses[t].rotation) r.setIdentity();
    for (int j = 0; j < kJoints; ++j)
      poses[t].position[j] = {roots[t].position.x(), 0.9, roots[t].position.y()};
    const bool left_planted = t < n / 2;
    for (int side = 0; side < 2; ++side) {
      const bool planted = side == 0 ? left_planted : !left_planted;
      // Planted: the place the foot was put down, moved by the drift (world x) each frame.
      const int since = planted ? (side == 0 ? t : t - n / 2) : 0;
      const Eigen::Vector2d put = side == 0 ? roots[0].position : roots[n / 2].position;
      const Eigen::Vector2d at = planted ? Eigen::Vector2d(put.x() + drift_per_frame * since, put.y())
                                         : Eigen::Vector2d(roots[t].position + Eigen::Vector2d(0.1, 0.05 * std::sin(t)));
      const int ankle = side == 0 ? 7 : 8, foot = side == 0 ? 10 : 11;
      poses[t].position[ankle] = {at.x(), ankle_height, at.y()};
      poses[t].position[foot] = {at.x() + 0.05, ankle_height - 0.06, at.y() + 0.12};
    }
  }
  RowMatrix x(n, kPoseDim);
  std::vector<float> frame;
  for (int t = 0; t < n; ++t) {
    x.row(t) = pose_vector(poses, roots, t, 30.0).cast<float>().transpose();
    std::array<double, kContacts> contacts{};
    contacts[3] = t < n / 2 ? 1 : 0;
    contacts[4] = t < n / 2 ? 0 : 1;
    const Vec st = state_vector(trajectory_window(roots, actions, t), contacts);
    for (int i = 0; i < kStateDim; ++i) frame.push_back(static_cast<float>(st[i]));
    frame.insert(frame.end(), kEnvValues, 0.0f);
  }
  FootWindow w;
  w.norm.mean = Vecf::Constant(kPoseDim, 0.1f);
  w.norm.std = Vecf::Constant(kPoseDim, 0.7f);
  w.norm.min = Vecf::Constant(kPoseDim, -3.0f);
  w.norm.max = Vecf::Constant(kPoseDim, 2.0f);
  const RowMatrix xn = w.norm.normalize(x);
  w.pose = torch::from_blob(const_cast<float*>(xn.data()), {1, n, kPoseDim}, torch::kFloat32).clone();
  w.frame = torch::tensor(frame).view({1, n, kFrameCondDim});
  return w;
}

TEST(Trainer, FootDriftTermMeasuresHowFarPlantedFeetMoveInTheWorld) {
  // Feet planted still: nothing drifts, though the root walks and turns under them.
  const FootWindow still = foot_window(0.0);
  EXPECT_LT(foot_drift_loss(still.pose, still.pose, still.frame, still.norm).item<double>(), 2e-5);
  // Planted feet sliding 1 cm per frame: 5 cm between the frames 5 apart.
  FootWindow slide = foot_window(0.01);
  slide.pose.set_requires_grad(true);
  const auto loss = foot_drift_loss(slide.pose, slide.pose.detach(), slide.frame, slide.norm);
  EXPECT_NEAR(loss.item<double>(), 0.05, 2e-4);
  // The gradient reaches only the ankle and foot positions.
  loss.backward();
  auto g = slide.pose.grad().abs().sum(0).sum(0);  // [264]
  EXPECT_GT(g[pose_offset(7, kPosePosition)].item<double>(), 0);
  EXPECT_GT(g[pose_offset(11, kPosePosition + 2)].item<double>(), 0);
  for (int j : {7, 8, 10, 11}) g.slice(0, pose_offset(j, kPosePosition), pose_offset(j, kPosePosition) + 3).zero_();
  EXPECT_EQ(g.sum().item<double>(), 0.0);
  // No foot in contact: 0, not a division by zero.
  auto none = still.frame.clone();
  none.slice(2, kStateContacts, kStateDim).zero_();
  EXPECT_EQ(foot_drift_loss(slide.pose.detach(), slide.pose.detach(), none, slide.norm).item<double>(), 0.0);
  // Feet that rest on furniture (the data's ankles 30 cm up, labels on): not counted, however
  // the prediction's feet move; the same feet 13 cm up are still on the floor.
  const FootWindow raised = foot_window(0.0, 0.30);
  EXPECT_EQ(foot_drift_loss(slide.pose.detach(), raised.pose, slide.frame, slide.norm).item<double>(), 0.0);
  EXPECT_NEAR(foot_drift_loss(slide.pose.detach(), foot_window(0.0, 0.13).pose, slide.frame, slide.norm).item<double>(),
              0.05, 2e-4);
  // Gated by the root's speed (it walks ~0.8 m/s here): below it every pair counts, above it none.
  EXPECT_NEAR(foot_drift_loss(slide.pose.detach(), slide.pose.detach(), slide.frame, slide.norm, 0.5).item<double>(),
              0.05, 2e-4);
  EXPECT_EQ(foot_drift_loss(slide.pose.detach(), slide.pose.detach(), slide.frame, slide.norm, 1.2).item<double>(), 0.0);
  // Shapes other than infilling's are refused.
  EXPECT_THROW(foot_drift_loss(slide.pose.detach().slice(2, 0, 100), still.pose, still.frame, still.norm), Error);
}

// An identity normalization of poses (mean 0, std 1, range [−1, 1]): the values are metres.
Normalization identity_normalization() {
  Normalization id;
  id.mean = Vecf::Zero(kPoseDim);
  id.std = Vecf::Ones(kPoseDim);
  id.min = Vecf::Constant(kPoseDim, -1.0f);
  id.max = Vecf::Ones(kPoseDim);
  return id;
}

TEST(Trainer, BoneTermMeasuresHowMuchEachBoneChangesLength) {
  const Normalization id = identity_normalization();
  const int n = 12;
  torch::manual_seed(4);
  const auto target = torch::rand({2, n, kPoseDim});
  auto at = [](const torch::Tensor& x, int j) { return x.slice(2, pose_offset(j, kPosePosition), pose_offset(j, kPosePosition) + 3); };
  EXPECT_LT(bone_length_loss(target, target, id).item<double>(), 1e-6);
  // The whole body turned and moved: every joint elsewhere, every bone as long.
  const float c = std::cos(0.7f), s = std::sin(0.7f);
  auto moved = target.clone();
  for (int j = 0; j < kJoints; ++j) {
    const auto p = at(target, j);
    const auto x = p.select(2, 0), y = p.select(2, 1), z = p.select(2, 2);
    at(moved, j).copy_(torch::stack({c * x + s * z + 1.0f, y - 0.3f, -s * x + c * z + 2.0f}, 2));
  }
  EXPECT_GT((moved - target).abs().mean().item<double>(), 0.1);
  EXPECT_LT(bone_length_loss(moved, target, id).item<double>(), 1e-5);
  // The left ankle and foot moved 5 cm along the shin: that one bone 5 cm longer in every frame,
  // the mean over the 21 bones 5/21 cm.
  auto longer = target.clone();
  const auto shin = at(target, 7) - at(target, 4);
  const auto step = shin / shin.norm(2, 2, true) * 0.05;
  at(longer, 7).add_(step);
  at(longer, 10).add_(step);
  longer.set_requires_grad(true);
  const auto loss = bone_length_loss(longer, target, id);
  EXPECT_NEAR(loss.item<double>(), 0.05 / 21, 1e-5);
  // The gradient reaches joint positions only (not rotations or velocities).
  loss.backward();
  auto g = longer.grad().abs().sum(0).sum(0);  // [264]
  EXPECT_GT(g[pose_offset(7, kPosePosition + 1)].item<double>(), 0);
  for (int j = 0; j < kJoints; ++j) g.slice(0, pose_offset(j, kPosePosition), pose_offset(j, kPosePosition) + 3).zero_();
  EXPECT_EQ(g.sum().item<double>(), 0.0);
  EXPECT_THROW(bone_length_loss(target.slice(2, 0, 100), target.slice(2, 0, 100), id), Error);
  EXPECT_THROW(bone_length_loss(target, target.slice(1, 0, 5), id), Error);
}

TEST(Trainer, VelocityTermMeasuresFrameToFrameDifferencesAndIgnoresAConstantOffset) {
  const int n = 10, d = 6;
  torch::manual_seed(5);
  const auto target = torch::rand({2, n, d});
  EXPECT_LT(velocity_loss(target, target, {}).item<double>(), 1e-7);
  // A constant offset on every frame: the L1 sees it, the velocity term does not.
  EXPECT_LT(velocity_loss(target + 0.4, target, {}).item<double>(), 1e-6);
  // One frame of one dimension pushed by 0.3: two of the 2 x 9 x 6 differences change by 0.3.
  auto bumped = target.clone();
  bumped[0][4][2] += 0.3f;
  bumped.set_requires_grad(true);
  const auto loss = velocity_loss(bumped, target, {});
  EXPECT_NEAR(loss.item<double>(), 2 * 0.3 / (2 * 9 * d), 1e-6);
  loss.backward();
  // The gradient: on the bumped value and its two neighbours in time, nowhere else.
  auto g = bumped.grad().clone();
  EXPECT_GT(g[0][4][2].abs().item<double>(), 0);
  EXPECT_GT(g[0][3][2].abs().item<double>(), 0);
  EXPECT_GT(g[0][5][2].abs().item<double>(), 0);
  g[0].slice(0, 3, 6).select(1, 2).zero_();
  EXPECT_EQ(g.abs().sum().item<double>(), 0.0);
  // Padding: a pair with a padded token counts nothing. The bump sits on the last real frame of
  // the first sample (5 real frames): only its difference to frame 3 counts, over 4 + 9 pairs.
  auto pad = torch::zeros({2, n}, torch::kBool);
  pad[0].slice(0, 5).fill_(true);
  const auto masked = velocity_loss(bumped.detach(), target, pad);
  EXPECT_NEAR(masked.item<double>(), 0.3 / ((4 + 9) * d), 1e-6);
  EXPECT_THROW(velocity_loss(target, target.slice(1, 0, 5), {}), Error);
}

TEST(Trainer, FootJitterIsZeroForSteadyFeetAndHalfTheBumpForOneFrameOff) {
  const Normalization id = identity_normalization();
  const int n = 8;
  // Every joint on a straight line at constant speed: no jitter however fast.
  auto x = torch::zeros({1, n, kPoseDim});
  for (int t = 0; t < n; ++t)
    for (int j = 0; j < kJoints; ++j) x[0][t][pose_offset(j, kPosePosition)] = 0.05f * static_cast<float>(t * (j + 1));
  EXPECT_LT(foot_jitter(x, id).item<double>(), 1e-6);
  // The left foot 2 cm up on one interior frame: that frame is 2 cm off its neighbours'
  // midpoint, each neighbour 1 cm off its own; 4 cm over the 6 interior frames of 4 joints.
  x[0][3][pose_offset(kLeftFoot, kPosePosition + 1)] += 0.02f;
  EXPECT_NEAR(foot_jitter(x, id).item<double>(), 0.04 / (6 * 4), 1e-6);
}

// Poses whose joints follow their rotations exactly (as mocap's do): each joint at its parent
// plus the parent's global rotation of a fixed offset; `turn` turns the rotation of `joint`
// (not its position) by that many radians about a fixed axis. [1, n, 264], metres.
torch::Tensor consistent_poses(int n, int joint = -1, double turn = 0, const Eigen::Matrix3d& whole = Eigen::Matrix3d::Identity(),
                               const Eigen::Vector3d& shift = Eigen::Vector3d::Zero()) {
  torch::Tensor x = torch::zeros({1, n, kPoseDim});
  auto a = x.accessor<float, 3>();
  for (int t = 0; t < n; ++t) {
    std::array<Eigen::Matrix3d, kJoints> r;
    std::array<Eigen::Vector3d, kJoints> p;
    for (int j = 0; j < kJoints; ++j) {
      r[j] = whole * Eigen::AngleAxisd(0.3 * j + 0.1 * t, Eigen::Vector3d(std::sin(j), 1.0, std::cos(2.0 * j)).normalized())
                         .toRotationMatrix();
      const int q = kJointParents[j];
      const Eigen::Vector3d offset(0.02 * (j % 3), -0.1 - 0.01 * j, 0.03 * ((j + 1) % 2));
      p[j] = q < 0 ? Eigen::Vector3d(whole * Eigen::Vector3d(0.1 * t, 0.9, 0.0) + shift) : Eigen::Vector3d(p[q] + r[q] * offset);
    }
    // About the parent frame's z: at right angles to the offsets of the joints whose z is 0.
    if (joint >= 0) r[joint] = r[joint] * Eigen::AngleAxisd(turn, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    for (int j = 0; j < kJoints; ++j)
      for (int k = 0; k < 3; ++k) {
        a[0][t][pose_offset(j, kPosePosition + k)] = static_cast<float>(p[j][k]);
        a[0][t][pose_offset(j, kPoseForward + k)] = static_cast<float>(r[j](k, 2));
        a[0][t][pose_offset(j, kPoseUp + k)] = static_cast<float>(r[j](k, 1));
      }
  }
  return x;
}

TEST(Trainer, RotationPositionTermMeasuresBonesAwayFromWhereTheirParentsTurnThem) {
  const Normalization id = identity_normalization();
  const int n = 6;
  const auto data = consistent_poses(n);
  // (The term's floor is 1e-5 m: the square root's guard.)
  EXPECT_LT(fk_consistency_loss(data, data, id).item<double>(), 2e-5);
  // The whole body turned and moved, joints and rotations alike: still consistent.
  const Eigen::Matrix3d whole = Eigen::AngleAxisd(1.1, Eigen::Vector3d::UnitY()).toRotationMatrix();
  EXPECT_LT(fk_consistency_loss(consistent_poses(n, -1, 0, whole, Eigen::Vector3d(1, 0, -2)), data, id).item<double>(),
            2e-5);
  // The left knee's rotation turned 20° while the joints stay: only its bone to the ankle
  // (offset length L, at right angles to the turn's axis) is off, by 2 L sin 10°, in every
  // frame — the mean over 21 bones.
  auto turned = consistent_poses(n, 4, 20 * M_PI / 180).set_requires_grad(true);
  const double L = Eigen::Vector3d(0.02 * (7 % 3), -0.1 - 0.07, 0.03 * (8 % 2)).norm();
  const auto loss = fk_consistency_loss(turned, data, id);
  EXPECT_NEAR(loss.item<double>(), 2 * L * std::sin(10 * M_PI / 180) / 21, 2e-5);
  // The gradient reaches the knee's rotation and the bone's joints, never velocities.
  loss.backward();
  auto g = turned.grad().abs().sum(0).sum(0);
  EXPECT_GT(g.slice(0, pose_offset(4, kPoseForward), pose_offset(4, kPoseUp) + 3).sum().item<double>(), 0);
  EXPECT_GT(g.slice(0, pose_offset(7, kPosePosition), pose_offset(7, kPosePosition) + 3).sum().item<double>(), 0);
  for (int j = 0; j < kJoints; ++j)
    EXPECT_EQ(g.slice(0, pose_offset(j, kPoseVelocity), pose_offset(j, kPoseVelocity) + 3).sum().item<double>(), 0.0);
  EXPECT_THROW(fk_consistency_loss(data.slice(2, 0, 100), data.slice(2, 0, 100), id), Error);
}

TEST(Trainer, RotationFeetFollowThePelvisAndTheRotationsDownEachLeg) {
  const Normalization id = identity_normalization();
  const int n = 6;
  const auto data = consistent_poses(n);
  auto joint = [](const torch::Tensor& x, int j) {
    return x.slice(2, pose_offset(j, kPosePosition), pose_offset(j, kPosePosition) + 3);  // [1, n, 3]
  };
  // Joints that follow their rotations: the feet the rotations place are the joints.
  const auto feet = rotation_foot_positions(data, data, id);
  ASSERT_EQ(feet.sizes(), (std::vector<std::int64_t>{1, n, 4, 3}));
  const int foot_joint[4] = {kLeftAnkle, kLeftFoot, kRightAnkle, kRightFoot};
  for (int k = 0; k < 4; ++k)
    EXPECT_LT((feet.select(2, k) - joint(data, foot_joint[k])).abs().max().item<double>(), 1e-5) << k;
  // The left knee's rotation turned 20°, the joints kept: the left ankle and foot the rotations
  // place move by the chord 2 L sin 10° (L the knee-to-ankle offset, at right angles to the turn's
  // axis), the right leg's stay.
  const auto turned = consistent_poses(n, kLeftKnee, 20 * M_PI / 180);
  const double L = Eigen::Vector3d(0.02 * (7 % 3), -0.1 - 0.07, 0.03 * (8 % 2)).norm();
  const auto moved = rotation_foot_positions(turned, data, id);
  for (int k = 0; k < 2; ++k) {
    const auto off = (moved.select(2, k) - joint(data, foot_joint[k])).square().sum(-1).sqrt();
    EXPECT_NEAR(off.min().item<double>(), 2 * L * std::sin(10 * M_PI / 180), 1e-5) << k;
    EXPECT_NEAR(off.max().item<double>(), 2 * L * std::sin(10 * M_PI / 180), 1e-5) << k;
  }
  for (int k = 2; k < 4; ++k)
    EXPECT_LT((moved.select(2, k) - joint(data, foot_joint[k])).abs().max().item<double>(), 1e-5) << k;
  EXPECT_THROW(rotation_foot_positions(data.slice(2, 0, 100), data.slice(2, 0, 100), id), Error);

  // The planted-foot drift of those feet: for the data itself, the joints' (its feet are its joints).
  const FootWindow slide = foot_window(0.01);
  EXPECT_NEAR(rotation_foot_drift_loss(slide.pose, slide.pose, slide.frame, slide.norm).item<double>(),
              foot_drift_loss(slide.pose, slide.pose, slide.frame, slide.norm).item<double>(), 1e-5);
  // A prediction whose joints stay planted while its left knee's rotation turns a little more
  // each frame (0.01 rad): the joint term sees nothing, the rotation term the ankle and foot the
  // turning shin carries along.
  const FootWindow still = foot_window(0.0);
  RowMatrix x(kInfillWindow, kPoseDim);
  const auto flat = still.pose.view({kInfillWindow, kPoseDim}).contiguous();
  std::copy(flat.data_ptr<float>(), flat.data_ptr<float>() + flat.numel(), x.data());
  x = still.norm.denormalize(x);
  for (int t = 0; t < kInfillWindow; ++t) {
    const Eigen::Matrix3f r = Eigen::AngleAxisf(0.01f * static_cast<float>(t), Eigen::Vector3f::UnitX()).toRotationMatrix();
    for (int field : {kPoseForward, kPoseUp}) {
      const int c = pose_offset(kLeftKnee, field);
      x.row(t).segment<3>(c) = (r * x.row(t).segment<3>(c).transpose()).transpose();
    }
  }
  const RowMatrix xn = still.norm.normalize(x);
  auto bent = torch::from_blob(const_cast<float*>(xn.data()), {1, kInfillWindow, kPoseDim}, torch::kFloat32).clone();
  bent.set_requires_grad(true);
  EXPECT_LT(foot_drift_loss(bent, still.pose, still.frame, still.norm).item<double>(), 2e-5);
  const auto loss = rotation_foot_drift_loss(bent, still.pose, still.frame, still.norm);
  // The shin (knee at the pelvis's height, ankle 8 cm up: ~0.8 m) turns 0.05 rad per 5 frames.
  EXPECT_GT(loss.item<double>(), 0.01);
  // The gradient reaches the pelvis, the rotations down the legs, never the foot joints' own positions.
  loss.backward();
  auto g = bent.grad().abs().sum(0).sum(0);
  EXPECT_GT(g.slice(0, pose_offset(kLeftKnee, kPoseForward), pose_offset(kLeftKnee, kPoseUp) + 3).sum().item<double>(), 0);
  EXPECT_GT(g.slice(0, pose_offset(kPelvis, kPosePosition), pose_offset(kPelvis, kPosePosition) + 3).sum().item<double>(), 0);
  for (int j : {kLeftAnkle, kLeftFoot, kRightAnkle, kRightFoot})
    EXPECT_EQ(g.slice(0, pose_offset(j, kPosePosition), pose_offset(j, kPosePosition) + 3).sum().item<double>(), 0.0);
  EXPECT_THROW(rotation_foot_drift_loss(bent.detach(), still.pose, still.frame.slice(2, 0, 100), still.norm), Error);
}

// A tiny denoiser on fixed smooth data, the same weights for the same torch seed.
std::vector<torch::Tensor> tiny_run(double ema, int steps, const fs::path& checkpoint = {}, bool resume = false) {
  Architecture a;
  a.stage = "tiny";
  a.input_dim = a.output_dim = 4;
  a.d_model = 16;
  a.layers = 1;
  a.heads = 2;
  a.ff = 32;
  a.max_tokens = 8;
  torch::manual_seed(3);
  TorchStageNetwork net(a, 0.0);
  const auto tok = torch::arange(8).to(torch::kFloat32).view({1, 8, 1});
  const auto data = 0.8 * torch::sin(0.6 * tok + torch::linspace(0, 3, 32).view({32, 1, 1}));
  TrainOptions o;
  o.steps = steps;
  o.batch = 8;
  o.lr = 3e-3;
  o.seed = 5;
  o.ema_decay = ema;
  o.checkpoint = checkpoint;
  o.checkpoint_every = 10;
  o.resume = resume;
  (void)train_denoiser(net, data.expand({32, 8, 4}).contiguous(), o);
  std::vector<torch::Tensor> w;
  for (const auto& p : net->parameters()) w.push_back(p.detach().clone());
  return w;
}
double distance(const std::vector<torch::Tensor>& a, const std::vector<torch::Tensor>& b) {
  double d = 0;
  for (std::size_t i = 0; i < a.size(); ++i) d += (a[i] - b[i]).square().sum().item<double>();
  return std::sqrt(d);
}

// renormalize (`train --init-renormalize`) carries a network over to other statistics: given
// the same raw inputs, each normalized by its own statistics, the carried-over network's raw
// output is the original's, every hypothesis; without it the two differ.
TEST(Trainer, RenormalizeKeepsWhatTheNetworkComputesInRawUnits) {
  torch::manual_seed(5);
  Architecture a = small_arch(false);
  a.hypotheses = 2;
  TorchStageNetwork before(a, 0.0), after(a, 0.0);
  {
    torch::NoGradGuard ng;
    auto src = before->named_parameters();
    for (auto& p : after->named_parameters()) p.value().copy_(src[p.key()]);
  }
  auto stats = [](float shift) {
    Normalization n;
    n.mean = Vecf(4);
    n.std = n.min = n.max = n.mean;
    n.mean << 0.1f + shift, -0.3f, 2.0f, 0.0f;
    n.std << 0.5f, 1.5f + shift, 0.2f, 1.0f;
    n.min << -2.0f, -1.0f - shift, -3.0f, 0.0f;
    n.max << 2.0f + shift, 1.5f, 1.0f, 0.0f;  // the last: no spread (range 1, as a constant dimension)
    return n;
  };
  const Normalization from = stats(0), to = stats(0.7f);
  renormalize(*after, from, to);
  before->eval();
  after->eval();
  const int B = 8, T = 6, D = 4;
  RowMatrix raw_xt = RowMatrix::Random(B * T, D), raw_sc = RowMatrix::Random(B * T, D);
  auto tensor = [&](const RowMatrix& m) {
    return torch::from_blob(const_cast<float*>(m.data()), {B, T, D}, torch::kFloat32).clone();
  };
  auto rows = [&](const torch::Tensor& y, int h) {
    const torch::Tensor part = y.slice(2, h * D, (h + 1) * D).contiguous();
    return RowMatrix(Eigen::Map<const RowMatrix>(part.data_ptr<float>(), B * T, D));
  };
  TorchConditions c;
  c.prefix = {torch::rand({B, 3})};
  const auto t = torch::full({B}, 300, torch::kInt64);
  torch::NoGradGuard ng;
  const auto y0 = before->forward(tensor(from.normalize(raw_xt)), tensor(from.normalize(raw_sc)), t, {}, c);
  const auto y1 = after->forward(tensor(to.normalize(raw_xt)), tensor(to.normalize(raw_sc)), t, {}, c);
  const auto y1_unmapped = before->forward(tensor(to.normalize(raw_xt)), tensor(to.normalize(raw_sc)), t, {}, c);
  for (int h = 0; h < 2; ++h) {
    const RowMatrix r0 = from.denormalize(rows(y0, h)), r1 = to.denormalize(rows(y1, h));
    EXPECT_LT((r0 - r1).cwiseAbs().maxCoeff(), 1e-3f * (1.0f + r0.cwiseAbs().maxCoeff())) << "hypothesis " << h;
    EXPECT_GT((r0 - to.denormalize(rows(y1_unmapped, h))).cwiseAbs().maxCoeff(), 0.05f) << "hypothesis " << h;
  }
}

TEST(Trainer, MovingAverageWeightsLagTheLastStepsAndResume) {
  const auto init = tiny_run(0, 0), last = tiny_run(0, 40);
  const double moved = distance(init, last);
  ASSERT_GT(moved, 0.05);
  // A decay of ~0 is the last step's weights; one near 1 stays at the initial ones; 0.9 lies
  // between, nearer the end.
  EXPECT_LT(distance(tiny_run(1e-9, 40), last), 1e-5 * moved);
  EXPECT_LT(distance(tiny_run(0.99999, 40), init), 0.01 * moved);
  const auto mid = tiny_run(0.9, 40);
  EXPECT_GT(distance(mid, last), 1e-3 * moved);
  EXPECT_LT(distance(mid, last), distance(mid, init));
  // A resumed run goes on from the checkpoint's average, not from the live weights there.
  test::TempDir dir;
  (void)tiny_run(0.99999, 20, dir.path() / "ckpt");
  ASSERT_TRUE(fs::exists(dir.path() / "ckpt/ema.pt"));
  EXPECT_LT(distance(tiny_run(0.99999, 40, dir.path() / "ckpt", true), init), 0.01 * moved);
}

TEST(Trainer, VqVaeAndGptCutTheirLosses) {
  torch::manual_seed(2);
  VqArchitecture a;
  a.input_dim = 12;
  a.parts = {{0, 1, 2, 3}, {4, 5, 6, 7}, {8, 9, 10, 11}};
  a.latent = 2;
  a.codes = 4;
  a.hidden = 32;
  // Each part is one of four patterns: a VQ-VAE with 4 codes per part can represent it exactly.
  auto pick = torch::randint(4, {256, 3}, torch::kInt64);
  auto patterns = torch::rand({4, 4}) * 1.6 - 0.8;
  StageData d;
  d.x = torch::cat({patterns.index_select(0, pick.select(1, 0)), patterns.index_select(0, pick.select(1, 1)),
                    patterns.index_select(0, pick.select(1, 2))},
                   1);
  for (int i = 0; i < 256; ++i) d.take.push_back("t");
  TorchPartVqVae vq(a);
  TrainOptions o;
  o.steps = 400;
  o.batch = 64;
  o.lr = 3e-3;
  const TrainResult r = train_vq(vq, d, nullptr, o);
  const double first = mean(r.losses, 0, 20), last = mean(r.losses, 380, 20);
  std::printf("  VQ-VAE reconstruction L1: %.4f -> %.4f\n", first, last);
  EXPECT_LT(last, first / 2);
  // The engine reads the trained file and agrees on the codes.
  PartVqVae engine = PartVqVae::from_file(export_vq_file(vq), "vq");
  auto codes = vq_codes(vq, d.x);
  RowMatrix m(256, 12);
  auto xc = d.x.contiguous();
  std::copy(xc.data_ptr<float>(), xc.data_ptr<float>() + xc.numel(), m.data());
  const std::vector<int> ec = engine.encode(m);
  auto cc = codes.contiguous();
  EXPECT_EQ(ec, std::vector<int>(cc.data_ptr<std::int64_t>(), cc.data_ptr<std::int64_t>() + cc.numel()));

  // GPT: codes that follow from a 2-value condition and from each other.
  Architecture g;
  g.stage = "gpt";
  g.input_dim = 3 * 4;
  g.output_dim = 4;
  g.d_model = 32;
  g.layers = 2;
  g.heads = 4;
  g.ff = 64;
  g.prefix = {2};
  g.max_tokens = 4;
  g.causal = true;
  g.self_condition = false;
  TorchStageNetwork gpt(g, 0.0);
  StageData gd;
  auto cond = torch::randint(2, {256, 2}).to(torch::kFloat32);
  auto c0 = (cond.select(1, 0) * 2 + cond.select(1, 1)).to(torch::kInt64);
  gd.codes = torch::stack({c0, (c0 + 1) % 4, (c0 + 2) % 4}, 1);
  gd.prefix = {cond};
  for (int i = 0; i < 256; ++i) gd.take.push_back("t");
  TrainOptions og;
  og.steps = 300;
  og.batch = 64;
  og.lr = 3e-3;
  og.cond_dropout = 0;
  const TrainResult rg = train_gpt(gpt, gd, nullptr, og);
  const double gf = mean(rg.losses, 0, 20), gl = mean(rg.losses, 280, 20);
  std::printf("  GPT cross-entropy: %.4f -> %.4f\n", gf, gl);
  EXPECT_LT(gl, gf / 4);
}

int run(const std::string& args, std::string* output) {
  const test::CliRun r = test::run_waymark(args);
  *output += r.out;
  return r.rc;
}

// A three-take dataset of links to SAMP (nothing is copied) and its features in DIR/feat.
void three_take_features(const fs::path& dir) {
  const fs::path samp = fs::path(WAYMARK_SHARED_DIR) / "data/samp";
  fs::create_directories(dir / "data/motions");
  fs::create_directory_symlink(samp / "objects", dir / "data/objects");
  for (const char* t : {"armchair002", "sofa001", "table003"})
    for (const char* ext : {".bvh", ".json"})
      fs::create_symlink(samp / "motions" / (std::string(t) + ext), dir / "data/motions" / (std::string(t) + ext));
  std::string out;
  ASSERT_EQ(run("-q dataset build " + (dir / "data").string() + " -o " + (dir / "feat").string(), &out), 0) << out;
}

double max_abs_diff(const torch::Tensor& a, const torch::Tensor& b) {
  if (!a.defined() && !b.defined()) return 0;
  EXPECT_TRUE(a.defined() && b.defined());
  if (!a.defined() || !b.defined()) return 1e9;
  EXPECT_EQ(a.sizes(), b.sizes());
  if (a.sizes() != b.sizes()) return 1e9;
  return (a.to(torch::kFloat64) - b.to(torch::kFloat64)).abs().max().item<double>();
}

TEST(TrainCli, TrainsAStageFromDatasetFeaturesAndWritesItsModelCard) {
  if (!fs::exists(fs::path(WAYMARK_SHARED_DIR) / "data/samp/motions")) GTEST_SKIP() << "needs ../shared/data/samp";
  test::TempDir dir;
  three_take_features(dir.path());
  if (HasFatalFailure()) return;
  std::string out;
  const int rc = run("--threads 1 train --stage trajectory --data " + (dir / "feat").string() + " -o " +
                         (dir / "m/trajectory.safetensors").string() +
                         " --steps 30 --batch 4 --d-model 16 --layers 1 --heads 2 --holdout table003",
                     &out);
  ASSERT_EQ(rc, 0) << out;
  EXPECT_NE(out.find("train trajectory: step 30/30"), std::string::npos) << out;
  const StageNetwork n = StageNetwork::load(dir / "m/trajectory.safetensors");
  EXPECT_EQ(n.architecture().d_model, 16);
  EXPECT_FALSE(n.normalization().empty());
  // `waymark train` runs waymark-train; the card records the command as typed.
  const std::string recorded = n.extra_metadata.at("waymark_command");
  EXPECT_EQ(recorded.rfind("waymark --threads 1 train --stage trajectory", 0), 0u) << recorded;
  EXPECT_EQ(recorded.find("recorded-as"), std::string::npos) << recorded;
  const std::string card = test::read_text(dir / "m/trajectory.md");
  for (const char* s : {"| stage | `trajectory` |", "held out", "table003", "validation loss", "non-commercial"})
    EXPECT_NE(card.find(s), std::string::npos) << s;
  // Warm start: with a vanishing learning rate one step leaves the --init weights as they
  // were (a fresh start would give random ones); the card names the model it started from and
  // the schedule; another size is refused.
  out.clear();
  const std::string warm = "--threads 1 train --stage trajectory --data " + (dir / "feat").string() +
                           " --steps 2 --batch 4 --layers 1 --heads 2 --holdout table003 --lr 1e-12 --lr-final 0.1 "
                           "--init " + (dir / "m/trajectory.safetensors").string();
  ASSERT_EQ(run(warm + " --d-model 16 -o " + (dir / "w/trajectory.safetensors").string(), &out), 0) << out;
  {
    const SafetensorsFile a = read_safetensors(dir / "m/trajectory.safetensors");
    const SafetensorsFile b = read_safetensors(dir / "w/trajectory.safetensors");
    ASSERT_EQ(a.tensors.size(), b.tensors.size());
    double worst = 0;
    for (const auto& [name, t] : a.tensors) {
      const std::vector<float> x = t.to_float(), y = b.at(name, "warm").to_float();
      ASSERT_EQ(x.size(), y.size()) << name;
      for (std::size_t i = 0; i < x.size(); ++i) worst = std::max(worst, static_cast<double>(std::abs(x[i] - y[i])));
    }
    EXPECT_LT(worst, 1e-6);
    EXPECT_EQ(b.metadata.at("waymark_total_steps"), "32");
    const std::string wcard = test::read_text(dir / "w/trajectory.md");
    EXPECT_NE(wcard.find("| warm start | `"), std::string::npos) << wcard;
    EXPECT_NE(wcard.find("30 steps before"), std::string::npos) << wcard;
    EXPECT_NE(wcard.find("cosine decay to lr x 0.100"), std::string::npos) << wcard;
  }
  out.clear();
  EXPECT_EQ(run(warm + " --d-model 32 -o " + (dir / "w2/trajectory.safetensors").string(), &out), 3);
  EXPECT_NE(out.find("another architecture"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(dir / "w2/trajectory.safetensors"));
  // The skip preconditioning may change on a warm start when the run asks for it: the same
  // parameters (bit for bit at a vanishing learning rate), the card saying so; a file written
  // with it is skip-preconditioned; going back without --skip-sigma is refused.
  out.clear();
  ASSERT_EQ(run(warm + " --d-model 16 --skip-sigma 0.3 -o " + (dir / "s/trajectory.safetensors").string(), &out), 0)
      << out;
  EXPECT_NE(out.find("with output preconditioning none -> 0.30"), std::string::npos) << out;
  {
    const SafetensorsFile a = read_safetensors(dir / "m/trajectory.safetensors");
    const SafetensorsFile b = read_safetensors(dir / "s/trajectory.safetensors");
    for (const auto& [name, t] : a.tensors) {
      const std::vector<float> x = t.to_float(), y = b.at(name, "skip").to_float();
      ASSERT_EQ(x.size(), y.size()) << name;
      for (std::size_t i = 0; i < x.size(); ++i) ASSERT_NEAR(x[i], y[i], 1e-6) << name;
    }
    EXPECT_NEAR(StageNetwork::load(dir / "s/trajectory.safetensors").architecture().skip_sigma, 0.3, 1e-9);
    const std::string scard = test::read_text(dir / "s/trajectory.md");
    EXPECT_NE(scard.find("its output preconditioning none changed to 0.30"), std::string::npos) << scard;
  }
  // The posterior form (a warm start keeps its output at high noise, diffusion/model.h) is
  // named on the console and the card, and needs --skip-sigma.
  out.clear();
  ASSERT_EQ(run(warm + " --d-model 16 --skip-sigma 0.05 --skip-posterior -o " +
                    (dir / "p/trajectory.safetensors").string(),
                &out),
            0)
      << out;
  EXPECT_NE(out.find("with output preconditioning none -> 0.05, posterior"), std::string::npos) << out;
  {
    const Architecture pa = StageNetwork::load(dir / "p/trajectory.safetensors").architecture();
    EXPECT_TRUE(pa.skip_posterior);
    EXPECT_NEAR(pa.skip_sigma, 0.05, 1e-9);
    const std::string pcard = test::read_text(dir / "p/trajectory.md");
    EXPECT_NE(pcard.find("its output preconditioning none changed to 0.05, posterior"), std::string::npos) << pcard;
  }
  out.clear();
  ASSERT_EQ(run(warm + " --d-model 16 --input-gate 0.33 -o " + (dir / "g/trajectory.safetensors").string(), &out), 0)
      << out;
  EXPECT_NE(out.find("with output preconditioning none -> none, input gate 0.33"), std::string::npos) << out;
  EXPECT_NEAR(StageNetwork::load(dir / "g/trajectory.safetensors").architecture().input_gate, 0.33, 1e-9);
  EXPECT_NE(test::read_text(dir / "g/trajectory.md").find("changed to none, input gate 0.33"), std::string::npos);
  // The x_t kernel may be added on a warm start: every initial tensor kept, its tables start at
  // zero (the plain model's output); going back to a plain network from it is refused.
  out.clear();
  ASSERT_EQ(run(warm + " --d-model 16 --xt-kernel 2 --xt-kernel-buckets 3 -o " +
                    (dir / "k/trajectory.safetensors").string(),
                &out),
            0)
      << out;
  EXPECT_NE(out.find("with output preconditioning none -> none, x_t kernel of 5 frames × 3 noise levels"),
            std::string::npos)
      << out;
  {
    const SafetensorsFile a = read_safetensors(dir / "m/trajectory.safetensors");
    const SafetensorsFile b = read_safetensors(dir / "k/trajectory.safetensors");
    EXPECT_EQ(b.tensors.size(), a.tensors.size() + 1);
    for (const auto& [name, t] : a.tensors) {
      const std::vector<float> x = t.to_float(), y = b.at(name, "kernel").to_float();
      ASSERT_EQ(x.size(), y.size()) << name;
      for (std::size_t i = 0; i < x.size(); ++i) ASSERT_NEAR(x[i], y[i], 1e-6) << name;
    }
    const std::vector<float> k = b.at("head.xt_kernel", "kernel").to_float();
    const Architecture ka = StageNetwork::load(dir / "k/trajectory.safetensors").architecture();
    EXPECT_EQ(ka.xt_kernel, 2);
    EXPECT_EQ(k.size(), static_cast<std::size_t>(3 * 5 * ka.output_dim));
    for (float v : k) EXPECT_LT(std::abs(v), 1e-6f);
  }
  out.clear();
  EXPECT_EQ(run("--threads 1 train --stage trajectory --data " + (dir / "feat").string() +
                    " --steps 1 --batch 4 --layers 1 --heads 2 --d-model 16 --init " +
                    (dir / "k/trajectory.safetensors").string() + " -o " + (dir / "k2/trajectory.safetensors").string(),
                &out),
            3);
  EXPECT_NE(out.find("another architecture"), std::string::npos) << out;
  // Hypotheses added on a warm start: the single head's output layer copied to each (within its
  // 1 % of noise, which tells them apart), everything else as it was; the file then warm-starts
  // a run of as many hypotheses, and a run of one refuses it.
  out.clear();
  ASSERT_EQ(run(warm + " --d-model 16 --hypotheses 3 -o " + (dir / "h/trajectory.safetensors").string(), &out), 0)
      << out;
  EXPECT_NE(out.find("with output preconditioning none -> none, 3 hypotheses"), std::string::npos) << out;
  {
    const SafetensorsFile a = read_safetensors(dir / "m/trajectory.safetensors");
    const SafetensorsFile b = read_safetensors(dir / "h/trajectory.safetensors");
    ASSERT_EQ(a.tensors.size(), b.tensors.size());
    for (const auto& [name, t] : a.tensors) {
      const std::vector<float> x = t.to_float(), y = b.at(name, "hypotheses").to_float();
      if (name != "head.out.weight" && name != "head.out.bias") {
        ASSERT_EQ(x.size(), y.size()) << name;
        for (std::size_t i = 0; i < x.size(); ++i) ASSERT_NEAR(x[i], y[i], 1e-6) << name;
        continue;
      }
      ASSERT_EQ(3 * x.size(), y.size()) << name;
      double spread = 0, differ = 0;
      for (float v : x) spread = std::max(spread, static_cast<double>(std::abs(v)));
      for (std::size_t k = 0; k < 3; ++k)
        for (std::size_t i = 0; i < x.size(); ++i) {
          ASSERT_NEAR(y[k * x.size() + i], x[i], 0.05 * spread + 1e-6) << name << " hypothesis " << k;
          if (k) differ = std::max(differ, static_cast<double>(std::abs(y[k * x.size() + i] - y[i])));
        }
      if (name == "head.out.weight") {
        EXPECT_GT(differ, 1e-4 * spread);
      }
    }
    const Architecture ha = StageNetwork::load(dir / "h/trajectory.safetensors").architecture();
    EXPECT_EQ(ha.hypotheses, 3);
    ASSERT_EQ(ha.hypothesis_weights.size(), 3u);
    EXPECT_NEAR(ha.hypothesis_weights[0] + ha.hypothesis_weights[1] + ha.hypothesis_weights[2], 1.0, 1e-9);
    const std::string hcard = test::read_text(dir / "h/trajectory.md");
    EXPECT_NE(hcard.find("3 hypotheses, winner-takes-all"), std::string::npos) << hcard;
    EXPECT_NE(hcard.find("| hypotheses | 3, drawn with the weights "), std::string::npos) << hcard;
    EXPECT_NE(hcard.find("the nearest errs "), std::string::npos) << hcard;
  }
  const std::string from_h = "--threads 1 train --stage trajectory --data " + (dir / "feat").string() +
                             " --steps 1 --batch 4 --layers 1 --heads 2 --d-model 16 --init " +
                             (dir / "h/trajectory.safetensors").string();
  out.clear();
  EXPECT_EQ(run(from_h + " --hypotheses 3 -o " + (dir / "h2/trajectory.safetensors").string(), &out), 0) << out;
  out.clear();
  EXPECT_EQ(run(from_h + " -o " + (dir / "h3/trajectory.safetensors").string(), &out), 3);
  EXPECT_NE(out.find("another architecture"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(dir / "h3/trajectory.safetensors"));
  out.clear();
  EXPECT_NE(run(warm + " --d-model 16 --skip-posterior -o " + (dir / "p2/trajectory.safetensors").string(), &out), 0);
  EXPECT_NE(out.find("--skip-posterior needs --skip-sigma"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(dir / "p2/trajectory.safetensors"));
  out.clear();
  EXPECT_EQ(run("--threads 1 train --stage trajectory --data " + (dir / "feat").string() +
                    " --steps 1 --batch 4 --layers 1 --heads 2 --d-model 16 --init " +
                    (dir / "s/trajectory.safetensors").string() + " -o " + (dir / "s2/trajectory.safetensors").string(),
                &out),
            3);
  EXPECT_NE(out.find("another architecture"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(dir / "s2/trajectory.safetensors"));
  // Bad input: a missing feature folder and a GPT without its VQ-VAE are clear errors.
  out.clear();
  EXPECT_EQ(run("train --stage infilling --data " + (dir / "nope").string() + " -o " + (dir / "x.safetensors").string(),
                &out),
            3);
  EXPECT_NE(out.find("frames.safetensors: missing"), std::string::npos) << out;
  out.clear();
  EXPECT_EQ(
      run("train --stage goal_pose_gpt --data " + (dir / "feat").string() + " -o " + (dir / "x.safetensors").string(),
          &out),
      3);
  EXPECT_NE(out.find("needs --vq"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(dir / "x.safetensors"));
  // The planted-foot term: infilling's card names its weight and the held-out drift beside the
  // takes' own; on any other stage it is refused.
  out.clear();
  ASSERT_EQ(run("--threads 1 train --stage infilling --data " + (dir / "feat").string() + " -o " +
                    (dir / "f/infilling.safetensors").string() +
                    " --steps 3 --batch 4 --d-model 16 --layers 1 --heads 2 --holdout table003 --foot-loss 1 --bone-loss 2 --fk-loss 3 --fk-foot-loss 4 --ema 0.9 --frame-dropout 0.3 --velocity-loss 5 --json",
                &out),
            0)
      << out;
  const std::string fcard = test::read_text(dir / "f/infilling.md");
  for (const char* s : {"planted-foot term x 1.000", "| planted-foot drift | ", "the takes themselves: ",
                        "bone-length term x 2.000", "| bone-length error | ", "2.000 × the bone-length error",
                        "weights: moving average, decay 0.90000", "the last step's weights: ",
                        "rotation-position term x 3.000", "| rotation-position error | ",
                        "rotation planted-foot term x 4.000", "| planted-foot drift, rotations | ",
                        "4.000 × the planted-foot drift of the feet the rotations place",
                        "per-token conditions dropped 30 %", "velocity term x 5.000",
                        "5.000 × the L1 of the frame-to-frame differences", "| foot jitter | "})
    EXPECT_NE(fcard.find(s), std::string::npos) << s << "\n" << fcard;
  EXPECT_NE(out.find("\"validation_foot_drift\":"), std::string::npos) << out;
  EXPECT_NE(out.find("\"validation_bone_error\":"), std::string::npos) << out;
  EXPECT_NE(out.find("\"validation_loss_raw\":"), std::string::npos) << out;
  EXPECT_NE(out.find("\"validation_fk_error\":"), std::string::npos) << out;
  EXPECT_NE(out.find("\"validation_rotation_foot_drift\":"), std::string::npos) << out;
  EXPECT_NE(out.find("\"validation_foot_jitter\":"), std::string::npos) << out;
  EXPECT_NE(out.find("\"validation_loss_by_t\":{\"0\":"), std::string::npos) << out;
  EXPECT_NE(fcard.find("| validation loss by noise step | t = 0: "), std::string::npos) << fcard;
  EXPECT_NE(fcard.find(", 999: "), std::string::npos) << fcard;
  out.clear();
  // The infilling-only terms on other stages: refused, nothing written.
  for (const auto& [stage, flag] : std::vector<std::pair<std::string, std::string>>{
           {"trajectory", "--foot-loss"}, {"milestone_poses", "--bone-loss"}, {"trajectory", "--fk-loss"},
           {"milestone_points", "--fk-foot-loss"}}) {
    out.clear();
    EXPECT_EQ(run("train --stage " + stage + " " + flag + " 1 --data " + (dir / "feat").string() + " -o " +
                      (dir / "x.safetensors").string(),
                  &out),
              3)
        << flag;
    EXPECT_NE(out.find(flag + " applies to --stage infilling"), std::string::npos) << out;
    EXPECT_FALSE(fs::exists(dir / "x.safetensors"));
  }
  // --velocity-loss on stages whose tokens are not consecutive frames, --frame-dropout on stages
  // without per-token conditions: refused, nothing written.
  struct Refusal {
    std::string stage, option, message;
  };
  const std::string frames = "--velocity-loss applies to the stages whose tokens are consecutive frames",
                    per_token = "--frame-dropout applies to the stages with per-token conditions";
  for (const Refusal& r : std::vector<Refusal>{{"milestone_points", "--velocity-loss 1", frames},
                                               {"milestone_poses", "--velocity-loss 1", frames},
                                               {"goal_pose_vq", "--velocity-loss 1", frames},
                                               {"trajectory", "--frame-dropout 0.3", per_token},
                                               {"milestone_points", "--frame-dropout 0.3", per_token},
                                               {"goal_pose_vq", "--frame-dropout 0.3", per_token}}) {
    out.clear();
    EXPECT_EQ(run("train --stage " + r.stage + " " + r.option + " --data " + (dir / "feat").string() + " -o " +
                      (dir / "x.safetensors").string(),
                  &out),
              3)
        << r.stage << " " << r.option;
    EXPECT_NE(out.find(r.message), std::string::npos) << out;
    EXPECT_FALSE(fs::exists(dir / "x.safetensors"));
  }
  out.clear();
  EXPECT_EQ(run("train --stage goal_pose_vq --ema 0.999 --data " + (dir / "feat").string() + " -o " +
                    (dir / "x.safetensors").string(),
                &out),
            3);
  EXPECT_NE(out.find("--ema applies to the diffusion stages"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(dir / "x.safetensors"));
}

// A warm start on mirror-augmented features: their statistics differ, so --init refuses them
// (the weights would read other inputs) unless --init-normalization keeps the initial model's,
// which the new file then carries; without --init the flag is an error.
TEST(TrainCli, WarmStartOnMirroredFeaturesKeepsTheInitialNormalization) {
  if (!fs::exists(fs::path(WAYMARK_SHARED_DIR) / "data/samp/motions")) GTEST_SKIP() << "needs ../shared/data/samp";
  test::TempDir dir;
  three_take_features(dir.path());
  if (HasFatalFailure()) return;
  std::string out;
  ASSERT_EQ(run("-q dataset build " + (dir / "data").string() + " --mirror -o " + (dir / "mirror").string(), &out), 0)
      << out;
  const std::string base = "--threads 1 train --stage trajectory --steps 2 --batch 4 --d-model 16 --layers 1 --heads 2 ";
  ASSERT_EQ(run(base + "--data " + (dir / "feat").string() + " -o " + (dir / "m/trajectory.safetensors").string(), &out),
            0)
      << out;
  const std::string warm =
      base + "--data " + (dir / "mirror").string() + " --init " + (dir / "m/trajectory.safetensors").string();
  out.clear();
  EXPECT_EQ(run(warm + " -o " + (dir / "refused/trajectory.safetensors").string(), &out), 3);
  EXPECT_NE(out.find("another normalization"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(dir / "refused/trajectory.safetensors"));
  out.clear();
  ASSERT_EQ(run(warm + " --init-normalization -o " + (dir / "kept/trajectory.safetensors").string(), &out), 0) << out;
  const StageNetwork a = StageNetwork::load(dir / "m/trajectory.safetensors"),
                     b = StageNetwork::load(dir / "kept/trajectory.safetensors");
  EXPECT_EQ(normalization_json(a.normalization()), normalization_json(b.normalization()));
  // A fresh run on the mirrored features has statistics of its own.
  ASSERT_EQ(run(base + "--data " + (dir / "mirror").string() + " -o " + (dir / "own/trajectory.safetensors").string(),
                &out),
            0)
      << out;
  EXPECT_NE(normalization_json(a.normalization()),
            normalization_json(StageNetwork::load(dir / "own/trajectory.safetensors").normalization()));
  out.clear();
  EXPECT_EQ(run(base + "--data " + (dir / "mirror").string() + " --init-normalization -o " +
                    (dir / "x/trajectory.safetensors").string(),
                &out),
            3);
  EXPECT_NE(out.find("--init-normalization needs --init"), std::string::npos) << out;
}

// The model card names the `dataset build` flags its features were made with, as their
// metadata records them (mirror, root smoothing, bent copies), and every copy of a held-out take
// is held out with it.
TEST(TrainCli, ModelCardNamesTheFeaturesBuildFlags) {
  if (!fs::exists(fs::path(WAYMARK_SHARED_DIR) / "data/samp/motions")) GTEST_SKIP() << "needs ../shared/data/samp";
  test::TempDir dir;
  three_take_features(dir.path());
  if (HasFatalFailure()) return;
  std::string out;
  ASSERT_EQ(run("-q dataset build " + (dir / "data").string() +
                    " --mirror --root-smoothing 8 --bent-copies 1 --bend 0.05 -o " + (dir / "aug").string(),
                &out),
            0)
      << out;
  ASSERT_EQ(run("--threads 1 train --stage infilling --steps 2 --batch 4 --d-model 16 --layers 1 --heads 2 --data " +
                    (dir / "aug").string() + " --holdout sofa001 -o " + (dir / "m/infilling.safetensors").string(),
                &out),
            0)
      << out;
  const std::string card = test::read_text(dir / "m/infilling.md");
  EXPECT_NE(card.find("`waymark dataset build --mirror --root-smoothing 8 --bent-copies 1 --bend 0.05 --bend-yaw 8`"),
            std::string::npos)
      << card;
  // sofa001, its mirror image and their bent copies: 4 of the 12 takes, all named after it.
  const nlohmann::json takes =
      nlohmann::json::parse(read_safetensors(dir / "aug/frames.safetensors").metadata.at("takes"));
  ASSERT_EQ(takes.size(), 12u);
  const std::size_t held = static_cast<std::size_t>(
      std::count_if(takes.begin(), takes.end(), [](const nlohmann::json& t) {
        return source_take_name(t["name"].get<std::string>()) == "sofa001";
      }));
  EXPECT_EQ(held, 4u);
}

// Features of roots smoothed along the frames (`dataset build --root-smoothing`): their
// statistics differ, so a warm start refuses them and names --init-renormalize, which carries
// the weights over to the data's own normalization (a fresh run's); the smoothing goes into the
// model (`waymark_root_smoothing`, which generation reads); the flag needs --init and excludes
// --init-normalization.
TEST(TrainCli, WarmStartOnRootSmoothedFeaturesRenormalizesAndCarriesTheSmoothing) {
  if (!fs::exists(fs::path(WAYMARK_SHARED_DIR) / "data/samp/motions")) GTEST_SKIP() << "needs ../shared/data/samp";
  test::TempDir dir;
  three_take_features(dir.path());
  if (HasFatalFailure()) return;
  std::string out;
  ASSERT_EQ(run("-q dataset build " + (dir / "data").string() + " --root-smoothing 8 -o " + (dir / "rs").string(), &out),
            0)
      << out;
  const std::string base = "--threads 1 train --stage infilling --steps 2 --batch 4 --d-model 16 --layers 1 --heads 2 ";
  ASSERT_EQ(run(base + "--data " + (dir / "feat").string() + " -o " + (dir / "m/infilling.safetensors").string(), &out),
            0)
      << out;
  EXPECT_EQ(StageNetwork::load(dir / "m/infilling.safetensors").extra_metadata.count("waymark_root_smoothing"), 0u);
  const std::string warm =
      base + "--data " + (dir / "rs").string() + " --init " + (dir / "m/infilling.safetensors").string();
  out.clear();
  EXPECT_EQ(run(warm + " -o " + (dir / "refused/infilling.safetensors").string(), &out), 3);
  EXPECT_NE(out.find("--init-renormalize"), std::string::npos) << out;
  out.clear();
  ASSERT_EQ(run(warm + " --init-renormalize -o " + (dir / "carried/infilling.safetensors").string(), &out), 0) << out;
  ASSERT_EQ(run(base + "--data " + (dir / "rs").string() + " -o " + (dir / "own/infilling.safetensors").string(), &out),
            0)
      << out;
  const StageNetwork carried = StageNetwork::load(dir / "carried/infilling.safetensors"),
                     own = StageNetwork::load(dir / "own/infilling.safetensors");
  EXPECT_EQ(normalization_json(carried.normalization()), normalization_json(own.normalization()));
  EXPECT_NE(normalization_json(carried.normalization()),
            normalization_json(StageNetwork::load(dir / "m/infilling.safetensors").normalization()));
  EXPECT_EQ(carried.extra_metadata.at("waymark_root_smoothing"), "8");
  EXPECT_EQ(own.extra_metadata.at("waymark_root_smoothing"), "8");
  EXPECT_NE(test::read_text(dir / "own/infilling.md").find("`waymark dataset build --root-smoothing 8`"), std::string::npos);
  out.clear();
  EXPECT_EQ(run(base + "--data " + (dir / "rs").string() + " --init-renormalize -o " +
                    (dir / "x/infilling.safetensors").string(),
                &out),
            3);
  EXPECT_NE(out.find("--init-renormalize needs --init"), std::string::npos) << out;
  out.clear();
  EXPECT_EQ(run(warm + " --init-renormalize --init-normalization -o " + (dir / "x/infilling.safetensors").string(), &out),
            3);
  EXPECT_NE(out.find("exclude each other"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(dir / "x/infilling.safetensors"));
}

// The GPU path, on the CPU: `dataset pack` gives the trainer the same samples (within the
// packing's precision) and the same normalization; --time-limit stops a run and its card
// says so; --device cuda on a LibTorch without CUDA is a clear error; and
// scripts/train-device.sh trains its tiny plan from a pack with the stand-alone trainer and
// brings back every model plus a report with the cards.
TEST(TrainCli, PackedFeaturesTrainLikeTheOriginalsAndTheDeviceScriptBringsBackModelsAndCards) {
  if (!fs::exists(fs::path(WAYMARK_SHARED_DIR) / "data/samp/motions")) GTEST_SKIP() << "needs ../shared/data/samp";
  test::TempDir dir;
  three_take_features(dir.path());
  if (HasFatalFailure()) return;
  std::string out;
  ASSERT_EQ(run("dataset pack " + (dir / "feat").string() + " -o " + (dir / "packed").string(), &out), 0) << out;
  EXPECT_NE(out.find(" MB -> "), std::string::npos) << out;
  EXPECT_LT(fs::file_size(dir / "packed/frames.safetensors"), fs::file_size(dir / "feat/frames.safetensors") * 3 / 4);
  for (const char* stage :
       {"goal_pose_vq", "goal_pose_gpt", "milestone_points", "trajectory", "milestone_poses", "infilling"}) {
    SCOPED_TRACE(stage);
    const StageData a = load_stage_data(dir / "feat", stage), b = load_stage_data(dir / "packed", stage);
    ASSERT_EQ(a.size(), b.size());
    EXPECT_EQ(a.take, b.take);
    EXPECT_EQ(normalization_json(a.norm), normalization_json(b.norm));
    // x is normalized to [-1, 1]; conditions are raw metres, unit vectors, grids, sensors.
    EXPECT_LT(max_abs_diff(a.x, b.x), 1e-3);  // F16 would give 0.15 here
    EXPECT_GT(a.x.abs().max().item<double>(), 0.5);  // not comparing zeros
    ASSERT_EQ(a.prefix.size(), b.prefix.size());
    for (std::size_t j = 0; j < a.prefix.size(); ++j) EXPECT_LT(max_abs_diff(a.prefix[j], b.prefix[j]), 2e-3) << j;
    EXPECT_LT(max_abs_diff(a.frame, b.frame), 2e-3);
    EXPECT_EQ(max_abs_diff(a.pad, b.pad), 0);
    EXPECT_EQ(max_abs_diff(a.length, b.length), 0);
  }
  // Packing twice, or into the features' own folder, is refused.
  out.clear();
  EXPECT_EQ(run("dataset pack " + (dir / "packed").string() + " -o " + (dir / "twice").string(), &out), 3);
  EXPECT_NE(out.find("already packed"), std::string::npos) << out;
  out.clear();
  EXPECT_EQ(run("dataset pack " + (dir / "feat").string() + " -o " + (dir / "feat").string(), &out), 3);
  EXPECT_NE(out.find("another folder"), std::string::npos) << out;

  // A time limit far below the steps: the run stops, the card and file say where.
  const std::string tiny = " --batch 4 --d-model 16 --layers 1 --heads 2 --holdout table003 --threads 1";
  const test::CliRun limited = test::run_shell(std::string(WAYMARK_TRAIN_BINARY) + " --stage trajectory --data " +
                                     (dir / "packed").string() + " -o " + (dir / "t/trajectory.safetensors").string() +
                                     " --steps 1000000 --time-limit 1 --json" + tiny);
  ASSERT_EQ(limited.rc, 0) << limited.out;
  EXPECT_NE(limited.out.find("\"time_limited\":true"), std::string::npos) << limited.out;
  const SafetensorsFile lf = read_safetensors(dir / "t/trajectory.safetensors");
  const long steps = std::stol(lf.metadata.at("waymark_train_steps"));
  EXPECT_GT(steps, 0);
  EXPECT_LT(steps, 1000000);
  const std::string card = test::read_text(dir / "t/trajectory.md");
  EXPECT_NE(card.find("of 1000000, stopped by --time-limit 1 s"), std::string::npos) << card;
  EXPECT_NE(card.find(", CPU, LibTorch "), std::string::npos) << card;
  // The packed normalization is the original's: a model trained on the pack warm-starts a
  // run on the original features.
  out.clear();
  EXPECT_EQ(run("train --stage trajectory --data " + (dir / "feat").string() + " --steps 1 --init " +
                    (dir / "t/trajectory.safetensors").string() + " -o " + (dir / "w/trajectory.safetensors").string() +
                    tiny,
                &out),
            0)
      << out;
  // No CUDA in this LibTorch (or no GPU): a clear error, nothing written.
  const test::CliRun cuda = test::run_shell(std::string(WAYMARK_TRAIN_BINARY) + " --stage trajectory --data " +
                                  (dir / "packed").string() + " -o " + (dir / "c/trajectory.safetensors").string() +
                                  " --steps 1 --device cuda" + tiny);
  if (!torch::cuda::is_available()) {
    EXPECT_EQ(cuda.rc, 3) << cuda.out;
    EXPECT_NE(cuda.out.find("--device cuda: this LibTorch has no CUDA support or sees no GPU"), std::string::npos)
        << cuda.out;
    EXPECT_FALSE(fs::exists(dir / "c/trajectory.safetensors"));
  }

  // The device script: the tiny plan from a compressed pack, with the trainer built here.
  ASSERT_EQ(test::run_shell("tar -C " + (dir / "packed").string() + " -cJf " + (dir / "pack.tar.xz").string() + " .").rc, 0);
  const test::CliRun script = test::run_shell((test::source_dir() / "scripts/train-device.sh").string() + " --pack " +
                                    (dir / "pack.tar.xz").string() + " --out " + (dir / "result").string() +
                                    " --plan " + (test::source_dir() / "tests/training/device-plan-tiny.txt").string() +
                                    " --trainer " + WAYMARK_TRAIN_BINARY);
  ASSERT_EQ(script.rc, 0) << script.out;
  for (const char* s : {"goal_pose_vq", "goal_pose_gpt", "trajectory"}) {
    EXPECT_TRUE(fs::exists(dir / "result" / (std::string(s) + ".safetensors"))) << s;
  }
  const PartVqVae vq = PartVqVae::load(dir / "result/goal_pose_vq.safetensors");
  const StageNetwork gpt = StageNetwork::load(dir / "result/goal_pose_gpt.safetensors");
  EXPECT_EQ(gpt.architecture().d_model, 16);
  int files = 0;
  for (const auto& e : fs::directory_iterator(dir / "result")) files += e.is_regular_file() ? 1 : 0;
  EXPECT_LE(files, 8);  // what the device tool brings back
  const test::CliRun listing = test::run_shell("tar -tf " + (dir / "result/report.tar").string());
  for (const char* f : {"goal_pose_vq.md", "goal_pose_gpt.md", "trajectory.md", "summary.json", "train-device.log"})
    EXPECT_NE(listing.out.find(f), std::string::npos) << f << "\n" << listing.out;
  const test::CliRun summary = test::run_shell("tar -xOf " + (dir / "result/report.tar").string() + " ./summary.json");
  EXPECT_NE(summary.out.find("\"stage\":\"trajectory\""), std::string::npos) << summary.out;
  EXPECT_NE(summary.out.find("\"time_limited\":true"), std::string::npos) << summary.out;
  // A plan line that fails (an unknown option) fails the script, and the others still come back.
  {
    std::ofstream bad(dir / "bad-plan.txt");
    bad << "trajectory 5 --steps 2" << tiny << "\n"
        << "infilling 5 --steps 2 --no-such-option" << tiny << "\n";
  }
  const test::CliRun failing = test::run_shell((test::source_dir() / "scripts/train-device.sh").string() + " --pack " +
                                     (dir / "packed").string() + " --out " + (dir / "result2").string() + " --plan " +
                                     (dir / "bad-plan.txt").string() + " --trainer " + WAYMARK_TRAIN_BINARY);
  EXPECT_NE(failing.rc, 0) << failing.out;
  EXPECT_NE(failing.out.find("stage infilling failed"), std::string::npos) << failing.out;
  EXPECT_TRUE(fs::exists(dir / "result2/trajectory.safetensors"));
  EXPECT_FALSE(fs::exists(dir / "result2/infilling.safetensors"));
}

// Without waymark-train beside it, `waymark train` says what is missing (exit 3), and
// writes nothing.
TEST(TrainCli, SaysWhenTheTrainerIsNotBesideIt) {
  test::TempDir dir;
  fs::copy_file(WAYMARK_BINARY, dir / "waymark");
  fs::permissions(dir / "waymark", fs::perms::owner_exec, fs::perm_options::add);
  const test::CliRun r = test::run_shell((dir / "waymark").string() + " train --stage trajectory --data " +
                                         (dir / "feat").string() + " -o " + (dir / "m.safetensors").string());
  EXPECT_EQ(r.rc, 3) << r.out;
  EXPECT_NE(r.out.find("waymark-train is not installed beside this waymark"), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists(dir / "m.safetensors"));
}

}  // namespace
}  // namespace waymark
