// The trainer's entry point in builds without LibTorch (-DWAYMARK_TRAINING=OFF).
#include "core/error.h"
#include "training/train_command.h"

namespace waymark {

bool trainer_available() { return false; }

TrainSummary run_train_command(const TrainCommand&, const std::function<void(const std::string&)>&) {
  throw Error(
      "this waymark was built without the trainer: configure with -DWAYMARK_TRAINING=ON (needs Debian's "
      "libtorch-dev) and rebuild");
}

}  // namespace waymark
