#include "diffusion/vq.h"

#include <gtest/gtest.h>

#include "core/error.h"
#include "core/safetensors.h"

namespace waymark {
namespace {

VqArchitecture arch() {
  VqArchitecture a;
  a.input_dim = 10;
  a.parts = {{0, 1, 2, 3}, {4, 5, 6}, {7, 8, 9}};
  a.latent = 2;
  a.codes = 4;
  a.hidden = 16;
  return a;
}

TEST(PartVqVae, CodesRoundTripThroughTheFileAndDecodeDeterministically) {
  PartVqVae v = PartVqVae::random(arch(), 3);
  PartVqVae w = PartVqVae::from_file(parse_safetensors(serialize_safetensors(v.to_file()), "vq"), "vq");
  RowMatrix x(5, 10);
  for (int i = 0; i < x.size(); ++i) x.data()[i] = std::sin(0.3f * i);
  const std::vector<int> codes = v.encode(x);
  ASSERT_EQ(codes.size(), 15u);
  EXPECT_EQ(codes, w.encode(x));
  for (int c : codes) EXPECT_TRUE(c >= 0 && c < 4);
  const RowMatrix d = v.decode(codes, 5);
  EXPECT_EQ(d.rows(), 5);
  EXPECT_EQ(d.cols(), 10);
  EXPECT_EQ((d - w.decode(codes, 5)).cwiseAbs().maxCoeff(), 0.0f);
  // Different codes decode differently; out-of-range codes are errors.
  std::vector<int> other = codes;
  other[0] = (other[0] + 1) % 4;
  EXPECT_GT((v.decode(other, 5) - d).row(0).cwiseAbs().maxCoeff(), 1e-5f);
  other[0] = 4;
  EXPECT_THROW(v.decode(other, 5), Error);
}

TEST(PartVqVae, MismatchedFilesAreClearErrors) {
  PartVqVae v = PartVqVae::random(arch(), 3);
  SafetensorsFile f = v.to_file();
  SafetensorsFile g = f;
  g.tensors["codebooks"] = make_f32(std::vector<float>(3 * 5 * 2, 0.0f), {3, 5, 2});
  try {
    PartVqVae::from_file(g, "vq.safetensors");
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("vq.safetensors: tensor \"codebooks\" has shape [3, 5, 2]"), std::string::npos)
        << e.what();
  }
  g = f;
  g.metadata["waymark_model"] = R"({"format_version": 1, "kind": "stage"})";
  EXPECT_THROW(PartVqVae::from_file(g, "vq.safetensors"), Error);
  g = f;
  g.tensors.erase("decoder.l4.bias");
  EXPECT_THROW(PartVqVae::from_file(g, "vq.safetensors"), Error);
  // A stage network file is not a VQ-VAE.
  Architecture a;
  a.input_dim = 4;
  a.output_dim = 4;
  a.d_model = 8;
  a.heads = 2;
  a.layers = 1;
  a.ff = 8;
  EXPECT_THROW(PartVqVae::from_file(StageNetwork::random(a, 1).to_file(), "stage.safetensors"), Error);
}

}  // namespace
}  // namespace waymark
