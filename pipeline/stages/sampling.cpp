// What the diffusion stages share: the scene features, DDIM with self-conditioning, the
// noise streams and condition rows.
#include <algorithm>
#include <exception>
#include <string>

#include "core/error.h"
#include "diffusion/rng.h"
#include "pipeline/stages/stages.h"

namespace waymark {

Vec SceneFeatures::env(const Root& r) const { return cylinder_sensor(*occupancy, {r.position, r.facing, floor}); }
Vec SceneFeatures::grid(const Root& r, int object) const {
  const Target& t = targets.at(object);
  return object_grid_feature(*t.mesh, t.field, {r.position, r.facing, floor});
}

SceneFeatures scene_features(const Scene& scene, const OccupancyGrid& occupancy, int threads) {
  SceneFeatures f;
  f.occupancy = &occupancy;
  f.floor = scene.file.floor;
  for (const PlannedTask& t : plan_interactions(scene.file)) {
    if (f.targets.count(t.object)) continue;
    const SceneObject& o = scene.objects[static_cast<std::size_t>(t.object)];
    f.targets[t.object] = {&o.world, object_distance_field(o.world, o.checks.solid(), f.floor, threads)};
  }
  return f;
}

double root_smoothing_of(const StageNetwork& net, const std::string& src) {
  const auto it = net.extra_metadata.find("waymark_root_smoothing");
  if (it == net.extra_metadata.end()) return 0.0;
  std::size_t used = 0;
  double v = -1;
  try {
    v = std::stod(it->second, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != it->second.size() || !(v >= 0 && v <= 30))
    throw Error(src + ": __metadata__.waymark_root_smoothing is \"" + it->second +
                "\", not a number of frames from 0 to 30");
  return v;
}

namespace {
// The counter of a noise stream that draws a batch element's hypothesis: past any the DDIM
// noise of a step uses (fill_normals counts values of that step's own stream from 0).
constexpr std::uint64_t kHypothesisCounter = std::uint64_t{1} << 62;
}  // namespace

std::uint64_t stream_id(int sample, int stage, int item) {
  // 8 stage slots per sample (StageStream), 4096 items per stage (kItemsPerLeg per leg).
  constexpr std::uint64_t kStagesPerSample = 8, kItemsPerStage = 4096;
  return (static_cast<std::uint64_t>(sample) * kStagesPerSample + static_cast<std::uint64_t>(stage)) *
             kItemsPerStage +
         static_cast<std::uint64_t>(item);
}

RowMatrix sample_stage(const StageNetwork& net, const EncodedConditions& enc, int batch, int tokens,
                       const std::vector<std::uint8_t>* pad, const std::vector<std::uint64_t>& ids,
                       const GenerateOptions& o, const X0Hook& hook, double eta, int steps, double spacing) {
  const NoiseSchedule schedule = NoiseSchedule::cosine(net.architecture().train_steps);
  const int D = net.architecture().input_dim;
  // Self-conditioning input: the previous step's x̂₀ after clamping and the hook, so guided
  // or inpainted entries reach the network through it too (not only through x_t).
  RowMatrix sc = RowMatrix::Zero(static_cast<Eigen::Index>(batch) * tokens, D);
  // A model of several hypotheses (diffusion/model.h): each batch element draws one, from its
  // own noise stream's id, and keeps it through every step.
  const Architecture& arch = net.architecture();
  EncodedConditions drawn;
  if (arch.hypotheses > 1) {
    if (ids.size() != static_cast<std::size_t>(batch))
      throw Error("model " + arch.stage + ": one noise stream per batch element is needed to draw its hypothesis");
    drawn = enc;
    drawn.hypothesis.resize(static_cast<std::size_t>(batch));
    for (int b = 0; b < batch; ++b)
      drawn.hypothesis[static_cast<std::size_t>(b)] =
          draw_hypothesis(arch, counter_uniform(o.seed, ids[static_cast<std::size_t>(b)], kHypothesisCounter));
  }
  const EncodedConditions& use = arch.hypotheses > 1 ? drawn : enc;
  Denoiser d = [&](const RowMatrix& xt, int t) {
    return net.forward(xt, sc, std::vector<int>(static_cast<std::size_t>(batch), t), batch, tokens, pad, &use,
                       o.threads);
  };
  X0Hook keep = [&](RowMatrix& x0, int t) {
    if (hook) hook(x0, t);
    sc = x0;
  };
  DdimOptions opt;
  opt.steps = steps;
  opt.eta = eta;
  opt.spacing = spacing;
  opt.eps_from_prediction = o.eps_from_prediction;
  opt.seed = o.seed;
  opt.threads = o.threads;
  return ddim_sample(d, schedule, static_cast<Eigen::Index>(batch) * tokens, D, ids, opt, keep);
}

RowMatrix sample_inpainted(const StageNetwork& net, const Conditions& c, int batch, int tokens,
                           const std::vector<std::uint8_t>* pad, const std::vector<std::uint64_t>& ids,
                           const RowMatrix& fixed, const RowMatrix& mask, const GenerateOptions& o, int steps,
                           double spacing) {
  const EncodedConditions enc = net.encode(c, batch, tokens, o.threads);
  const RowMatrix fixed_n = net.normalization().normalize(fixed);
  X0Hook inpaint = [&](RowMatrix& x0, int) { blend_towards(x0, fixed_n, mask, 0.0); };
  return net.normalization().denormalize(sample_stage(net, enc, batch, tokens, pad, ids, o, inpaint, o.pose_eta, steps, spacing));
}

RowMatrix rows_of(const std::vector<Vec>& v, int dim) {
  RowMatrix m(static_cast<Eigen::Index>(v.size()), dim);
  for (std::size_t i = 0; i < v.size(); ++i) m.row(static_cast<Eigen::Index>(i)) = v[i].cast<float>().transpose();
  return m;
}

Vec concat(const Vec& a, const Vec& b) {
  Vec o(a.size() + b.size());
  o << a, b;
  return o;
}

ActionWeights normalized_actions(const Vec& w) {
  ActionWeights a{};
  double s = 0;
  for (int i = 0; i < kActions; ++i) s += a[static_cast<std::size_t>(i)] = std::clamp(w[i], 0.0, 1.0);
  if (s < 1e-6) {
    a = {0, 1, 0, 0, 0};  // nothing predicted: walk
    s = 1;
  }
  for (double& v : a) v /= s;
  return a;
}

}  // namespace waymark
