// The training loops on small synthetic data: the conditioned diffusion loop with a length
// head, the VQ-VAE and the GPT each cut their loss; checkpoints resume where they stopped;
// and `waymark train` end to end on a few SAMP takes (skipped without ../shared/data).
#include "training/trainer.h"

#include <gtest/gtest.h>

#include <cstdio>

#include "core/safetensors.h"
#include "diffusion/model.h"
#include "diffusion/vq.h"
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
  test::TempDir dir;
  TorchStageNetwork net(small_arch(true), 0.0);
  TrainOptions o;
  o.steps = 300;
  o.batch = 32;
  o.lr = 2e-3;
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

TEST(TrainCli, TrainsAStageFromDatasetFeaturesAndWritesItsModelCard) {
  const fs::path samp = fs::path(WAYMARK_SHARED_DIR) / "data/samp";
  if (!fs::exists(samp / "motions")) GTEST_SKIP() << "needs ../shared/data/samp";
  test::TempDir dir;
  // A three-take dataset of links (nothing is copied).
  fs::create_directories(dir / "data/motions");
  fs::create_directory_symlink(samp / "objects", dir / "data/objects");
  for (const char* t : {"armchair002", "sofa001", "table003"})
    for (const char* ext : {".bvh", ".json"})
      fs::create_symlink(samp / "motions" / (std::string(t) + ext), dir / "data/motions" / (std::string(t) + ext));
  std::string out;
  ASSERT_EQ(run("-q dataset build " + (dir / "data").string() + " -o " + (dir / "feat").string(), &out), 0) << out;
  out.clear();
  const int rc = run("--threads 1 train --stage trajectory --data " + (dir / "feat").string() + " -o " +
                         (dir / "m/trajectory.safetensors").string() +
                         " --steps 30 --batch 4 --d-model 16 --layers 1 --heads 2 --holdout table003",
                     &out);
  ASSERT_EQ(rc, 0) << out;
  EXPECT_NE(out.find("train trajectory: step 30/30"), std::string::npos) << out;
  const StageNetwork n = StageNetwork::load(dir / "m/trajectory.safetensors");
  EXPECT_EQ(n.architecture().d_model, 16);
  EXPECT_FALSE(n.normalization().empty());
  EXPECT_NE(n.extra_metadata.at("waymark_command").find("--stage trajectory"), std::string::npos);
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
}

}  // namespace
}  // namespace waymark
