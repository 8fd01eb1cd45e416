#include <gtest/gtest.h>

#include "core/safetensors.h"
#include "diffusion/model.h"
#include "diffusion/schedule.h"
#include "training/torch_network.h"

namespace waymark {
namespace {

TEST(Parity, ARandomLibTorchNetworkExportsToTheSameEngineOutputs) {
  for (Activation act : {Activation::Elu, Activation::Silu}) {
    torch::manual_seed(3);
    Architecture a;
    a.stage = "trajectory";
    a.input_dim = 12;
    a.output_dim = 12;
    a.d_model = 32;
    a.layers = 2;
    a.heads = 4;
    a.ff = 64;
    a.max_tokens = 70;
    a.activation = act;
    TorchStageNetwork net(a, 0.1);
    net->eval();  // no dropout
    const int batch = 3, tokens = 61;
    auto x = torch::randn({batch, tokens, a.input_dim}), sc = torch::randn({batch, tokens, a.input_dim}) * 0.3;
    auto t = torch::tensor({999, 250, 7}, torch::kInt64);
    auto pad = torch::zeros({batch, tokens}, torch::kBool);
    pad.index_put_({1, torch::indexing::Slice(50, tokens)}, true);
    torch::Tensor ref;
    {
      torch::NoGradGuard ng;
      ref = net->forward(x, sc, t, pad).contiguous();
    }
    const std::string bytes = serialize_safetensors(export_model_file(net));
    StageNetwork engine = StageNetwork::from_file(parse_safetensors(bytes, "parity"), "parity");
    RowMatrix ex(batch * tokens, a.input_dim), es(batch * tokens, a.input_dim);
    std::copy(x.data_ptr<float>(), x.data_ptr<float>() + x.numel(), ex.data());
    auto scc = sc.contiguous();
    std::copy(scc.data_ptr<float>(), scc.data_ptr<float>() + scc.numel(), es.data());
    std::vector<std::uint8_t> epad(batch * tokens, 0);
    for (int i = 50; i < tokens; ++i) epad[static_cast<std::size_t>(tokens + i)] = 1;
    RowMatrix out = engine.forward(ex, es, {999, 250, 7}, batch, tokens, &epad);
    RowMatrix want(batch * tokens, a.output_dim);
    std::copy(ref.data_ptr<float>(), ref.data_ptr<float>() + ref.numel(), want.data());
    // Padded queries are not compared: their outputs carry no information for the trainer.
    double worst = 0;
    for (int r = 0; r < batch * tokens; ++r)
      if (!epad[static_cast<std::size_t>(r)])
        worst = std::max<double>(worst, (out.row(r) - want.row(r)).cwiseAbs().maxCoeff());
    std::printf("  activation %s: max |engine - LibTorch| = %.3g\n", act == Activation::Elu ? "elu" : "silu", worst);
    EXPECT_LT(worst, 1e-4);
  }
}

}  // namespace
}  // namespace waymark
