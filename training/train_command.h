#pragma once
// `waymark train`: trains one stage on the feature files of `waymark dataset build` and
// writes the model file plus its model card (NAME.md beside it). No LibTorch types here,
// so the CLI compiles without the trainer; builds without -DWAYMARK_TRAINING=ON report
// that the trainer is missing.
#include <filesystem>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "core/error.h"
#include "diffusion/model.h"
#include "motion/stage_layout.h"

namespace waymark {

struct TrainCommand {
  std::string stage;                    // goal_pose_vq, goal_pose_gpt, milestone_points, ...
  std::filesystem::path data, out, vq;  // vq: the trained VQ-VAE (goal_pose_gpt only)
  std::filesystem::path checkpoint;     // folder; default OUT.ckpt
  std::filesystem::path init;           // warm start: a model file of the same stage and size
  bool init_normalization = false;      // normalize with the init model's statistics, not the data's
  bool init_renormalize = false;        // the init model's weights carried over to the data's statistics
  int steps = 0;                        // 0: the stage's default
  int batch = 32;
  int d_model = 128, layers = 4, heads = 4, ff = 0;  // ff 0: 4 × d_model
  double lr = 0;                                     // 0: 1e-4 (diffusion), 3e-4 (VQ, GPT)
  double lr_final = 1.0;                             // cosine decay to lr × this (1: constant)
  int warmup = 0;                                    // linear warm-up steps
  double t_power = 1.0;                              // diffusion step sampling (trainer.h)
  double frame_dropout = 0;  // per-token conditions of a sample zeroed with this probability (trainer.h)
  double skip_sigma = 0;                             // skip preconditioning (diffusion/model.h); 0 off
  bool skip_per_dim = false;  // with skip_sigma: each dimension's own data std (diffusion/model.h)
  bool skip_posterior = false;  // with skip_sigma: the Gaussian posterior form (diffusion/model.h)
  double input_gate = 0;        // x_t scaled by the Wiener gain of this std (diffusion/model.h); 0 off
  int xt_kernel = 0;            // the x_t kernel's frames each side (diffusion/model.h); 0 off
  int xt_kernel_buckets = 8;    // its noise-level tables
  bool xt_kernel_mix = false;   // filtered in a learned basis (diffusion/model.h)
  double xt_kernel_lr = 100;    // its learning rate as a multiple of --lr (trainer.h)
  int hypotheses = 1;           // diffusion stages: x̂₀ hypotheses of the head (diffusion/model.h); 1 off
  double wta_epsilon = 0.05;    // with hypotheses: the relaxed winner-takes-all's share of the mean (trainer.h)
  double wta_legs = 0;          // with hypotheses on poses: the legs' weight in picking the winner (trainer.h)
  double foot_loss = 0;                              // infilling: planted-foot term weight (trainer.h); 0 off
  double foot_loss_min_speed = 0;  // infilling: the planted-foot term only where the root moves this fast (m/s)
  double bone_loss = 0;                              // infilling: bone-length term weight (trainer.h); 0 off
  double fk_loss = 0;                                // infilling: rotation–position term weight (trainer.h); 0 off
  double fk_foot_loss = 0;  // infilling: planted-foot term on the feet the rotations place (trainer.h); 0 off
  double velocity_loss = 0;                          // trajectory, infilling: velocity term weight (trainer.h); 0 off
  double ema = 0;                                    // diffusion stages: weight moving-average decay; 0 off
  std::uint64_t seed = 0;
  std::vector<std::string> holdout;  // take names kept out of training (validation)
  bool resume = false, f32 = false;
  int threads = 0;
  std::string device = "cpu";  // cpu | cuda (a LibTorch built with CUDA and a visible GPU)
  double time_limit = 0;       // seconds; > 0: stop after this long (the learning rate decays to it)
  std::string command_line;  // recorded in the model card
};

// The architecture of a stage (motion/stage_layout.h) at the given size; ff 0 = 4 × d.
inline Architecture stage_architecture(const std::string& stage, int d_model, int layers, int heads, int ff = 0) {
  const StageLayout L = stage_layout(stage);
  Architecture a;
  a.stage = stage;
  a.input_dim = L.x_dim;
  a.output_dim = stage == "goal_pose_gpt" ? kCodesPerSlot : L.x_dim;
  a.d_model = d_model;
  a.layers = layers;
  a.heads = heads;
  a.ff = ff > 0 ? ff : 4 * d_model;
  a.prefix = L.prefix;
  a.max_tokens = static_cast<int>(L.prefix.size()) + L.tokens;
  a.frame_cond = L.frame_cond;
  a.length_classes = L.length_classes;
  a.length_min = L.length_min;
  a.causal = L.causal;
  a.self_condition = L.self_condition;
  if (a.d_model % a.heads) throw Error("--d-model must be divisible by --heads");
  return a;
}

// True when this build includes the trainer.
bool trainer_available();
// What a finished run wrote and measured (`waymark train --json`).
struct TrainSummary {
  std::filesystem::path model, card;
  int steps = 0, first_step = 0;                             // steps run in all; first_step > 0: resumed
  bool time_limited = false;                                 // stopped by time_limit before the last step
  std::string init_hash;                                     // warm start: the initial model's hash
  double final_loss = 0, validation_loss = -1, seconds = 0;  // validation -1: nothing held out
  double validation_loss_raw = -1;                           // with --ema: the last step's weights'
  double validation_foot_drift = -1;                         // infilling: metres per 5 frames (trainer.h); −1 none
  double validation_bone_error = -1;                         // infilling: metres per bone (trainer.h); −1 none
  double validation_fk_error = -1;                           // infilling: metres per bone (trainer.h); −1 none
  double validation_rotation_foot_drift = -1;                // infilling: metres per 5 frames (trainer.h); −1 none
  double validation_foot_jitter = -1;                        // infilling: metres (trainer.h foot_jitter); −1 none
  std::vector<std::pair<int, double>> validation_loss_by_t;  // diffusion stages: (t, L1), trainer.h; empty none
};

// Runs the command; `line` gets progress lines (may be empty). Throws Error.
TrainSummary run_train_command(const TrainCommand& c, const std::function<void(const std::string&)>& line);

}  // namespace waymark
