#include "training/train_command.h"

#include <dlfcn.h>
#include <torch/torch.h>

#include <chrono>
#include <cmath>
#include <iomanip>
#include <optional>
#include <sstream>

#include "core/atomic_file.h"
#include "core/error.h"
#include "core/hash.h"
#include "core/safetensors.h"
#include "motion/stage_layout.h"
#include "training/stage_data.h"
#include "training/trainer.h"

namespace waymark {
namespace fs = std::filesystem;

bool trainer_available() { return true; }

namespace {

int default_steps(const std::string& stage) {
  if (stage == "goal_pose_vq") return 3000;
  if (stage == "goal_pose_gpt") return 2000;
  return 2000;
}

std::string fixed(double v, int digits) {
  std::ostringstream o;
  o << std::fixed << std::setprecision(digits) << v;
  return o.str();
}

std::string duration(double s) {
  const int t = static_cast<int>(std::lround(s));
  std::ostringstream o;
  if (t >= 3600) o << t / 3600 << " h ";
  if (t >= 60) o << (t / 60) % 60 << " min ";
  o << t % 60 << " s";
  return o.str();
}

// Warm start: copies the parameters of a model file written by `waymark train` for the same
// stage and size into `m`, after checking that its architecture and feature normalization are
// this run's (a different normalization would silently mean different inputs). The differences
// allowed: the skip preconditioning and input gate when this run asks for its own (`skip_given`:
// --skip-sigma or --input-gate): the parameters are the same, only what the output (or the x_t
// input) means changes — where a plain x₀ predictor may have learnt to ignore x_t
// (docs/design-notes.md) — and training adapts the network; and an x_t kernel (or its basis)
// this run adds, whose new parameters keep their start (zero tables, identity basis). Returns the initial model's
// preconditioning (skip, gate, x_t kernel) in words (skip_words) where it differed (the card says
// so), else "".
std::string skip_words(const Architecture& a) {
  const std::string gate = a.input_gate > 0 ? ", input gate " + fixed(a.input_gate, 2) : "";
  const std::string kernel = a.xt_kernel > 0 ? ", x_t kernel of " + std::to_string(2 * a.xt_kernel + 1) + " frames × " +
                                                  std::to_string(a.xt_kernel_buckets) + " noise levels" +
                                                  (a.xt_kernel_mix ? " in a learned basis" : "")
                                            : "";
  const std::string hyp = a.hypotheses > 1 ? ", " + std::to_string(a.hypotheses) + " hypotheses" : "";
  if (!(a.skip_sigma > 0)) return "none" + gate + kernel + hyp;
  return (a.skip_per_dim ? std::string("per dimension") : fixed(a.skip_sigma, 2)) +
         (a.skip_posterior ? ", posterior" : "") + gate + kernel + hyp;
}

std::string warm_start(torch::nn::Module& m, const fs::path& init, const std::string& arch_json,
                       const Normalization& norm, bool with_codebooks, bool skip_given = false,
                       bool renormalize_given = false) {
  const SafetensorsFile f = read_safetensors(init);
  auto meta = [&](const std::string& key) {
    auto it = f.metadata.find(key);
    return it == f.metadata.end() ? std::string() : it->second;
  };
  // Compared as parsed, so files written before a field was added still match.
  // A model of several hypotheses matches without its win weights (this run counts its own).
  auto without_weights = [](Architecture a) {
    a.hypothesis_weights.clear();
    return a;
  };
  const std::string theirs =
      with_codebooks ? vq_architecture_json(parse_vq_architecture(meta("waymark_model"), init.string()))
                     : architecture_json(without_weights(parse_architecture(meta("waymark_model"), init.string())));
  int tile = 1;  // > 1: the head's output layer of a single-hypothesis model copied to each hypothesis
  std::string skip_changed;
  // Parameters this run adds to the initial model's: the x_t kernel's tables (zero, the plain
  // model's output) or its basis (identity, the per-dimension kernel); they keep their start.
  std::vector<std::string> added;
  if (theirs != arch_json && !with_codebooks) {
    Architecture a = without_weights(parse_architecture(meta("waymark_model"), init.string()));
    const Architecture mine = parse_architecture(arch_json, "this run");
    const std::string was = skip_words(a);
    if (a.hypotheses == 1 && mine.hypotheses > 1) {
      a.hypotheses = mine.hypotheses;
      if (architecture_json(a) == arch_json) tile = mine.hypotheses;
    }
    if (a.xt_kernel == 0 && mine.xt_kernel > 0) {
      a.xt_kernel = mine.xt_kernel;
      a.xt_kernel_buckets = mine.xt_kernel_buckets;
      added.push_back("head.xt_kernel");
    }
    if (!a.xt_kernel_mix && mine.xt_kernel_mix) {
      a.xt_kernel_mix = true;
      added.push_back("head.xt_kernel_in");
      added.push_back("head.xt_kernel_out");
    }
    if (skip_given) {
      a.skip_sigma = mine.skip_sigma;
      a.skip_per_dim = mine.skip_per_dim;
      a.skip_posterior = mine.skip_posterior;
      a.input_gate = mine.input_gate;
      if (architecture_json(a) == arch_json) skip_changed = was;
    }
    if (architecture_json(a) != arch_json) added.clear();
    if (!added.empty()) skip_changed = was;
    if (tile > 1 && architecture_json(a) == arch_json)
      skip_changed = was;
    else
      tile = 1;
  }
  if (theirs != arch_json && skip_changed.empty())
    throw Error(init.string() + ": --init model has another architecture than this run (" + meta("waymark_model") +
                " vs " + arch_json +
                "); pass the same --d-model/--layers/--heads/--ff (--skip-sigma and --input-gate may differ, and "
                "--xt-kernel and --hypotheses may be added)");
  // The normalization must be this run's: the same statistics within 0.1 % (features rebuilt
  // by a later version of the same code move a few of them in the fourth digit; a different
  // data set or augmentation moves them far more).
  if (!norm.empty() && meta("waymark_normalization") != normalization_json(norm)) {
    const auto dim = static_cast<int>(norm.mean.size());
    bool close = !meta("waymark_normalization").empty();
    if (close) {
      const Normalization stored = parse_normalization(meta("waymark_normalization"), dim, init.string());
      for (auto [a, b] : {std::pair{&stored.mean, &norm.mean}, {&stored.std, &norm.std}, {&stored.min, &norm.min},
                          {&stored.max, &norm.max}})
        close = close && a->size() == b->size() &&
                ((*a - *b).array().abs() <= 1e-3f * (1.0f + b->array().abs())).all();
    }
    if (!close && !renormalize_given)
      throw Error(init.string() +
                  ": --init model was trained on features with another normalization (rebuilt or augmented data?"
                  " --init-normalization keeps that model's, --init-renormalize carries its weights over to this data's)");
    if (close) renormalize_given = false;
  }
  torch::NoGradGuard ng;
  std::size_t used = 0;
  auto copy = [&](const std::string& name, torch::Tensor dst) {
    const Tensor& t = f.at(name, init.string());
    if (tile > 1 && (name == "head.out.weight" || name == "head.out.bias") &&
        static_cast<std::int64_t>(t.numel()) * tile == dst.numel()) {
      // Each hypothesis starts as the single one, with a little noise (1 % of the weights' spread)
      // so that the winner-takes-all loss can tell them apart.
      std::vector<float> v = t.to_float();
      std::vector<std::int64_t> shape(dst.sizes().begin(), dst.sizes().end()), times(shape.size(), 1);
      shape[0] /= tile;
      times[0] = tile;
      const auto one = torch::from_blob(v.data(), shape, torch::kFloat32).clone();
      const auto tiled = one.repeat(times);
      const double spread = name == "head.out.weight" ? one.std().item<double>() : 0.0;
      dst.copy_(tiled + 0.01 * spread * torch::randn_like(tiled));
      ++used;
      return;
    }
    if (static_cast<std::int64_t>(t.numel()) != dst.numel())
      throw Error(init.string() + ": tensor " + name + " has " + std::to_string(t.numel()) + " values, this run needs " +
                  std::to_string(dst.numel()));
    std::vector<float> v = t.to_float();
    dst.copy_(torch::from_blob(v.data(), dst.sizes(), torch::kFloat32));
    ++used;
  };
  for (auto& p : m.named_parameters())
    if (std::find(added.begin(), added.end(), p.key()) == added.end()) copy(p.key(), p.value());
  if (with_codebooks)
    for (auto& b : m.named_buffers())
      if (b.key() == "codebooks") copy(b.key(), b.value());
  if (used != f.tensors.size())
    throw Error(init.string() + ": --init model has " + std::to_string(f.tensors.size()) + " tensors, this run " +
                std::to_string(used));
  if (renormalize_given && !norm.empty()) {
    if (meta("waymark_normalization").empty())
      throw Error(init.string() + ": --init-renormalize: the model file records no feature normalization");
    auto* net = dynamic_cast<TorchStageNetworkImpl*>(&m);
    if (!net) throw Error(init.string() + ": --init-renormalize applies to the diffusion stages' networks");
    renormalize(*net, parse_normalization(meta("waymark_normalization"), static_cast<int>(norm.mean.size()), init.string()),
                norm);
  }
  return skip_changed;
}

}  // namespace

TrainSummary run_train_command(const TrainCommand& c, const std::function<void(const std::string&)>& line) {
  const auto t0 = std::chrono::steady_clock::now();
  if (c.out.empty()) throw Error("train: -o/--out is required");
  ensure_output_dir(c.out.parent_path().empty() ? fs::path(".") : c.out.parent_path());
  if (c.threads > 0) {
    torch::set_num_threads(c.threads);
    // OpenBLAS keeps its own pool, which busy-waits: cap it too (Debian's LibTorch uses it).
    using SetThreads = void (*)(int);
    if (auto f = reinterpret_cast<SetThreads>(dlsym(RTLD_DEFAULT, "openblas_set_num_threads"))) f(c.threads);
  }
  if (c.device != "cpu" && c.device != "cuda") throw Error("--device must be cpu or cuda, not '" + c.device + "'");
  if (c.device == "cuda" && !torch::cuda::is_available())
    throw Error("--device cuda: this LibTorch has no CUDA support or sees no GPU (build the trainer against a CUDA "
                "LibTorch: scripts/train-device.sh)");
  const torch::Device device(c.device == "cuda" ? torch::kCUDA : torch::kCPU);
  const bool vq_stage = c.stage == "goal_pose_vq", gpt_stage = c.stage == "goal_pose_gpt";
  if (!vq_stage) (void)stage_layout(c.stage);  // unknown stage names fail before loading
  if (c.frame_dropout > 0 && (vq_stage || stage_layout(c.stage).frame_cond == 0))
    throw Error("--frame-dropout applies to the stages with per-token conditions (milestone_poses, infilling), not " +
                c.stage);
  if (gpt_stage && c.vq.empty()) throw Error("train --stage goal_pose_gpt needs --vq (the trained goal_pose_vq file)");
  if (c.ema > 0 && (vq_stage || gpt_stage))
    throw Error("--ema applies to the diffusion stages, not " + c.stage);
  const std::pair<const char*, double> infilling_terms[] = {
      {"--foot-loss", c.foot_loss}, {"--bone-loss", c.bone_loss}, {"--fk-loss", c.fk_loss}, {"--fk-foot-loss", c.fk_foot_loss}};
  if (c.foot_loss_min_speed > 0 && c.foot_loss <= 0)
    throw Error("--foot-loss-min-speed gates the planted-foot term: it needs --foot-loss");
  for (const auto& [flag, weight] : infilling_terms)
    if (weight > 0 && c.stage != "infilling")
      throw Error(std::string(flag) + " applies to --stage infilling (its frames are whole poses with contact labels), not " +
                  c.stage);
  if (c.velocity_loss > 0 && c.stage != "trajectory" && c.stage != "infilling")
    throw Error("--velocity-loss applies to the stages whose tokens are consecutive frames (trajectory, infilling), not " +
                c.stage);
  if (line) line("train " + c.stage + ": reading " + c.data.string());
  // A warm start on other features of the same kind (mirror-augmented, rebuilt) keeps the
  // initial model's normalization, so its weights still read the inputs they were trained on.
  if (c.init_renormalize && c.init.empty()) throw Error("--init-renormalize needs --init (the model to carry over)");
  std::optional<Normalization> init_norm;
  if (c.init_normalization) {
    if (c.init.empty()) throw Error("--init-normalization needs --init (the model whose normalization to keep)");
    if (c.init_renormalize) throw Error("--init-normalization and --init-renormalize exclude each other");
    const SafetensorsFile f0 = read_safetensors(c.init);
    const auto it = f0.metadata.find("waymark_normalization");
    if (it == f0.metadata.end() || it->second.empty())
      throw Error(c.init.string() + ": --init-normalization: the model file records no feature normalization");
    const int dim = vq_stage || gpt_stage ? kGoalPoseDim : stage_layout(c.stage).x_dim;
    init_norm = parse_normalization(it->second, dim, c.init.string());
  }
  StageData all = load_stage_data(c.data, c.stage, init_norm ? &*init_norm : nullptr);
  auto [train, val] = split_holdout(all, c.holdout);
  if (line)
    line("train " + c.stage + ": " + std::to_string(train.size()) + " training samples, " + std::to_string(val.size()) +
         " held out (" + std::to_string(c.holdout.size()) + " takes)");

  TrainOptions o;
  o.steps = c.steps > 0 ? c.steps : default_steps(c.stage);
  o.batch = c.batch;
  o.seed = c.seed;
  o.lr = c.lr > 0 ? c.lr : (vq_stage || gpt_stage ? 3e-4 : 1e-4);
  o.t_power = c.t_power;
  o.frame_dropout = c.frame_dropout;
  o.foot_weight = c.foot_loss;
  o.foot_min_speed = c.foot_loss_min_speed;
  o.bone_weight = c.bone_loss;
  o.fk_weight = c.fk_loss;
  o.fk_foot_weight = c.fk_foot_loss;
  o.velocity_weight = c.velocity_loss;
  o.ema_decay = c.ema;
  o.xt_kernel_lr_scale = c.xt_kernel_lr;
  o.wta_epsilon = c.wta_epsilon;
  o.wta_legs = c.wta_legs;
  o.lr_final_ratio = c.lr_final;
  o.warmup = c.warmup;
  o.checkpoint = c.checkpoint.empty() ? fs::path(c.out.string() + ".ckpt") : c.checkpoint;
  o.checkpoint_every = std::max(100, o.steps / 10);
  o.resume = c.resume;
  o.time_limit_s = c.time_limit;
  o.progress_every = 25;
  o.progress = [&](int step, int steps, double loss, double sps) {
    if (!line) return;
    const double eta = (steps - step) / std::max(sps, 1e-9);
    line("train " + c.stage + ": step " + std::to_string(step) + "/" + std::to_string(steps) + "  loss " +
         fixed(loss, 4) + "  " + fixed(sps, 2) + " steps/s  ETA " + duration(eta));
  };
  torch::manual_seed(c.seed);

  std::string init_hash, init_steps;
  std::string init_skip;  // the initial model's skip preconditioning where this run changed it
  if (!c.init.empty()) {
    init_hash = fnv1a_hex(c.init);
    const SafetensorsFile f0 = read_safetensors(c.init);
    auto it = f0.metadata.find("waymark_total_steps");
    if (it == f0.metadata.end()) it = f0.metadata.find("waymark_train_steps");
    if (it != f0.metadata.end()) init_steps = it->second;
  }
  SafetensorsFile file;
  TrainResult r;
  std::optional<PoseTerms> foot;  // infilling with held-out takes
  std::vector<int> sweep_t;       // diffusion stages with held-out takes: validation_loss_by_t
  std::vector<double> sweep;
  std::optional<HypothesisSpread> spread;  // diffusion stages of several hypotheses with held-out takes
  std::string arch_text;
  std::int64_t params = 0;
  if (vq_stage) {
    VqArchitecture a;
    a.input_dim = kGoalPoseDim;
    a.parts = goal_pose_parts();
    a.latent = kCodeLatent;
    a.codes = kCodesPerSlot;
    a.hidden = 256;
    TorchPartVqVae vq(a);
    for (const auto& p : vq->parameters()) params += p.numel();
    if (!c.init.empty()) {
      warm_start(*vq, c.init, vq_architecture_json(a), all.norm, true);
      torch::NoGradGuard ng;
      vq->embed_sum.copy_(vq->codebooks * vq->cluster_size.unsqueeze(-1));
    }
    vq->to(device);
    const StageData train_on = train.to(device), val_on = val.to(device);
    r = train_vq(vq, train_on, val.size() ? &val_on : nullptr, o);
    file = export_vq_file(vq, !c.f32, all.norm);
    // Code usage on the training set (a collapsed codebook shows here).
    auto codes = vq_codes(vq, train_on.x).to(torch::kCPU);
    std::ostringstream usage;
    for (std::int64_t p = 0; p < codes.size(1); ++p)
      usage << (p ? ", " : "") << std::get<0>(at::_unique(codes.select(1, p))).size(0);
    file.metadata["waymark_codes_used"] = usage.str();
    arch_text = vq_architecture_json(a);
  } else {
    Architecture a = stage_architecture(c.stage, c.d_model, c.layers, c.heads, c.ff);
    if (c.skip_per_dim && !(c.skip_sigma > 0))
      throw Error("--skip-per-dim needs --skip-sigma (the value of dimensions without a range, e.g. 0.33)");
    if (c.skip_posterior && !(c.skip_sigma > 0))
      throw Error("--skip-posterior needs --skip-sigma (the spread around the network's mean, e.g. 0.07)");
    if (c.skip_sigma > 0) {
      if (gpt_stage) throw Error("--skip-sigma applies to the diffusion stages, not the GPT");
      a.skip_sigma = c.skip_sigma;
      a.skip_per_dim = c.skip_per_dim;
      a.skip_posterior = c.skip_posterior;
    }
    if (c.input_gate > 0) {
      if (gpt_stage) throw Error("--input-gate applies to the diffusion stages, not the GPT");
      a.input_gate = c.input_gate;
    }
    if (c.xt_kernel_mix && c.xt_kernel == 0) throw Error("--xt-kernel-mix needs --xt-kernel (its frames each side)");
    if (c.xt_kernel > 0) {
      if (gpt_stage) throw Error("--xt-kernel applies to the diffusion stages, not the GPT");
      a.xt_kernel = c.xt_kernel;
      a.xt_kernel_buckets = c.xt_kernel_buckets;
      a.xt_kernel_mix = c.xt_kernel_mix;
      parse_architecture(architecture_json(a), "--xt-kernel");  // its checks (equal widths, no --skip-sigma)
    }
    if (c.hypotheses > 1) {
      if (gpt_stage) throw Error("--hypotheses applies to the diffusion stages, not the GPT");
      a.hypotheses = c.hypotheses;
      parse_architecture(architecture_json(a), "--hypotheses");  // its checks (not with --skip-sigma, --xt-kernel)
    }
    TorchStageNetwork net(a, 0.1);
    if (a.hypotheses > 1 && !c.init.empty()) {  // a model of as many hypotheses: its weights go on
      const SafetensorsFile f0 = read_safetensors(c.init);
      const auto it = f0.metadata.find("waymark_model");
      const Architecture ia = it == f0.metadata.end() ? Architecture{} : parse_architecture(it->second, c.init.string());
      if (ia.hypotheses == a.hypotheses && !ia.hypothesis_weights.empty()) {
        torch::NoGradGuard ng;
        net->hypothesis_wins.copy_(torch::tensor(ia.hypothesis_weights, torch::kFloat64).to(torch::kFloat32));
      }
    }
    if (a.skip_per_dim) net->set_skip_sigmas(skip_sigmas(a, all.norm));
    for (const auto& p : net->parameters()) params += p.numel();
    if (!c.init.empty()) {
      init_skip = warm_start(*net, c.init, architecture_json(a), gpt_stage ? Normalization{} : all.norm, false,
                             c.skip_sigma > 0 || c.input_gate > 0, c.init_renormalize);
      if (!init_skip.empty() && line)
        line("train " + c.stage + ": warm start from " + c.init.string() + " with output preconditioning " + init_skip +
             " -> " + skip_words(a) + " (training adapts the network)");
    }
    if (gpt_stage) {
      const PartVqVae engine_vq = PartVqVae::load(c.vq);
      // Codes of the (normalized) goal poses from the trained VQ-VAE through the engine, the
      // one the pipeline decodes with.
      auto encode = [&](const StageData& src) {
        auto x = src.x.contiguous();
        RowMatrix m(x.size(0), x.size(1));
        std::copy(x.data_ptr<float>(), x.data_ptr<float>() + x.numel(), m.data());
        const std::vector<int> k = engine_vq.encode(m);
        std::vector<std::int64_t> k64(k.begin(), k.end());
        return torch::tensor(k64, torch::kInt64).view({x.size(0), static_cast<std::int64_t>(kCodeSlots)});
      };
      if (engine_vq.architecture().parts.size() != static_cast<std::size_t>(kCodeSlots))
        throw Error(c.vq.string() + ": the VQ-VAE has " + std::to_string(engine_vq.architecture().parts.size()) +
                    " parts, the GPT needs " + std::to_string(kCodeSlots));
      train.codes = encode(train);
      if (val.size()) val.codes = encode(val);
      net->to(device);
      const StageData train_on = train.to(device), val_on = val.to(device);
      r = train_gpt(net, train_on, val.size() ? &val_on : nullptr, o);
    } else {
      net->to(device);
      const StageData train_on = train.to(device), val_on = val.to(device);
      r = train_diffusion_stage(net, train_on, val.size() ? &val_on : nullptr, o);
      if (c.stage == "infilling" && val.size()) foot = validation_pose_terms(net, val_on, o.seed + 7);
      if (val.size() && a.hypotheses > 1) spread = hypothesis_spread(net, val_on, o.seed + 7);
      if (val.size()) {
        sweep_t = noise_sweep_steps(net->arch.train_steps);
        sweep = validation_loss_by_t(net, val_on, sweep_t, o.seed + 11);
      }
    }
    if (a.hypotheses > 1) net->arch.hypothesis_weights = a.hypothesis_weights = hypothesis_weights(net);
    file = export_model_file(net, !c.f32, gpt_stage ? Normalization{} : all.norm);
    arch_text = architecture_json(a);
  }
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::string holdout;
  for (const auto& h : c.holdout) holdout += (holdout.empty() ? "" : ",") + h;
  file.metadata["waymark_data_hash"] = all.data_hash;
  file.metadata["waymark_command"] = c.command_line;
  // The roots the model was trained on (DatasetBuildOptions::root_smoothing): generation
  // smooths its trajectory as much before this stage reads it.
  if (!all.root_smoothing.empty()) file.metadata["waymark_root_smoothing"] = all.root_smoothing;
  const int steps_done = r.last_step;  // o.steps unless the time limit stopped the run
  file.metadata["waymark_train_steps"] = std::to_string(steps_done);
  if (!c.init.empty()) {
    file.metadata["waymark_init"] = init_hash;
    // Steps over the whole chain of warm starts, so a model's card says how far it was trained.
    long long before = 0;
    try {
      before = init_steps.empty() ? 0 : std::stoll(init_steps);
    } catch (const std::exception&) {
    }
    file.metadata["waymark_total_steps"] = std::to_string(before + steps_done);
  }
  file.metadata["waymark_holdout"] = holdout;
  file.metadata["waymark_license"] =
      "Trained on the data named by waymark_data_hash; a model trained on SAMP inherits its non-commercial research "
      "terms.";
  const std::string bytes = serialize_safetensors(file);
  // Check the export loads in the engine before anything is written.
  if (vq_stage)
    (void)PartVqVae::from_file(parse_safetensors(bytes, c.out.string()), c.out.string());
  else
    (void)StageNetwork::from_file(parse_safetensors(bytes, c.out.string()), c.out.string());

  std::ostringstream card;
  card << "# Model card: " << c.out.filename().string() << "\n\n"
       << "| | |\n|---|---|\n"
       << "| stage | `" << c.stage << "` |\n"
       << "| command | `" << c.command_line << "` |\n"
       << "| data | `" << c.data.string() << "` (feature files of `waymark dataset build"
       << all.build_flags << "`), data hash `"
       << all.data_hash << "` |\n"
       << "| samples | " << train.size() << " training, " << val.size() << " held out |\n"
       << "| held-out takes | " << (holdout.empty() ? "none" : holdout) << " |\n"
       << "| architecture | `" << arch_text << "` |\n"
       << "| parameters | " << params << " (" << (c.f32 ? "F32" : "F16") << " file, " << bytes.size() / 1024
       << " KiB) |\n"
       << "| steps | " << steps_done
       << (r.time_limited ? " of " + std::to_string(o.steps) + ", stopped by --time-limit " + fixed(c.time_limit, 0) + " s"
                          : std::string())
       << " (batch " << o.batch << ", lr " << o.lr << ", t power " << o.t_power << ", seed "
       << c.seed << (r.first_step ? ", resumed at " + std::to_string(r.first_step) : std::string())
       << (c.lr_final != 1.0 ? ", cosine decay to lr x " + fixed(c.lr_final, 3) : std::string())
       << (c.warmup > 0 ? ", warm-up " + std::to_string(c.warmup) : std::string())
       << (c.frame_dropout > 0 ? ", per-token conditions dropped " + fixed(100 * c.frame_dropout, 0) + " %"
                               : std::string())
       << (c.foot_loss > 0 ? ", planted-foot term x " + fixed(c.foot_loss, 3) : std::string())
       << (c.foot_loss_min_speed > 0 ? " where the root moves at least " + fixed(c.foot_loss_min_speed, 2) + " m/s"
                                     : std::string())
       << (c.bone_loss > 0 ? ", bone-length term x " + fixed(c.bone_loss, 3) : std::string())
       << (c.fk_loss > 0 ? ", rotation-position term x " + fixed(c.fk_loss, 3) : std::string())
       << (c.fk_foot_loss > 0 ? ", rotation planted-foot term x " + fixed(c.fk_foot_loss, 3) : std::string())
       << (c.velocity_loss > 0 ? ", velocity term x " + fixed(c.velocity_loss, 3) : std::string())
       << (c.hypotheses > 1 ? ", " + std::to_string(c.hypotheses) + " hypotheses, winner-takes-all with " +
                                  fixed(c.wta_epsilon, 3) + " on their mean" +
                                  (c.wta_legs > 0 ? ", the winner picked with the legs' error x " + fixed(c.wta_legs, 2)
                                                  : std::string())
                            : std::string())
       << (c.ema > 0 ? ", weights: moving average, decay " + fixed(c.ema, 5) : std::string()) << ") |\n"
       << (c.init.empty() ? std::string()
                          : "| warm start | `" + c.init.string() + "` (hash `" + init_hash + "`" +
                                (init_steps.empty() ? std::string() : ", " + init_steps + " steps before") +
                                (init_skip.empty() ? std::string()
                                                   : ", its output preconditioning " + init_skip + " changed to " +
                                                         skip_words(parse_architecture(arch_text, "this run"))) +
                                ") |\n")
       << "| time | " << duration(secs) << " (" << fixed(r.losses.size() / std::max(r.seconds, 1e-9), 2)
       << " steps/s, " << (c.device == "cuda" ? "CUDA" : "CPU") << ", LibTorch " << TORCH_VERSION << ", "
       << torch::get_num_threads() << " threads) |\n"
       << "| final training loss | " << fixed(r.final_loss, 4) << " (mean of the last 100 steps; first step "
       << (r.losses.empty() ? std::string("-") : fixed(r.losses.front(), 4)) << ") |\n"
       << "| validation loss | " << (r.validation_loss >= 0 ? fixed(r.validation_loss, 4) : std::string("-"))
       << " (held-out takes"
       << (r.validation_loss_raw >= 0 ? "; the last step's weights: " + fixed(r.validation_loss_raw, 4) : std::string())
       << ") |\n";
  if (spread) {
    const Architecture ha = parse_architecture(arch_text, "this run");
    card << "| hypotheses | " << ha.hypotheses << ", drawn with the weights ";
    for (std::size_t k = 0; k < ha.hypothesis_weights.size(); ++k)
      card << (k ? " / " : "") << fixed(ha.hypothesis_weights[k], 3);
    card << " (how often each won in training); held out, at the validation draws of t: the nearest errs "
         << fixed(spread->nearest, 4) << " (a drawn one: the validation loss), two of one sample lie "
         << fixed(spread->apart, 4) << " apart (L1) |\n";
  }
  if (!sweep.empty()) {
    card << "| validation loss by noise step | ";
    for (std::size_t i = 0; i < sweep.size(); ++i) card << (i ? ", " : "t = ") << sweep_t[i] << ": " << fixed(sweep[i], 4);
    card << " (x̂₀ of the held-out samples noised to t; a flat row: the network ignores x_t) |\n";
  }
  if (foot)
    card << "| planted-foot drift | " << fixed(100 * foot->foot_drift, 2)
         << " cm per 5 frames on the held-out takes (x̂₀ at the validation draws of t; the takes themselves: "
         << fixed(100 * foot->foot_drift_of_data, 2) << " cm) |\n"
         << "| bone-length error | " << fixed(100 * foot->bone_error, 2)
         << " cm per bone on the held-out takes (x̂₀ at the validation draws of t) |\n"
         << "| rotation-position error | " << fixed(100 * foot->fk_error, 2)
         << " cm per bone: each bone of x̂₀ from where its parent's predicted rotation puts it |\n"
         << "| planted-foot drift, rotations | " << fixed(100 * foot->rotation_foot_drift, 2)
         << " cm per 5 frames: the feet x̂₀'s rotations place down each leg from its pelvis (the BVH's feet) |\n"
         << "| foot jitter | " << fixed(100 * foot->foot_jitter, 2)
         << " cm: ankles and feet of x̂₀ off the midpoint of their neighbouring frames (the takes themselves: "
         << fixed(100 * foot->foot_jitter_of_data, 2) << " cm) |\n";
  if (file.metadata.count("waymark_codes_used"))
    card << "| codes used per part | " << file.metadata["waymark_codes_used"] << " of " << kCodesPerSlot << " |\n";
  card << "\nLosses: diffusion stages L1 on x̂₀ in the normalized space (+ 1e-4 × length cross-entropy for "
          "milestone points"
       << (c.foot_loss > 0 ? "; + " + fixed(c.foot_loss, 3) + " × the planted-foot drift in metres (infilling, training/trainer.h)"
                           : std::string())
       << (c.bone_loss > 0 ? "; + " + fixed(c.bone_loss, 3) + " × the bone-length error in metres (infilling, training/trainer.h)"
                           : std::string())
       << (c.fk_loss > 0 ? "; + " + fixed(c.fk_loss, 3) + " × the rotation-position error in metres (infilling, training/trainer.h)"
                         : std::string())
       << (c.fk_foot_loss > 0 ? "; + " + fixed(c.fk_foot_loss, 3) +
                                    " × the planted-foot drift of the feet the rotations place, in metres (infilling, "
                                    "training/trainer.h)"
                              : std::string())
       << (c.velocity_loss > 0 ? "; + " + fixed(c.velocity_loss, 3) +
                                     " × the L1 of the frame-to-frame differences, normalized (training/trainer.h)"
                               : std::string())
       << "); VQ-VAE reconstruction L1; GPT code cross-entropy.\n\n"
       << "License: a model trained on SAMP (`../shared/data/samp`) inherits SAMP's non-commercial research "
          "terms.\n";
  AtomicOutputSet outs;
  outs.add(c.out, bytes);
  fs::path card_path = c.out;
  card_path.replace_extension(".md");
  outs.add(card_path, card.str());
  outs.commit();
  if (line)
    line("train " + c.stage + ": wrote " + c.out.string() + " and " + card_path.string() + " (final loss " +
         fixed(r.final_loss, 4) + (r.validation_loss >= 0 ? ", validation " + fixed(r.validation_loss, 4) : "") + ", " +
         duration(secs) + ")");
  TrainSummary summary;
  summary.model = c.out;
  summary.card = card_path;
  summary.steps = steps_done;
  summary.time_limited = r.time_limited;
  summary.init_hash = init_hash;
  summary.first_step = r.first_step;
  summary.final_loss = r.final_loss;
  summary.validation_loss = r.validation_loss;
  summary.validation_loss_raw = r.validation_loss_raw;
  for (std::size_t i = 0; i < sweep.size(); ++i) summary.validation_loss_by_t.emplace_back(sweep_t[i], sweep[i]);
  if (foot) {
    summary.validation_foot_drift = foot->foot_drift;
    summary.validation_bone_error = foot->bone_error;
    summary.validation_fk_error = foot->fk_error;
    summary.validation_rotation_foot_drift = foot->rotation_foot_drift;
    summary.validation_foot_jitter = foot->foot_jitter;
  }
  summary.seconds = secs;
  return summary;
}

}  // namespace waymark
