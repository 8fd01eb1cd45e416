#pragma once
// `waymark dataset build`: turns a BVH + JSON dataset into the training arrays of every
// model stage (docs/dataset.md). The same feature code as generation: motion/representation
// for poses, windows and milestones, scene/features for I and env.
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

namespace waymark {

struct DatasetBuildOptions {
  int threads = 0;
  std::string bvh_units = "auto";                    // auto | m | cm | mm | in
  std::string joint_map;                             // --joint-map FILE.json (empty: none)
  int goal_pose_stride = 3;                          // frames between goal-pose samples
  int infill_stride = 30;                            // frames between infilling windows
  bool mirror = false;  // also each take reflected in x = 0, left and right swapped (NAME~mirrored)
  // Roots smoothed by a Gaussian of this many frames (0: the pelvis as it is, root_of): the
  // steps' sway and surge then lie in the poses (the pelvis off the root), not in the path
  // (docs/design-notes.md, "A root without the steps' sway"). Recorded as
  // `__metadata__.root_smoothing`, carried into the models trained on it.
  double root_smoothing = 0;
  // Bend augmentation: every take (and mirror image) also `bent_copies` more times with its
  // roots moved off their path by a smooth random offset — sideways and along, `bend` metres
  // rms, and its facing turned by `bend_yaw` degrees rms; offsets correlated over
  // kBendSigma frames — while the body stays where it was, so the poses hold the difference
  // (NAME~bent1 …, held out with NAME). For the motion-infilling model: feet that plant against
  // any smooth root path, such as the trajectory stage's, not only the take's own
  // (docs/design-notes.md, "Feet planted against any path"). Recorded as
  // `__metadata__.bent_copies` and `bend`.
  int bent_copies = 0;
  double bend = 0.08, bend_yaw = 8.0;
  std::function<void(const std::string&)> progress;  // one line per take; may be empty
};

struct DatasetBuildSummary {
  std::size_t takes = 0, frames = 0;
  std::vector<std::pair<std::string, std::string>> skipped;  // (take, reason)
  std::vector<std::pair<std::string, std::size_t>> samples;  // (stage, count)
  std::string data_hash;
  std::vector<std::string> files;  // written, relative to the output folder
};

// Writes FEATURES_DIR/{frames, object_grids, goal_pose, milestone_points, trajectory,
// milestone_poses, infilling}.safetensors and summary.json, all atomically. Same inputs
// give identical files for any thread count.
DatasetBuildSummary build_dataset(const std::filesystem::path& data_dir, const std::filesystem::path& out_dir,
                                  const DatasetBuildOptions& options = {});

struct DatasetPackSummary {
  std::vector<std::string> files;        // written, relative to the output folder
  std::size_t bytes_in = 0, bytes_out = 0;  // safetensors bytes before and after
};

// `waymark dataset pack`: a compact copy of FEATURES_DIR for carrying to another machine
// (scripts/train-device.sh), read by the trainer like the original. F32 tensors of 64k values
// or more (poses, states, the stages' x, the object grids) become packed columns
// (core/packed_columns.h: 16 bits per value, within half a step of the column's range) — F16
// is not enough for columns whose spread is small next to their values — except the
// normalization statistics (stats.*), which stay exact so models trained on the pack keep the
// original's normalization. Tensors of other types, metadata and summary.json are copied as they are;
// `__metadata__.waymark_packed` is "1". Written atomically; the output folder must differ from
// the input. Compresses well afterwards (tar -cJf: SAMP's 270 MB → about 35 MB).
DatasetPackSummary pack_dataset(const std::filesystem::path& features_dir, const std::filesystem::path& out_dir);

}  // namespace waymark
