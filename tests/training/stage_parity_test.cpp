// Every stage of the hierarchy: a randomly initialized LibTorch network, exported and loaded
// by the engine, gives the same outputs on the same inputs and conditions, and a few DDIM
// steps driven by either network with the same noise give the same samples.
#include <gtest/gtest.h>

#include "core/error.h"
#include "core/safetensors.h"
#include "diffusion/codes.h"
#include "diffusion/model.h"
#include "diffusion/schedule.h"
#include "diffusion/vq.h"
#include "motion/stage_layout.h"
#include "training/torch_network.h"
#include "training/train_command.h"

namespace waymark {
namespace {

RowMatrix to_matrix(const torch::Tensor& t) {
  auto c = t.contiguous().to(torch::kFloat32);
  const auto cols = c.size(-1);
  RowMatrix m(c.numel() / cols, cols);
  std::copy(c.data_ptr<float>(), c.data_ptr<float>() + c.numel(), m.data());
  return m;
}

torch::Tensor to_tensor(const RowMatrix& m, std::vector<std::int64_t> shape) {
  return torch::from_blob(const_cast<float*>(m.data()), shape, torch::kFloat32).clone();
}

struct Case {
  Architecture arch;
  int batch = 3, tokens = 0;
  TorchConditions tc;
  Conditions ec;
  torch::Tensor pad;
  std::vector<std::uint8_t> epad;
};

Case make_case(const std::string& stage) {
  Case c;
  c.arch = stage_architecture(stage, 32, 2, 4, 64);
  if (!c.arch.causal) c.arch.skip_sigma = kSkipSigma;  // the preconditioned output path
  const StageLayout L = stage_layout(stage);
  c.tokens = L.tokens;
  for (int d : L.prefix) {
    auto t = torch::randn({c.batch, d});
    c.tc.prefix.push_back(t);
    c.ec.prefix.push_back(to_matrix(t));
  }
  if (L.frame_cond) {
    c.tc.frame = torch::randn({c.batch, c.tokens, L.frame_cond});
    c.ec.frame = to_matrix(c.tc.frame);
  }
  if (stage == "milestone_points" || stage == "milestone_poses") {
    c.pad = torch::zeros({c.batch, c.tokens}, torch::kBool);
    c.pad.index_put_({1, torch::indexing::Slice(7, c.tokens)}, true);  // K = 7 in the second sample
    c.epad.assign(static_cast<std::size_t>(c.batch * c.tokens), 0);
    for (int i = 7; i < c.tokens; ++i) c.epad[static_cast<std::size_t>(c.tokens + i)] = 1;
  }
  return c;
}

double worst_unpadded(const RowMatrix& a, const RowMatrix& b, const std::vector<std::uint8_t>& pad) {
  double w = 0;
  for (Eigen::Index r = 0; r < a.rows(); ++r)
    if (pad.empty() || !pad[static_cast<std::size_t>(r)])
      w = std::max<double>(w, (a.row(r) - b.row(r)).cwiseAbs().maxCoeff());
  return w;
}

// The no-grad forward of an `arch` network holding `from`'s weights (architectures that differ
// only in their skip or input gate have the same parameters).
torch::Tensor forward_with_weights_of(TorchStageNetwork& from, const Architecture& arch, const torch::Tensor& x,
                                      const torch::Tensor& sc, const torch::Tensor& t, const TorchConditions& c) {
  TorchStageNetwork n(arch, 0.1);
  torch::NoGradGuard ng;
  for (std::size_t i = 0; i < from->parameters().size(); ++i) n->parameters()[i].copy_(from->parameters()[i]);
  n->eval();
  return n->forward(x, sc, t, {}, c);
}

class StageParity : public ::testing::TestWithParam<std::string> {};

TEST_P(StageParity, EngineMatchesLibTorchOnForwardAndDdimSteps) {
  const std::string stage = GetParam();
  torch::manual_seed(11);
  Case c = make_case(stage);
  TorchStageNetwork net(c.arch, 0.1);
  net->eval();
  StageNetwork engine =
      StageNetwork::from_file(parse_safetensors(serialize_safetensors(export_model_file(net)), stage), stage);
  const int rows = c.batch * c.tokens, D = c.arch.input_dim;
  auto x = torch::randn({c.batch, c.tokens, D}), sc = torch::randn({c.batch, c.tokens, D}) * 0.3;
  auto t = torch::tensor({999, 400, 3}, torch::kInt64);
  torch::Tensor ref;
  {
    torch::NoGradGuard ng;
    ref = net->forward(x, sc, t, c.pad, c.tc);
  }
  const EncodedConditions enc = engine.encode(c.ec, c.batch, c.tokens);
  RowMatrix out = engine.forward(to_matrix(x), to_matrix(sc), {999, 400, 3}, c.batch, c.tokens,
                                 c.epad.empty() ? nullptr : &c.epad, &enc);
  const double forward_err = worst_unpadded(out, to_matrix(ref), c.epad);
  std::printf("  %s: forward max |engine - LibTorch| = %.3g\n", stage.c_str(), forward_err);
  EXPECT_LT(forward_err, 1e-4);
  // Conditions matter (a network that ignored them would pass the comparison above).
  Conditions other = c.ec;
  other.prefix.back() = other.prefix.back() * 3.0f;
  const EncodedConditions other_enc = engine.encode(other, c.batch, c.tokens);
  RowMatrix changed = engine.forward(to_matrix(x), to_matrix(sc), {999, 400, 3}, c.batch, c.tokens,
                                     c.epad.empty() ? nullptr : &c.epad, &other_enc);
  EXPECT_GT((changed - out).cwiseAbs().maxCoeff(), 1e-3f);

  if (c.arch.length_classes > 0) {
    torch::Tensor lref;
    {
      torch::NoGradGuard ng;
      lref = net->length_logits(c.tc);
    }
    RowMatrix l = engine.length_logits(enc);
    double lw = 0;
    for (Eigen::Index b = 0; b < l.rows(); ++b)
      for (int k = c.arch.length_min; k < c.arch.length_classes; ++k)
        lw = std::max<double>(lw, std::abs(l(b, k) - lref[b][k].item<float>()));
    std::printf("  %s: length logits max error %.3g\n", stage.c_str(), lw);
    EXPECT_LT(lw, 1e-4);
    EXPECT_TRUE(std::isinf(l(0, 0)) && std::isinf(lref[0][2].item<float>()));
  }
  if (c.arch.causal) return;  // the GPT is not a denoiser; its sampling is tested below

  // Five DDIM steps, the same counter-based noise, each network as the denoiser.
  const NoiseSchedule sch = NoiseSchedule::cosine(1000);
  DdimOptions o;
  o.steps = 5;
  o.seed = 4;
  const std::vector<std::uint64_t> ids = {0, 1, 2};
  RowMatrix zeros = RowMatrix::Zero(rows, D);
  Denoiser by_engine = [&](const RowMatrix& xt, int step) {
    return engine.forward(xt, zeros, std::vector<int>(3, step), c.batch, c.tokens, c.epad.empty() ? nullptr : &c.epad,
                          &enc);
  };
  Denoiser by_torch = [&](const RowMatrix& xt, int step) {
    torch::NoGradGuard ng;
    auto y = net->forward(to_tensor(xt, {c.batch, c.tokens, D}), torch::zeros({c.batch, c.tokens, D}),
                          torch::full({3}, step, torch::kInt64), c.pad, c.tc);
    return to_matrix(y);
  };
  RowMatrix a = ddim_sample(by_engine, sch, rows, D, ids, o), b = ddim_sample(by_torch, sch, rows, D, ids, o);
  const double ddim_err = worst_unpadded(a, b, c.epad);
  std::printf("  %s: 5 DDIM steps max |engine - LibTorch| = %.3g\n", stage.c_str(), ddim_err);
  EXPECT_LT(ddim_err, 1e-4);
}

INSTANTIATE_TEST_SUITE_P(AllStages, StageParity,
                         ::testing::Values("milestone_points", "trajectory", "milestone_poses", "infilling",
                                           "goal_pose_gpt"));

// Skip preconditioning per dimension: each output's σ from the normalization's range (2 / range),
// the same in LibTorch and the engine read from the exported file; at t = 0 the output is x_t
// itself (c_skip 1, c_out 0) and at mid noise a narrow dimension passes less of x_t than a wide one.
TEST(StageParity, PerDimensionSkipFollowsTheNormalizationInBothEngines) {
  torch::manual_seed(12);
  Case c = make_case("infilling");
  c.arch.skip_per_dim = true;
  const int D = c.arch.input_dim;
  Normalization n;
  n.mean = Vecf::Zero(D);
  n.std = Vecf::Ones(D);
  n.min = Vecf::Constant(D, -1.0f);
  n.max = Vecf::Ones(D);
  for (int d = 0; d < D; ++d) n.max[d] = -1.0f + 2.0f / (0.02f + 0.7f * static_cast<float>(d % 10) / 9.0f);  // σ 0.02 … 0.72
  const std::vector<double> sd = skip_sigmas(c.arch, n);
  ASSERT_EQ(sd.size(), static_cast<std::size_t>(D));
  EXPECT_NEAR(sd[0], 0.02, 1e-6);
  EXPECT_NEAR(sd[9], 0.72, 1e-6);
  TorchStageNetwork net(c.arch, 0.1);
  net->set_skip_sigmas(sd);
  net->eval();
  const StageNetwork engine = StageNetwork::from_file(export_model_file(net, false, n), "per-dim");
  auto x = torch::randn({c.batch, c.tokens, D}), sc = torch::zeros({c.batch, c.tokens, D});
  auto t = torch::tensor({999, 200, 0}, torch::kInt64);
  torch::Tensor ref;
  {
    torch::NoGradGuard ng;
    ref = net->forward(x, sc, t, {}, c.tc);
  }
  const EncodedConditions enc = engine.encode(c.ec, c.batch, c.tokens);
  const RowMatrix out = engine.forward(to_matrix(x), to_matrix(sc), {999, 200, 0}, c.batch, c.tokens, nullptr, &enc);
  // (LibTorch's ᾱ is a float32 table, the engine's double: σ down to 0.02 make c_skip and c_out
  // sensitive to that rounding, hence 3e-4 rather than the other stages' 1e-4.)
  EXPECT_LT((out - to_matrix(ref)).cwiseAbs().maxCoeff(), 3e-4f);
  // t = 0 (the third sample): x_t passes through where its noise (~0.006) is small against the
  // dimension's σ (≥ 0.25 here), the network's own output scaled to ~0.
  const RowMatrix xm = to_matrix(x);
  for (int d = 0; d < D; ++d)
    if (sd[static_cast<std::size_t>(d)] >= 0.25) {
      EXPECT_LT((out.bottomRows(c.tokens).col(d) - xm.bottomRows(c.tokens).col(d)).cwiseAbs().maxCoeff(), 0.05f) << d;
    }
  // A uniform σ of 0.33 is another network: the per-dimension σ are used.
  Architecture uniform = c.arch;
  uniform.skip_per_dim = false;
  const torch::Tensor u = forward_with_weights_of(net, uniform, x, sc, t, c.tc);
  EXPECT_GT((to_matrix(u) - out).middleRows(c.tokens, c.tokens).cwiseAbs().maxCoeff(), 1e-2f);
  // A file that asks for per-dimension σ without its normalization is refused by name.
  SafetensorsFile bare = export_model_file(net);
  EXPECT_THROW(StageNetwork::from_file(bare, "bare"), Error);
  c.arch.skip_sigma = 0;
  EXPECT_THROW(StageNetwork::random(c.arch, 1), Error);
}

TEST(StageParity, PosteriorSkipIsTheGaussianPosteriorMeanAroundThePlainNetworksOutput) {
  torch::manual_seed(13);
  Case c = make_case("infilling");
  Architecture plain = c.arch;
  plain.skip_sigma = 0;
  c.arch.skip_sigma = 0.05;
  c.arch.skip_posterior = true;
  const int D = c.arch.input_dim;
  TorchStageNetwork net(c.arch, 0.1);
  net->eval();
  const StageNetwork engine = StageNetwork::from_file(export_model_file(net), "posterior");
  EXPECT_TRUE(engine.architecture().skip_posterior);
  auto x = torch::randn({c.batch, c.tokens, D}), sc = torch::zeros({c.batch, c.tokens, D});
  const std::vector<int> ts = {999, 200, 0};
  const auto t = torch::tensor({999, 200, 0}, torch::kInt64);
  torch::Tensor ref;
  {
    torch::NoGradGuard ng;
    ref = net->forward(x, sc, t, {}, c.tc);
  }
  const torch::Tensor f = forward_with_weights_of(net, plain, x, sc, t, c.tc);
  const EncodedConditions enc = engine.encode(c.ec, c.batch, c.tokens);
  const RowMatrix out = engine.forward(to_matrix(x), to_matrix(sc), ts, c.batch, c.tokens, nullptr, &enc);
  EXPECT_LT((out - to_matrix(ref)).cwiseAbs().maxCoeff(), 3e-4f);
  // Each sample is x̂₀ = c_skip·x_t + (1 − √ᾱ·c_skip)·F with c_skip = √ᾱσ²/(ᾱσ² + 1 − ᾱ), F the
  // plain network with the same weights: F itself at t = 999, nearly x_t at t = 0 (c_out ≈ 0.02
  // there against this random network's F of a few units).
  const NoiseSchedule sch = NoiseSchedule::cosine(c.arch.train_steps);
  const RowMatrix xm = to_matrix(x), fm = to_matrix(f);
  for (int b = 0; b < c.batch; ++b) {
    const double ab = sch.alpha_bar[static_cast<std::size_t>(ts[static_cast<std::size_t>(b)])], s2 = 0.05 * 0.05;
    const double k = std::sqrt(ab) * s2 / (ab * s2 + 1 - ab);
    const RowMatrix want = (k * xm.middleRows(b * c.tokens, c.tokens) +
                            (1 - std::sqrt(ab) * k) * fm.middleRows(b * c.tokens, c.tokens))
                               .cast<float>();
    EXPECT_LT((out.middleRows(b * c.tokens, c.tokens) - want).cwiseAbs().maxCoeff(), 3e-4f) << ts[b];
  }
  EXPECT_LT((out.topRows(c.tokens) - fm.topRows(c.tokens)).cwiseAbs().maxCoeff(), 1e-3f);
  EXPECT_LT((out.bottomRows(c.tokens) - xm.bottomRows(c.tokens)).cwiseAbs().maxCoeff(), 0.15f);
  EXPECT_GT((out.bottomRows(c.tokens) - fm.bottomRows(c.tokens)).cwiseAbs().maxCoeff(), 0.5f);
  // Karras's form with the same σ is another network; the field is written only when set and
  // needs skip_sigma.
  Architecture karras = c.arch;
  karras.skip_posterior = false;
  EXPECT_NE(architecture_json(c.arch).find("\"skip_posterior\":true"), std::string::npos);
  EXPECT_EQ(architecture_json(karras).find("skip_posterior"), std::string::npos);
  const torch::Tensor k = forward_with_weights_of(net, karras, x, sc, t, c.tc);
  EXPECT_GT((to_matrix(k) - out).middleRows(c.tokens, c.tokens).cwiseAbs().maxCoeff(), 0.1f);
  c.arch.skip_sigma = 0;
  EXPECT_THROW(StageNetwork::random(c.arch, 1), Error);
}

TEST(StageParity, EachBatchElementTakesItsOwnHypothesisInTheEngine) {
  // A 3-hypothesis infilling network: the engine's output for batch element b with hypothesis
  // k is LibTorch's columns k · D … of that element; no hypotheses given is the first; the
  // weights travel in the file, and draw_hypothesis follows them.
  torch::manual_seed(15);
  Case c = make_case("infilling");
  c.arch.skip_sigma = 0;  // hypotheses are not combined with the skip (parse_architecture)
  c.arch.hypotheses = 3;
  c.arch.hypothesis_weights = {0.5, 0.2, 0.3};
  const int D = c.arch.input_dim;
  TorchStageNetwork net(c.arch, 0.1);
  net->eval();
  const StageNetwork engine = StageNetwork::from_file(export_model_file(net), "hypotheses");
  ASSERT_EQ(engine.architecture().hypotheses, 3);
  ASSERT_EQ(engine.architecture().hypothesis_weights.size(), 3u);
  EXPECT_NEAR(engine.architecture().hypothesis_weights[1], 0.2, 1e-12);
  const auto x = torch::randn({c.batch, c.tokens, D}), sc = 0.5 * torch::randn({c.batch, c.tokens, D});
  const auto t = torch::tensor({999, 200, 0}, torch::kInt64);
  torch::Tensor all;
  {
    torch::NoGradGuard ng;
    all = net->forward(x, sc, t, {}, c.tc);
  }
  ASSERT_EQ(all.size(2), 3 * D);
  EncodedConditions enc = engine.encode(c.ec, c.batch, c.tokens);
  const RowMatrix first = engine.forward(to_matrix(x), to_matrix(sc), {999, 200, 0}, c.batch, c.tokens, nullptr, &enc);
  enc.hypothesis = {2, 0, 1};
  const RowMatrix out = engine.forward(to_matrix(x), to_matrix(sc), {999, 200, 0}, c.batch, c.tokens, nullptr, &enc);
  for (int b = 0; b < c.batch; ++b) {
    const int k = enc.hypothesis[static_cast<std::size_t>(b)];
    const RowMatrix want = to_matrix(all[b].slice(1, k * D, (k + 1) * D));
    const RowMatrix want0 = to_matrix(all[b].slice(1, 0, D));
    EXPECT_LT((out.middleRows(b * c.tokens, c.tokens) - want).cwiseAbs().maxCoeff(), 1e-4f) << "element " << b;
    EXPECT_LT((first.middleRows(b * c.tokens, c.tokens) - want0).cwiseAbs().maxCoeff(), 1e-4f) << "element " << b;
  }
  EXPECT_GT((out - first).cwiseAbs().maxCoeff(), 1e-2f);  // the hypotheses differ
  enc.hypothesis = {0, 3, 1};
  EXPECT_THROW(engine.forward(to_matrix(x), to_matrix(sc), {999, 200, 0}, c.batch, c.tokens, nullptr, &enc), Error);
  enc.hypothesis = {0, 1};
  EXPECT_THROW(engine.forward(to_matrix(x), to_matrix(sc), {999, 200, 0}, c.batch, c.tokens, nullptr, &enc), Error);
  // draw_hypothesis: the cumulative weights 0.5 | 0.7 | 1.
  EXPECT_EQ(draw_hypothesis(c.arch, 0.0), 0);
  EXPECT_EQ(draw_hypothesis(c.arch, 0.49), 0);
  EXPECT_EQ(draw_hypothesis(c.arch, 0.51), 1);
  EXPECT_EQ(draw_hypothesis(c.arch, 0.71), 2);
  EXPECT_EQ(draw_hypothesis(c.arch, 0.999), 2);
  Architecture equal = c.arch;
  equal.hypothesis_weights.clear();
  EXPECT_EQ(draw_hypothesis(equal, 0.34), 1);
  EXPECT_EQ(draw_hypothesis(stage_architecture("infilling", 32, 2, 4, 64), 0.9), 0);
  // Files that say something else are refused by name.
  for (const char* bad : {"\"hypotheses\":0", "\"hypotheses\":17", "\"hypothesis_weights\":[0.5,0.5]",
                          "\"hypothesis_weights\":[0.5,0.5,0.5]"}) {
    std::string j = architecture_json(c.arch);
    const std::string key = std::string(bad).substr(0, std::string(bad).find(':'));
    const auto at = j.find(key);
    ASSERT_NE(at, std::string::npos);
    const auto end = key == "\"hypotheses\"" ? j.find(',', at) : j.find(']', at) + 1;
    j.replace(at, end - at, bad);
    EXPECT_THROW(parse_architecture(j, "bad.safetensors"), Error) << j;
  }
  Architecture skip = c.arch;
  skip.skip_sigma = 0.33;
  EXPECT_THROW(parse_architecture(architecture_json(skip), "skip"), Error);
}

TEST(StageParity, InputGateLetsXtInAtLowNoiseAndKeepsItOutAtPureNoise) {
  torch::manual_seed(14);
  Case c = make_case("infilling");
  Architecture plain = c.arch;
  c.arch.input_gate = 0.33;
  const int D = c.arch.input_dim;
  TorchStageNetwork net(c.arch, 0.1);
  net->eval();
  const StageNetwork engine = StageNetwork::from_file(export_model_file(net), "gate");
  EXPECT_NEAR(engine.architecture().input_gate, 0.33, 1e-12);
  const auto x = torch::randn({c.batch, c.tokens, D}), x2 = torch::randn({c.batch, c.tokens, D});
  const auto sc = 0.5 * torch::randn({c.batch, c.tokens, D});
  const std::vector<int> ts = {999, 200, 0};
  const auto t = torch::tensor({999, 200, 0}, torch::kInt64);
  torch::Tensor ref, ref2;
  {
    torch::NoGradGuard ng;
    ref = net->forward(x, sc, t, {}, c.tc);
    ref2 = net->forward(x2, sc, t, {}, c.tc);
  }
  const torch::Tensor f = forward_with_weights_of(net, plain, x, sc, t, c.tc);
  const EncodedConditions enc = engine.encode(c.ec, c.batch, c.tokens);
  const RowMatrix out = engine.forward(to_matrix(x), to_matrix(sc), ts, c.batch, c.tokens, nullptr, &enc);
  EXPECT_LT((out - to_matrix(ref)).cwiseAbs().maxCoeff(), 1e-4f);
  const RowMatrix a = to_matrix(ref), b = to_matrix(ref2), p = to_matrix(f);
  const auto rows = [&](const RowMatrix& m, int i) { return m.middleRows(i * c.tokens, c.tokens); };
  // Pure noise: another x_t, the same output (the self-condition still counts).
  EXPECT_LT((rows(a, 0) - rows(b, 0)).cwiseAbs().maxCoeff(), 1e-3f);
  // t = 0: the gate is ~1, the ungated network's output; at t = 200 x_t counts, partly.
  EXPECT_LT((rows(a, 2) - rows(p, 2)).cwiseAbs().maxCoeff(), 2e-3f);
  EXPECT_GT((rows(a, 2) - rows(b, 2)).cwiseAbs().maxCoeff(), 0.1f);
  EXPECT_GT((rows(a, 1) - rows(b, 1)).cwiseAbs().maxCoeff(), 0.05f);
  EXPECT_GT((rows(a, 1) - rows(p, 1)).cwiseAbs().maxCoeff(), 0.01f);
  EXPECT_NE(architecture_json(c.arch).find("\"input_gate\":0.33"), std::string::npos);
  EXPECT_EQ(architecture_json(plain).find("input_gate"), std::string::npos);
}

TEST(StageParity, XtKernelAddsAFilteredResidualOfXtAroundThePlainOutputInBothEngines) {
  torch::manual_seed(15);
  Case c = make_case("infilling");
  c.arch.skip_sigma = 0;
  Architecture plain = c.arch;
  c.arch.xt_kernel = 2;
  c.arch.xt_kernel_buckets = 4;
  // The tables' weights by step: one table at its own step, two neighbours between, summing to 1.
  const double c1 = (c.arch.train_steps - 1) / 9.0;  // (T − 1)·(1/3)²
  EXPECT_EQ(xt_kernel_weights(c.arch, 0), (std::vector<double>{1, 0, 0, 0}));
  EXPECT_EQ(xt_kernel_weights(c.arch, c.arch.train_steps - 1), (std::vector<double>{0, 0, 0, 1}));
  const std::vector<double> mid = xt_kernel_weights(c.arch, static_cast<int>(c1 / 2));
  EXPECT_NEAR(mid[0] + mid[1], 1.0, 1e-12);
  EXPECT_NEAR(mid[0], 1 - static_cast<int>(c1 / 2) / c1, 1e-12);
  EXPECT_EQ(mid[2] + mid[3], 0.0);
  const int D = c.arch.input_dim, T = c.tokens, R = 2;
  TorchStageNetwork net(c.arch, 0.1);
  net->eval();
  // Zero tables (as trained from a plain model): the plain network's output, exactly.
  const auto x = torch::randn({c.batch, T, D}), sc = 0.3 * torch::randn({c.batch, T, D});
  const std::vector<int> ts = {999, 200, 3};
  const auto t = torch::tensor({999, 200, 3}, torch::kInt64);
  TorchStageNetwork pn(plain, 0.1);
  {
    torch::NoGradGuard ng;
    for (auto& p : pn->named_parameters()) p.value().copy_(net->named_parameters()[p.key()]);
  }
  pn->eval();
  torch::Tensor f, zero, ref;
  {
    torch::NoGradGuard ng;
    f = pn->forward(x, sc, t, {}, c.tc);
    zero = net->forward(x, sc, t, {}, c.tc);
    net->head->xt_kernel.copy_(0.3 * torch::randn_like(net->head->xt_kernel));
    ref = net->forward(x, sc, t, {}, c.tc);
  }
  EXPECT_EQ((zero - f).abs().max().item<float>(), 0.0f);
  const StageNetwork engine = StageNetwork::from_file(export_model_file(net), "kernel");
  EXPECT_EQ(engine.architecture().xt_kernel, 2);
  const EncodedConditions enc = engine.encode(c.ec, c.batch, T);
  const RowMatrix out = engine.forward(to_matrix(x), to_matrix(sc), ts, c.batch, T, nullptr, &enc);
  EXPECT_LT((out - to_matrix(ref)).cwiseAbs().maxCoeff(), 3e-4f);
  // Each output row is F plus Σ_k K_t[k] ⊙ (x_t − √ᾱF) of the frame k − R away (none beyond the window).
  const NoiseSchedule sch = NoiseSchedule::cosine(c.arch.train_steps);
  const RowMatrix xm = to_matrix(x), fm = to_matrix(f), tables = to_matrix(net->head->xt_kernel.detach());
  double worst = 0, moved = 0;
  for (int b = 0; b < c.batch; ++b) {
    const double ab = sch.alpha_bar[static_cast<std::size_t>(ts[static_cast<std::size_t>(b)])];
    const std::vector<double> w = xt_kernel_weights(c.arch, ts[static_cast<std::size_t>(b)]);
    for (int i = 0; i < T; ++i) {
      Eigen::RowVectorXd want = fm.row(b * T + i).cast<double>();
      for (int k = 0; k < 2 * R + 1; ++k) {
        const int m = i + k - R;
        if (m < 0 || m >= T) continue;
        for (int q = 0; q < 4; ++q)
          want += w[static_cast<std::size_t>(q)] *
                  (tables.row(q * (2 * R + 1) + k).cast<double>().array() *
                   (xm.row(b * T + m).cast<double>() - std::sqrt(ab) * fm.row(b * T + m).cast<double>()).array())
                      .matrix();
      }
      worst = std::max(worst, (out.row(b * T + i).cast<double>() - want).cwiseAbs().maxCoeff());
      moved = std::max(moved, (out.row(b * T + i) - fm.row(b * T + i)).cwiseAbs().maxCoeff() * 1.0);
    }
  }
  EXPECT_LT(worst, 3e-4);
  EXPECT_GT(moved, 0.1);
  // Padded frames give nothing to their neighbours: the same in both engines.
  auto pad = torch::zeros({c.batch, T}, torch::kBool);
  pad.index_put_({1, torch::indexing::Slice(T - 10, T)}, true);
  std::vector<std::uint8_t> epad(static_cast<std::size_t>(c.batch * T), 0);
  for (int i = T - 10; i < T; ++i) epad[static_cast<std::size_t>(T + i)] = 1;
  torch::Tensor refp;
  {
    torch::NoGradGuard ng;
    refp = net->forward(x, sc, t, pad, c.tc);
  }
  const RowMatrix outp = engine.forward(to_matrix(x), to_matrix(sc), ts, c.batch, T, &epad, &enc);
  EXPECT_LT(worst_unpadded(outp, to_matrix(refp), epad), 3e-4);
  // In a learned basis: z = r·Aᵀ filtered, then ·Bᵀ — the same in both engines; with A = B = I
  // the per-dimension kernel above.
  Architecture mixed = c.arch;
  mixed.xt_kernel_mix = true;
  TorchStageNetwork mn(mixed, 0.1);
  {
    torch::NoGradGuard ng;
    for (auto& p : net->named_parameters()) mn->named_parameters()[p.key()].copy_(p.value());
  }
  mn->eval();
  torch::Tensor ident, mref;
  {
    torch::NoGradGuard ng;
    ident = mn->forward(x, sc, t, {}, c.tc);
    mn->head->xt_kernel_in.add_(0.2 * torch::randn_like(mn->head->xt_kernel_in));
    mn->head->xt_kernel_out.add_(0.2 * torch::randn_like(mn->head->xt_kernel_out));
    mref = mn->forward(x, sc, t, {}, c.tc);
  }
  EXPECT_LT((ident - ref).abs().max().item<float>(), 1e-5f);
  EXPECT_GT((mref - ref).abs().max().item<float>(), 0.05f);
  const StageNetwork mengine = StageNetwork::from_file(export_model_file(mn), "mixed");
  EXPECT_TRUE(mengine.architecture().xt_kernel_mix);
  const RowMatrix mout = mengine.forward(to_matrix(x), to_matrix(sc), ts, c.batch, T, nullptr, &enc);
  EXPECT_LT((mout - to_matrix(mref)).cwiseAbs().maxCoeff(), 3e-4f);
  // The field is written only when set; the engine refuses it with other widths or a skip.
  EXPECT_EQ(architecture_json(plain).find("xt_kernel"), std::string::npos);
  EXPECT_NE(architecture_json(c.arch).find("\"xt_kernel\":2"), std::string::npos);
  Architecture bad = c.arch;
  bad.skip_sigma = 0.05;
  EXPECT_THROW(parse_architecture(architecture_json(bad), "bad"), Error);
  bad = c.arch;
  bad.output_dim = D + 1;
  EXPECT_THROW(parse_architecture(architecture_json(bad), "bad"), Error);
  EXPECT_THROW(parse_architecture("{\"xt_kernel_mix\":true," + architecture_json(plain).substr(1), "bad"), Error);
}

TEST(StageParity, CausalGptOutputsIgnoreLaterCodesAndSamplingFollowsTheLogits) {
  torch::manual_seed(5);
  Case c = make_case("goal_pose_gpt");
  TorchStageNetwork net(c.arch, 0.0);
  net->eval();
  StageNetwork gpt = StageNetwork::from_file(export_model_file(net), "gpt");
  const EncodedConditions enc = gpt.encode(c.ec, c.batch, c.tokens);
  std::vector<int> codes = {1, 2, 3, 4, 5, 6, 0, 0, 0, 0, 0, 0, 7, 7, 7, 7, 7, 7};
  RowMatrix in = code_inputs(codes, 3, 6, 8);
  RowMatrix a = gpt.forward(in, RowMatrix(), {0, 0, 0}, 3, 6, nullptr, &enc);
  codes[4] = 0;  // code 4 of sample 0 feeds token 5 only
  RowMatrix b = gpt.forward(code_inputs(codes, 3, 6, 8), RowMatrix(), {0, 0, 0}, 3, 6, nullptr, &enc);
  EXPECT_EQ((a.topRows(5) - b.topRows(5)).cwiseAbs().maxCoeff(), 0.0f);
  EXPECT_GT((a.row(5) - b.row(5)).cwiseAbs().maxCoeff(), 1e-5f);
  // LibTorch agrees on the causal forward.
  torch::Tensor ref;
  {
    torch::NoGradGuard ng;
    ref = net->forward(to_tensor(in, {3, 6, 48}), torch::Tensor(), torch::zeros({3}, torch::kInt64), {}, c.tc);
  }
  EXPECT_LT((to_matrix(ref) - a).cwiseAbs().maxCoeff(), 1e-4f);
  // Greedy sampling (temperature 0) picks each step's arg max; sampling is reproducible and
  // a sample's codes do not depend on the rest of the batch.
  const std::vector<int> greedy = sample_codes(gpt, c.ec, 3, 6, 0.0, 1, {0, 1, 2});
  RowMatrix g = gpt.forward(code_inputs(greedy, 3, 6, 8), RowMatrix(), {0, 0, 0}, 3, 6, nullptr, &enc);
  for (int s = 0; s < 3; ++s)
    for (int i = 0; i < 6; ++i) {
      int best = 0;
      g.row(s * 6 + i).maxCoeff(&best);
      EXPECT_EQ(best, greedy[static_cast<std::size_t>(s * 6 + i)]);
    }
  const std::vector<int> s1 = sample_codes(gpt, c.ec, 3, 6, 1.0, 9, {0, 1, 2});
  EXPECT_EQ(s1, sample_codes(gpt, c.ec, 3, 6, 1.0, 9, {0, 1, 2}));
  Conditions one;
  for (const auto& p : c.ec.prefix) one.prefix.push_back(p.middleRows(1, 1));
  const std::vector<int> alone = sample_codes(gpt, one, 1, 6, 1.0, 9, {1});
  EXPECT_EQ(alone, std::vector<int>(s1.begin() + 6, s1.begin() + 12));
}

TEST(StageParity, PartVqVaeEncodesAndDecodesLikeLibTorch) {
  torch::manual_seed(2);
  VqArchitecture a;
  a.input_dim = kGoalPoseDim;
  a.parts = goal_pose_parts();
  a.hidden = 64;
  TorchPartVqVae vq(a);
  vq->eval();
  PartVqVae engine = PartVqVae::from_file(parse_safetensors(serialize_safetensors(export_vq_file(vq)), "vq"), "vq");
  auto x = torch::randn({16, kGoalPoseDim}) * 0.5;
  torch::Tensor codes, recon;
  {
    torch::NoGradGuard ng;
    auto z = vq->encode(x);
    codes = vq->nearest(z);
    auto parts = torch::arange(6, torch::kInt64).unsqueeze(0).expand_as(codes);
    recon = vq->decode(vq->codebooks.index({parts, codes}));
  }
  const std::vector<int> ec = engine.encode(to_matrix(x));
  auto cc = codes.contiguous();
  std::vector<int> want(cc.data_ptr<std::int64_t>(), cc.data_ptr<std::int64_t>() + cc.numel());
  EXPECT_EQ(ec, want);
  EXPECT_LT((engine.decode(ec, 16) - to_matrix(recon)).cwiseAbs().maxCoeff(), 1e-4f);
  // Part columns: every one of the 269 values belongs to exactly one part.
  std::vector<int> seen(kGoalPoseDim, 0);
  for (const auto& p : a.parts)
    for (int col : p) ++seen[static_cast<std::size_t>(col)];
  EXPECT_EQ(std::count(seen.begin(), seen.end(), 1), kGoalPoseDim);
}

}  // namespace
}  // namespace waymark
