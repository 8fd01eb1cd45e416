#pragma once
// The training loops (reference-implementation.md):
// - diffusion stages: uniform t, cosine noising, self-conditioning (with probability 0.5 a
//   first pass's x̂₀, detached, is fed back), condition dropout (all conditions of a sample
//   zeroed with probability 0.1), L1 on x̂₀ over unpadded tokens, plus the length head's
//   cross-entropy (weight 1e-4) where the network has one; Adam.
// - part VQ-VAE: reconstruction L1 + β‖z_e − sg(z_q)‖² (β = 0.1), straight-through
//   gradients, EMA codebooks (decay 0.99); AdamW.
// - code GPT: cross-entropy of each code given the conditions and the previous codes; AdamW.
// Every loop reports progress (step, loss, steps/s), can write a checkpoint every N steps
// and resume from it, and computes a validation loss on held-out samples when given.
#include <filesystem>
#include <functional>
#include <vector>

#include "training/stage_data.h"
#include "training/torch_network.h"

namespace waymark {

struct TrainOptions {
  int steps = 1000;
  int batch = 64;
  double lr = 1e-4;
  // Learning rate over the run: constant when lr_final_ratio is 1, else a cosine from lr
  // (after `warmup` linear steps) down to lr × lr_final_ratio at the last step.
  double lr_final_ratio = 1.0;
  int warmup = 0;
  double weight_decay = 0.01;  // AdamW (VQ-VAE, GPT)
  double cond_dropout = 0.1;
  // Diffusion stages with per-token conditions (milestone poses, infilling), beyond the paper:
  // the per-token conditions alone of a sample are zeroed with this probability (after the full
  // dropout above), so that the network has to take from x_t what they would have told it — a
  // network whose conditions leave little open learns to ignore x_t (docs/design-notes.md).
  // 0 off.
  double frame_dropout = 0;
  double length_weight = 1e-4;
  double beta = 0.1;  // VQ commitment
  // Diffusion step sampling: t = floor(T · u^t_power), u uniform. 1 is uniform; > 1 puts more
  // steps at low noise, where min-max-normalized data (narrow bulk, wide tails) is otherwise
  // drowned by the noise on most t and the network learns to ignore x_t.
  double t_power = 1.0;
  // Infilling only, beyond the paper: weight of the planted-foot term (foot_drift_loss below)
  // added to the L1 loss; 0 off (the paper's loss).
  double foot_weight = 0;
  // The planted-foot term only where the root moves at least this fast (m/s; foot_drift_loss's
  // min_root_speed): 0 every planted frame; 0.1 the walks alone, where real stance feet stay
  // put (seated people's feet do move, and the term would still a seated model's legs).
  // Measured (FW, 3,525 steps warm, docs/benchmark/history.md, twenty-third session): FD 38.3 /
  // 41.2 against the shipped 37.8 / 40.0 — the seated feet were not why foot-term models lose FD.
  double foot_min_speed = 0;
  // Infilling only, beyond the paper: weight of the bone-length term (bone_length_loss below).
  double bone_weight = 0;
  // Infilling only, beyond the paper: weight of the rotation–position term (fk_consistency_loss).
  double fk_weight = 0;
  // Infilling only, beyond the paper: weight of the planted-foot term on the feet the rotations
  // place (rotation_foot_drift_loss below).
  double fk_foot_weight = 0;
  // Stages whose tokens are consecutive frames (trajectory, infilling), beyond the paper: weight
  // of the velocity term (velocity_loss below) added to the L1 loss; 0 off.
  double velocity_weight = 0;
  // Diffusion stages: > 0 keeps a moving average of the parameters (ema ← d·ema + (1 − d)·θ
  // after each step, from the initial weights) and ends the run with it in the network — the
  // weights of most diffusion models' samples; the average lags the live weights by about
  // 1 / (1 − d) steps. 0: the last step's weights.
  double ema_decay = 0;
  // Diffusion stages with Architecture::xt_kernel: the learning rate of its tables as a multiple
  // of lr (its own Adam parameter group; the schedule scales both alike).
  double xt_kernel_lr_scale = 1;
  // Diffusion stages with Architecture::hypotheses K > 1: the relaxed winner-takes-all loss —
  // each sample's L1 on its nearest hypothesis × (1 − ε) plus the mean over all K × ε (so a
  // hypothesis that never wins still learns); the wins' moving average becomes the model's
  // hypothesis_weights (hypothesis_weights below).
  double wta_epsilon = 0.05;
  // With hypotheses on poses (264 values): the winner is the hypothesis nearest by the L1 over
  // all values plus wta_legs × the L1 over the legs' (hips to feet) — so the hypotheses part
  // by what the legs do; the loss stays the winner's L1 over all values. 0: all values alike.
  double wta_legs = 0;
  std::uint64_t seed = 0;
  int progress_every = 50;
  std::function<void(int step, int steps, double loss, double steps_per_s)> progress;
  std::filesystem::path checkpoint;  // folder; empty: none
  int checkpoint_every = 500;
  bool resume = false;
  // > 0: stop once this many seconds have passed; the learning-rate schedule then runs on
  // whichever is further along, the steps or the time (a time-limited run is not repeatable
  // step for step: how far it gets depends on the machine).
  double time_limit_s = 0;
};

struct TrainResult {
  std::vector<double> losses;   // per step run in this call
  int first_step = 0;           // > 0 when resumed
  int last_step = 0;            // steps done at the end (first_step + losses.size())
  bool time_limited = false;    // stopped by time_limit_s
  double final_loss = 0;        // mean of the last 100 steps (or fewer)
  double validation_loss = -1;  // on the held-out set; −1 without one
  double validation_loss_raw = -1;  // with ema_decay: that of the last step's weights
  double seconds = 0;
};

TrainResult train_diffusion_stage(TorchStageNetwork& net, const StageData& train, const StageData* validation,
                                  const TrainOptions& options);
TrainResult train_vq(TorchPartVqVae& vq, const StageData& train, const StageData* validation,
                     const TrainOptions& options);
// `train.codes` must be set (see vq_codes).
TrainResult train_gpt(TorchStageNetwork& gpt, const StageData& train, const StageData* validation,
                      const TrainOptions& options);

// Architecture::hypotheses: the network's output [B, N, K · D] as [B, N, K, D] (K = 1 included).
torch::Tensor hypotheses_of(const TorchStageNetwork& net, const torch::Tensor& pred);
// Each sample's hypothesis k[b] of `all` [B, N, K, D]: [B, N, D].
torch::Tensor pick_hypotheses(const torch::Tensor& all, const torch::Tensor& k);
// The masked L1 of every hypothesis of every sample against x [B, N, D]: [B, K].
torch::Tensor hypothesis_l1(const torch::Tensor& all, const torch::Tensor& x, const torch::Tensor& pad);
// The hypotheses' probabilities: the network's win averages, normalized (K values summing to 1).
std::vector<double> hypothesis_weights(const TorchStageNetwork& net);

// The nearest-code indices [N, parts] of normalized goal poses.
torch::Tensor vq_codes(TorchPartVqVae& vq, const torch::Tensor& x);

// The planted-foot term of the infilling stage (beyond the paper): how far, in metres, a foot
// that the frame conditions say is in contact at frames i − 5 and i moves in the world between
// them. Each infilling frame's condition carries its trajectory window, whose sample at offset
// −5 is the root of frame i − 5 in frame i's root frame; the ankle and foot joints of x̂₀
// (denormalized with `norm`) at i − 5 are carried into frame i by it and compared with their
// place at i. Weighted by the product of the two frames' ankle contact labels, and only where
// the data's ankle (`target`, the window's x₀) is on the floor at both frames — at most
// kFootFloorHeight up: a label also says a foot rests on a bed or a step, which is not the
// floor plant the sliding metric means. (The gate does not stop what the term does to the
// legs: models trained with it or without shorten the shins in held-out lie_down_9 and
// reebokstep022 — 25–36 cm against 40–43; bone_length_loss below does, docs/benchmark/history.md,
// fifteenth session.) The mean
// over those weights (0 when nothing is planted). `pose`, `target`: [B, 91, 264] normalized;
// `frame`: [B, 91, 437] raw frame conditions.
constexpr double kFootFloorHeight = 0.14;  // m, the ankle's contact distance of the labels
// With min_root_speed > 0 (m/s) only the frame pairs whose root moves at least that fast count.
torch::Tensor foot_drift_loss(const torch::Tensor& pose, const torch::Tensor& target, const torch::Tensor& frame,
                              const Normalization& norm, double min_root_speed = 0);

// The bone-length term (beyond the paper): the mean over frames and the 21 bones of how far, in
// metres, each bone of `pose` (parent to child joint position, denormalized with `norm`) is
// longer or shorter than the same bone of `target` (the data, x₀). A person's bones keep their
// length; the L1 loss on positions alone lets a network trade a bone's length for a smaller
// planted-foot drift (the foot-term models' 25–36 cm shins, docs/benchmark/history.md).
// `pose`, `target`: [B, N, 264] normalized.
torch::Tensor bone_length_loss(const torch::Tensor& pose, const torch::Tensor& target, const Normalization& norm);

// The rotation–position term (beyond the paper): how far, in metres, each bone of `pose`
// (parent to child joint position) is from where the pose's own rotation of the parent puts
// it — the data's bone in the data parent's frame, turned by the predicted parent rotation
// (forward and up, made orthonormal as rotation_from_forward_up does). The BVH is written from
// the rotations, the position terms (foot, bone) act on the joints; this ties the two (the
// data gives 0). Mean over frames and the 21 bones. Shapes as bone_length_loss.
torch::Tensor fk_consistency_loss(const torch::Tensor& pose, const torch::Tensor& target, const Normalization& norm);

// The ankles and feet (left ankle, left foot, right ankle, right foot: [B, N, 4, 3], metres, in
// each frame's root frame) where the pose's own rotations put them: from the predicted pelvis
// down each leg, the data's bones in their data parents' frames turned by the predicted parent
// rotations (fk_consistency_loss's bones). The BVH is written this way — the pelvis and the
// rotations, on bones of fixed length — so these are the feet a BVH of x̂₀ shows. The data gives
// its own joints (to float precision). Shapes as bone_length_loss.
torch::Tensor rotation_foot_positions(const torch::Tensor& pose, const torch::Tensor& target, const Normalization& norm);

// The planted-foot term (foot_drift_loss's measure, its labels and floor gate) on the feet of
// rotation_foot_positions instead of the predicted joints: the foot term acts on the joints,
// which the BVH does not show, while the rotations can turn the leg frame by frame with the
// joints still. Shapes as foot_drift_loss.
torch::Tensor rotation_foot_drift_loss(const torch::Tensor& pose, const torch::Tensor& target, const torch::Tensor& frame,
                                       const Normalization& norm);

// The velocity term (beyond the paper; motion-diffusion work's velocity loss): the L1 between
// the frame-to-frame differences of `pose` and of `target` (x₀), in the normalized space, over
// the pairs of neighbouring tokens that are both unpadded (`pad` [B, N] true at padding;
// undefined: none). The L1 on x̂₀ alone leaves each frame's error free of its neighbours', so a
// network's feet jitter frame to frame about where the data's move smoothly (the shipped
// infilling model's ankles and feet lie 0.81 cm off the midpoint of their neighbours on the
// held-out takes' walking frames, the takes' 0.22: bench/infill_real). Shapes as masked L1:
// [B, N, D].
torch::Tensor velocity_loss(const torch::Tensor& pose, const torch::Tensor& target, const torch::Tensor& pad);

// The feet's jitter: the mean distance, in metres, of the ankle and foot joints of `pose`
// (denormalized, in each frame's root frame) from the midpoint of the same joint at the frames
// before and after, over the interior frames. [B, N, 264] normalized.
torch::Tensor foot_jitter(const torch::Tensor& pose, const Normalization& norm);

// Validation losses (deterministic for a given seed; no gradient).
double diffusion_loss(TorchStageNetwork& net, const StageData& data, std::uint64_t seed);
// Architecture::hypotheses > 1, with diffusion_loss's draws for the seed: the L1 of each sample's
// nearest hypothesis (how well the K cover the data) and the mean L1 between two hypotheses of
// one sample (how far apart they are; 0 when they all say the same).
struct HypothesisSpread {
  double nearest = 0, apart = 0;
};
HypothesisSpread hypothesis_spread(TorchStageNetwork& net, const StageData& data, std::uint64_t seed);
// The pose terms of x̂₀ on `data` (infilling), with the same draws of t and noise as
// diffusion_loss for the seed, in metres: the planted-foot drift, that of the data itself (its
// floor), the bone-length error, the rotation–position error and the planted-foot drift of the
// feet the rotations place, and the feet's jitter (x̂₀'s and the data's).
struct PoseTerms {
  double foot_drift = 0, foot_drift_of_data = 0, bone_error = 0, fk_error = 0, rotation_foot_drift = 0;
  double foot_jitter = 0, foot_jitter_of_data = 0;  // foot_jitter above, metres
};
PoseTerms validation_pose_terms(TorchStageNetwork& net, const StageData& data, std::uint64_t seed);

// The validation loss at fixed noise steps: x̂₀'s L1 on `data` with every sample noised to t
// (the same noise at each t; no self-conditioning), one value per step. A network that reads
// x_t errs far less at t = 0 than at the last step; one that ignores x_t gives a flat row —
// it returns the mean given the conditions whatever x_t says (docs/design-notes.md).
std::vector<double> validation_loss_by_t(TorchStageNetwork& net, const StageData& data, const std::vector<int>& steps,
                                         std::uint64_t seed);
// The steps of that sweep: 0, 100, 200, 400, 700 and 999 of a 1000-step schedule (scaled to
// another length, duplicates dropped).
std::vector<int> noise_sweep_steps(int train_steps);

// The tiny fixed-data form used by tests: x0 [N, tokens, input_dim] without conditions.
std::vector<double> train_denoiser(TorchStageNetwork& net, const torch::Tensor& x0, const TrainOptions& options);

}  // namespace waymark
