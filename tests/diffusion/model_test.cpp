#include "diffusion/model.h"

#include <gtest/gtest.h>

#include "core/error.h"
#include "core/safetensors.h"
#include "diffusion/schedule.h"

namespace waymark {
namespace {

Architecture small() {
  Architecture a;
  a.stage = "milestone_points";
  a.input_dim = 10;
  a.output_dim = 10;
  a.d_model = 32;
  a.layers = 2;
  a.heads = 4;
  a.ff = 64;
  a.max_tokens = 24;
  return a;
}

RowMatrix inputs(int rows, int cols, float phase) {
  RowMatrix x(rows, cols);
  for (int i = 0; i < x.size(); ++i) x.data()[i] = std::sin(0.37f * i + phase);
  return x;
}

TEST(Model, FileRoundTripGivesTheSameNetwork) {
  StageNetwork n = StageNetwork::random(small(), 42);
  const std::string bytes = serialize_safetensors(n.to_file());
  StageNetwork m = StageNetwork::from_file(parse_safetensors(bytes, "m.safetensors"), "m.safetensors");
  RowMatrix x = inputs(3 * 19, 10, 0.1f), sc = RowMatrix::Zero(3 * 19, 10);
  RowMatrix a = n.forward(x, sc, {999, 500, 3}, 3, 19), b = m.forward(x, sc, {999, 500, 3}, 3, 19);
  ASSERT_EQ(a.rows(), 57);
  ASSERT_EQ(a.cols(), 10);
  EXPECT_EQ((a - b).cwiseAbs().maxCoeff(), 0.0f);
  EXPECT_TRUE(a.allFinite());
  // F16 storage keeps the outputs close.
  StageNetwork h = StageNetwork::from_file(parse_safetensors(serialize_safetensors(n.to_file(true)), "h"), "h");
  EXPECT_LT((h.forward(x, sc, {999, 500, 3}, 3, 19) - a).cwiseAbs().maxCoeff(), 0.05f);
  // Batch elements are independent: the second block alone gives the same rows.
  RowMatrix one = n.forward(x.middleRows(19, 19), sc.middleRows(19, 19), {500}, 1, 19);
  EXPECT_LT((one - a.middleRows(19, 19)).cwiseAbs().maxCoeff(), 1e-5f);
  // Time matters.
  EXPECT_GT((n.forward(x, sc, {10, 500, 3}, 3, 19) - a).topRows(19).cwiseAbs().maxCoeff(), 1e-4f);
}

TEST(Model, PaddedTokensDoNotInfluenceTheOthers) {
  StageNetwork n = StageNetwork::random(small(), 1);
  RowMatrix x = inputs(12, 10, 0.5f), sc = RowMatrix::Zero(12, 10);
  std::vector<std::uint8_t> pad(12, 0);
  pad[9] = pad[10] = pad[11] = 1;
  RowMatrix a = n.forward(x, sc, {100}, 1, 12, &pad);
  x.bottomRows(3).setConstant(5.0f);
  RowMatrix b = n.forward(x, sc, {100}, 1, 12, &pad);
  EXPECT_LT((a.topRows(9) - b.topRows(9)).cwiseAbs().maxCoeff(), 1e-5f);
}

TEST(Model, MismatchedOrBrokenFilesAreClearErrors) {
  StageNetwork n = StageNetwork::random(small(), 3);
  SafetensorsFile f = n.to_file();
  auto message = [](const SafetensorsFile& file) {
    try {
      StageNetwork::from_file(file, "bad.safetensors");
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  SafetensorsFile wrong = f;
  wrong.tensors["layers.1.linear1.weight"] = make_f32(std::vector<float>(64 * 31, 0.0f), {64, 31});
  std::string e = message(wrong);
  EXPECT_NE(
      e.find("bad.safetensors: tensor \"layers.1.linear1.weight\" has shape [64, 31], the architecture needs [64, 32]"),
      std::string::npos)
      << e;
  SafetensorsFile missing = f;
  missing.tensors.erase("head.out.bias");
  EXPECT_NE(message(missing).find("\"head.out.bias\" is missing"), std::string::npos);
  SafetensorsFile extra = f;
  extra.tensors["layers.2.norm1.weight"] = make_f32({1.0f}, {1});
  EXPECT_NE(message(extra).find("unexpected tensor \"layers.2.norm1.weight\""), std::string::npos);
  SafetensorsFile nometa = f;
  nometa.metadata.clear();
  EXPECT_NE(message(nometa).find("not a Waymark model"), std::string::npos);
  SafetensorsFile version = f;
  version.metadata["waymark_model"] = R"({"format_version": 2})";
  EXPECT_NE(message(version).find("format version 2"), std::string::npos);
  const std::string bytes = serialize_safetensors(f);
  try {
    parse_safetensors(bytes.substr(0, bytes.size() - 100), "trunc.safetensors");
    FAIL();
  } catch (const Error& err) {
    EXPECT_NE(std::string(err.what()).find("trunc.safetensors"), std::string::npos);
    EXPECT_NE(std::string(err.what()).find("truncated"), std::string::npos) << err.what();
  }
  EXPECT_THROW(parse_safetensors("abc", "x"), Error);
  RowMatrix x = inputs(5, 9, 0), sc = RowMatrix::Zero(5, 9);
  EXPECT_THROW(n.forward(x, sc, {1}, 1, 5), Error);  // wrong feature count
}

TEST(Model, DdimRunsTheNetworkDeterministically) {
  StageNetwork n = StageNetwork::random(small(), 7);
  NoiseSchedule s = NoiseSchedule::cosine(1000);
  RowMatrix prev = RowMatrix::Zero(2 * 6, 10);
  Denoiser model = [&](const RowMatrix& x, int t) {
    RowMatrix out = n.forward(x, prev, {t, t}, 2, 6);
    prev = out.cwiseMax(-1.0f).cwiseMin(1.0f);  // self-conditioning on the previous x̂₀
    return out;
  };
  DdimOptions o;
  o.steps = 6;
  o.seed = 11;
  RowMatrix a = ddim_sample(model, s, 12, 10, {0, 1}, o);
  prev.setZero();
  RowMatrix b = ddim_sample(model, s, 12, 10, {0, 1}, o);
  EXPECT_EQ((a - b).cwiseAbs().maxCoeff(), 0.0f);
  EXPECT_LE(a.cwiseAbs().maxCoeff(), 1.0f);
}

}  // namespace
}  // namespace waymark

namespace waymark {
namespace {

Architecture conditioned() {
  Architecture a = small();
  a.prefix = {5, 7};
  a.frame_cond = 3;
  a.length_classes = 6;
  a.length_min = 2;
  return a;
}

Conditions conditions_for(int batch, int tokens, float phase) {
  Conditions c;
  c.prefix = {inputs(batch, 5, phase), inputs(batch, 7, phase + 1)};
  c.frame = inputs(batch * tokens, 3, phase + 2);
  return c;
}

TEST(Model, ConditionsShapeTheOutputAndAreChecked) {
  StageNetwork n = StageNetwork::random(conditioned(), 9);
  const int batch = 2, tokens = 12;
  RowMatrix x = inputs(batch * tokens, 10, 0.2f), sc = RowMatrix::Zero(batch * tokens, 10);
  const EncodedConditions e1 = n.encode(conditions_for(batch, tokens, 0.0f), batch, tokens);
  const EncodedConditions e2 = n.encode(conditions_for(batch, tokens, 0.7f), batch, tokens);
  RowMatrix a = n.forward(x, sc, {500, 500}, batch, tokens, nullptr, &e1);
  RowMatrix b = n.forward(x, sc, {500, 500}, batch, tokens, nullptr, &e2);
  EXPECT_EQ(a.rows(), batch * tokens);
  EXPECT_GT((a - b).cwiseAbs().maxCoeff(), 1e-3f);
  // Round trip through the file keeps conditions, length head and normalization.
  Normalization norm;
  norm.mean = Vecf::Constant(10, 0.5f);
  norm.std = Vecf::Constant(10, 2.0f);
  norm.min = Vecf::Constant(10, -1.5f);
  norm.max = Vecf::Constant(10, 2.5f);
  n.set_normalization(norm);
  StageNetwork m = StageNetwork::from_file(parse_safetensors(serialize_safetensors(n.to_file()), "c"), "c");
  EXPECT_EQ(m.architecture().prefix, (std::vector<int>{5, 7}));
  EXPECT_EQ((m.forward(x, sc, {500, 500}, batch, tokens, nullptr, &e1) - a).cwiseAbs().maxCoeff(), 0.0f);
  const RowMatrix y = m.normalization().denormalize(m.normalization().normalize(x));
  EXPECT_LT((y - x).cwiseAbs().maxCoeff(), 1e-5f);
  // x = mean + std · (min + (max − min)/2 · (x_n + 1)): the mean maps to 2·(0 − min)/(max − min) − 1.
  RowMatrix mean_row = RowMatrix::Constant(1, 10, 0.5f);
  EXPECT_NEAR(m.normalization().normalize(mean_row)(0, 0), 2.0 * 1.5 / 4.0 - 1.0, 1e-6);
  // Length head: masked classes are −inf, the rest finite.
  const RowMatrix logits = m.length_logits(e1);
  ASSERT_EQ(logits.cols(), 6);
  EXPECT_TRUE(std::isinf(logits(0, 0)) && std::isinf(logits(1, 1)));
  EXPECT_TRUE(std::isfinite(logits(0, 2)) && std::isfinite(logits(1, 5)));
  // Missing or misshapen conditions are errors.
  Conditions bad = conditions_for(batch, tokens, 0.0f);
  bad.prefix[1] = inputs(batch, 6, 0.0f);
  EXPECT_THROW(n.encode(bad, batch, tokens), Error);
  bad = conditions_for(batch, tokens, 0.0f);
  bad.prefix.pop_back();
  EXPECT_THROW(n.encode(bad, batch, tokens), Error);
  EXPECT_THROW(n.forward(x, sc, {500, 500}, batch, tokens), Error);
}

TEST(Model, BrokenNormalizationMetadataIsAClearError) {
  StageNetwork n = StageNetwork::random(small(), 4);
  SafetensorsFile f = n.to_file();
  f.metadata["waymark_normalization"] = R"({"mean": [0], "std": [1], "min": [0], "max": [1]})";
  try {
    StageNetwork::from_file(f, "norm.safetensors");
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("norm.safetensors: waymark_normalization.mean has 1 values"),
              std::string::npos)
        << e.what();
  }
  f.metadata["waymark_normalization"] = "{not json";
  EXPECT_THROW(StageNetwork::from_file(f, "norm.safetensors"), Error);
}

}  // namespace
}  // namespace waymark
