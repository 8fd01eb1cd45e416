#pragma once
// Training inputs of each stage, assembled from the feature files of `waymark dataset
// build` (docs/dataset.md) with the layout of motion/stage_layout.h. Outputs (x) are
// normalized with the stage file's statistics; conditions are raw.
#include <torch/torch.h>

#include <filesystem>
#include <string>
#include <vector>

#include "diffusion/model.h"

namespace waymark {

struct StageData {
  std::string stage;
  torch::Tensor x;                    // [N, tokens, x_dim] normalized (goal_pose_vq: [N, 269])
  torch::Tensor pad;                  // [N, tokens] bool (true = padding) or undefined
  std::vector<torch::Tensor> prefix;  // each [N, dim]
  torch::Tensor frame;                // [N, tokens, frame_cond] or undefined
  torch::Tensor length;               // [N] int64 (milestone_points) or undefined
  std::vector<std::string> take;      // source take per sample
  Normalization norm;
  std::string data_hash;
  std::string root_smoothing;  // __metadata__.root_smoothing of the features (empty: none)
  // The `dataset build` flags the features' metadata records (" --mirror --root-smoothing 8
  // --bent-copies 2 --bend 0.08 --bend-yaw 8"; empty: none), for the model card.
  std::string build_flags;

  torch::Tensor codes;  // [N, 6] int64 (goal_pose_gpt, from the VQ-VAE)

  std::int64_t size() const { return static_cast<std::int64_t>(take.size()); }
  StageData select(const torch::Tensor& index) const;  // index: int64 on the CPU
  StageData to(const torch::Device& device) const;      // every tensor moved to `device`
};

// Reads FEATURES_DIR for `stage` (goal_pose_vq, goal_pose_gpt, milestone_points, trajectory,
// milestone_poses, infilling). goal_pose_gpt has the goal poses as x (the VQ-VAE turns them
// into codes) and its prefix conditions. Errors name the file and the missing tensor.
// `normalization`: use these statistics instead of the data's own (a warm start that keeps
// the initial model's, e.g. on mirror-augmented features); null: computed from the data.
StageData load_stage_data(const std::filesystem::path& features_dir, const std::string& stage,
                          const Normalization* normalization = nullptr);

// Splits by take name: samples whose take is in `holdout` go to the second set.
std::pair<StageData, StageData> split_holdout(const StageData& d, const std::vector<std::string>& holdout);

}  // namespace waymark
