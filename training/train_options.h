#pragma once
// The options of `waymark train`, shared by the CLI and the stand-alone trainer
// (`waymark-train`, the trainer-only build of scripts/train-device.sh), so both take the same
// flags. Header-only: CLI11 and nlohmann-json, no LibTorch.
#include <CLI/CLI.hpp>
#include <cmath>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "training/train_command.h"

namespace waymark {

struct TrainCliOptions {
  TrainCommand command;
  std::string holdout;  // comma-separated, split by train_command_of
  bool json = false;
};

inline void add_train_options(CLI::App* train, TrainCliOptions& o) {
  TrainCommand* tc = &o.command;
  train
      ->add_option("--stage", tc->stage,
                   "goal_pose_vq, goal_pose_gpt, milestone_points, trajectory, milestone_poses, infilling")
      ->required()
      ->check(CLI::IsMember(
          {"goal_pose_vq", "goal_pose_gpt", "milestone_points", "trajectory", "milestone_poses", "infilling"}));
  train->add_option("--data", tc->data, "Feature folder written by 'waymark dataset build'")->required();
  train->add_option("-o,--out", tc->out, "Model file to write (a model card NAME.md is written beside it)")->required();
  train->add_option("--steps", tc->steps, "Optimizer steps (default 3000 for the VQ-VAE, else 2000)")
      ->check(CLI::PositiveNumber);
  train->add_option("--batch", tc->batch, "Batch size")->capture_default_str()->check(CLI::PositiveNumber);
  train->add_option("--d-model", tc->d_model, "Transformer width")->capture_default_str()->check(CLI::Range(8, 4096));
  train->add_option("--layers", tc->layers, "Transformer layers")->capture_default_str()->check(CLI::Range(1, 64));
  train->add_option("--heads", tc->heads, "Attention heads")->capture_default_str()->check(CLI::Range(1, 64));
  train->add_option("--ff", tc->ff, "Feed-forward width (default 4 x d-model)")->check(CLI::PositiveNumber);
  train->add_option("--lr", tc->lr, "Learning rate (default 1e-4 diffusion, 3e-4 VQ-VAE and GPT)")
      ->check(CLI::PositiveNumber);
  train
      ->add_option("--lr-final", tc->lr_final,
                   "Cosine learning-rate decay to lr x this at the last step (1 = constant)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 1.0));
  train->add_option("--warmup", tc->warmup, "Linear learning-rate warm-up steps")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  train->add_option("--seed", tc->seed, "Random seed")->capture_default_str();
  train
      ->add_option("--t-power", tc->t_power,
                   "Diffusion steps drawn as T * u^p: 1 uniform, > 1 more low-noise steps (see docs/design-notes.md)")
      ->capture_default_str()
      ->check(CLI::Range(0.1, 10.0));
  train
      ->add_option("--frame-dropout", tc->frame_dropout,
                   "Milestone poses, infilling: zero a training sample's per-token conditions (each frame's "
                   "state and env) with this probability, so the network learns to read x_t (0 = off, the paper's)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 1.0));
  train
      ->add_option("--foot-loss", tc->foot_loss,
                   "Infilling: add this weight x the planted-foot drift (metres a foot in contact moves over 5 "
                   "frames) to the loss (0 = off, the paper's loss)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 100.0));
  train
      ->add_option("--foot-loss-min-speed", tc->foot_loss_min_speed,
                   "Infilling: the planted-foot term only on frames whose root moves at least this fast (m/s; 0 = "
                   "every planted frame; 0.1: the walks, not the seated feet)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 10.0));
  train
      ->add_option("--velocity-loss", tc->velocity_loss,
                   "Trajectory, infilling: add this weight x the L1 of the frame-to-frame differences (the "
                   "prediction's against the data's, normalized) to the loss (0 = off, the paper's loss)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 100.0));
  train
      ->add_option("--ema", tc->ema,
                   "Diffusion stages: write the moving average of the weights with this decay (e.g. 0.999, "
                   "about the last 1000 steps) instead of the last step's (0 = off)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 0.99999));
  train
      ->add_option("--fk-loss", tc->fk_loss,
                   "Infilling: add this weight x the rotation-position error (metres each bone of the prediction "
                   "is from where its parent's predicted rotation puts it) to the loss (0 = off, the paper's loss)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 100.0));
  train
      ->add_option("--fk-foot-loss", tc->fk_foot_loss,
                   "Infilling: add this weight x the planted-foot drift of the feet the predicted rotations place "
                   "(down each leg from the pelvis, as the BVH shows them) to the loss (0 = off, the paper's loss)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 100.0));
  train
      ->add_option("--bone-loss", tc->bone_loss,
                   "Infilling: add this weight x the bone-length error (metres each bone of the prediction is "
                   "longer or shorter than the data's) to the loss (0 = off, the paper's loss)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 100.0));
  train
      ->add_option("--skip-sigma", tc->skip_sigma,
                   "Skip preconditioning of the denoiser with this data std (0 = off; 0.33 suits SAMP)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 10.0));
  train->add_flag("--skip-per-dim", tc->skip_per_dim,
                  "With --skip-sigma: each output dimension's own data std in the normalized space (from the "
                  "features' ranges) instead of one value");
  train
      ->add_option("--input-gate", tc->input_gate,
                   "x_t enters the network scaled by the Wiener gain of data of this std (~1 at low noise, ~0 "
                   "at pure noise; 0.33 suits SAMP; 0 = off)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 10.0));
  train
      ->add_option("--xt-kernel", tc->xt_kernel,
                   "Diffusion stages: a learned filter of x_t over this many tokens each side added to "
                   "the output (x̂₀ = F + K_t * (x_t − √ᾱ F)); zero at the start, so --init may be a plain model; "
                   "0 = off")
      ->capture_default_str()
      ->check(CLI::Range(0, 32));
  train->add_option("--xt-kernel-buckets", tc->xt_kernel_buckets, "With --xt-kernel: noise levels it has tables for")
      ->capture_default_str()
      ->check(CLI::Range(2, 64));
  train->add_flag("--xt-kernel-mix", tc->xt_kernel_mix,
                  "With --xt-kernel: filter the residual in a learned basis (starting as the identity) instead of "
                  "dimension by dimension; --init may be a model with the per-dimension kernel");
  train
      ->add_option("--xt-kernel-lr", tc->xt_kernel_lr,
                   "With --xt-kernel: its learning rate as a multiple of --lr (its tables start at zero and "
                   "reach ~1 at low noise)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 10000.0));
  train
      ->add_option("--hypotheses", tc->hypotheses,
                   "Diffusion stages: the head gives this many hypotheses of x̂₀, trained winner-takes-all (each "
                   "sample's loss on its nearest); sampling draws one per sample with the frequency it won. --init "
                   "may be a model of one (its head is copied to each); 1 = off")
      ->capture_default_str()
      ->check(CLI::Range(1, 16));
  train
      ->add_option("--wta-epsilon", tc->wta_epsilon,
                   "With --hypotheses: the share of the loss on the mean over all hypotheses (so one that never "
                   "wins still learns)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 1.0));
  train
      ->add_option("--wta-legs", tc->wta_legs,
                   "With --hypotheses on a pose stage (infilling, milestone poses): the legs' (hips to feet) error "
                   "weighted this much more in picking each sample's winner, so the hypotheses part by what the "
                   "legs do; 0 = all values alike")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 100.0));
  train->add_flag("--skip-posterior", tc->skip_posterior,
                  "With --skip-sigma: the Gaussian posterior form — the network gives the mean given the "
                  "conditions, --skip-sigma the spread around it (e.g. 0.07); a warm start from a plain model "
                  "keeps its output at high noise");
  train->add_option("--holdout", o.holdout, "Comma-separated take names kept out of training (validation)");
  train->add_option("--vq", tc->vq, "The trained goal_pose_vq model (for --stage goal_pose_gpt)");
  train->add_option("--checkpoint", tc->checkpoint, "Checkpoint folder (default OUT.ckpt)");
  train
      ->add_option("--init", tc->init,
                   "Warm start from this model file (same stage, size and feature normalization), e.g. the shipped one")
      ->check(CLI::ExistingFile);
  train->add_flag("--init-normalization", tc->init_normalization,
                  "With --init: keep that model's feature normalization (a warm start on other features of the "
                  "same kind, e.g. `dataset build --mirror`)");
  train->add_flag("--init-renormalize", tc->init_renormalize,
                  "With --init: this data's own normalization, the init model's output and input layers carried over "
                  "to it (a warm start on features of another kind, e.g. `dataset build --root-smoothing`)");
  train->add_option("--device", tc->device, "cpu, or cuda (a trainer built against a CUDA LibTorch)")
      ->capture_default_str()
      ->check(CLI::IsMember({"cpu", "cuda"}));
  train
      ->add_option("--time-limit", tc->time_limit,
                   "Stop after this many seconds (the learning rate decays to the limit; the card says where it stopped)")
      ->check(CLI::PositiveNumber);
  train->add_flag("--resume", tc->resume, "Continue from the checkpoint folder");
  train->add_flag("--f32", tc->f32, "Store the weights as F32 (default F16)");
  train->add_flag("--json", o.json, "Print a summary of the run as JSON (progress stays on stderr)");
}

// The command with the --holdout list split; `argv` is recorded in the model card.
inline TrainCommand train_command_of(const TrainCliOptions& o, int argc, char** argv, const std::string& program) {
  TrainCommand c = o.command;
  std::stringstream ss(o.holdout);
  for (std::string h; std::getline(ss, h, ',');)
    if (!h.empty()) c.holdout.push_back(h);
  for (int i = 0; i < argc; ++i) c.command_line += (i ? " " : "") + std::string(i == 0 ? program : argv[i]);
  return c;
}

// `--json`'s summary.
inline nlohmann::json train_summary_json(const TrainCommand& c, const TrainSummary& s) {
  auto round6 = [](double v) { return std::round(v * 1e6) / 1e6; };
  nlohmann::json by_t = nlohmann::json::object();
  for (const auto& [t, v] : s.validation_loss_by_t) by_t[std::to_string(t)] = round6(v);
  return {{"model", s.model.string()},
          {"card", s.card.string()},
          {"stage", c.stage},
          {"device", c.device},
          {"steps", s.steps},
          {"time_limited", s.time_limited},
          {"resumed_at", s.first_step},
          {"final_loss", round6(s.final_loss)},
          {"validation_loss", s.validation_loss >= 0 ? nlohmann::json(round6(s.validation_loss)) : nlohmann::json()},
          {"validation_loss_raw",
           s.validation_loss_raw >= 0 ? nlohmann::json(round6(s.validation_loss_raw)) : nlohmann::json()},
          {"validation_foot_drift",
           s.validation_foot_drift >= 0 ? nlohmann::json(round6(s.validation_foot_drift)) : nlohmann::json()},
          {"validation_bone_error",
           s.validation_bone_error >= 0 ? nlohmann::json(round6(s.validation_bone_error)) : nlohmann::json()},
          {"validation_fk_error",
           s.validation_fk_error >= 0 ? nlohmann::json(round6(s.validation_fk_error)) : nlohmann::json()},
          {"validation_rotation_foot_drift", s.validation_rotation_foot_drift >= 0
                                                 ? nlohmann::json(round6(s.validation_rotation_foot_drift))
                                                 : nlohmann::json()},
          {"validation_foot_jitter",
           s.validation_foot_jitter >= 0 ? nlohmann::json(round6(s.validation_foot_jitter)) : nlohmann::json()},
          {"validation_loss_by_t", s.validation_loss_by_t.empty() ? nlohmann::json() : by_t},
          {"seconds", std::round(s.seconds * 10) / 10}};
}

}  // namespace waymark
