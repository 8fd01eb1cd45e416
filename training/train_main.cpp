// waymark-train: the trainer alone (the `waymark train` command without the rest of Waymark),
// built by the trainer-only configuration (-DWAYMARK_TRAINER_ONLY=ON) where only LibTorch,
// Eigen, CLI11 and nlohmann-json are at hand — a GPU machine (scripts/train-device.sh).
#include <iostream>

#include "core/error.h"
#include "training/train_options.h"

int main(int argc, char** argv) {
  using namespace waymark;
  CLI::App app("waymark-train: train one Waymark model stage on the feature files of 'waymark dataset build'");
  TrainCliOptions o;
  bool quiet = false;
  int threads = 0;
  add_train_options(&app, o);
  app.add_option("--threads", threads, "CPU threads (0: LibTorch's default)")->check(CLI::NonNegativeNumber);
  app.add_flag("-q,--quiet", quiet, "No progress lines");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  try {
    TrainCommand c = train_command_of(o, argc, argv, "waymark-train");
    c.threads = threads;
    const TrainSummary s = run_train_command(c, [&](const std::string& line) {
      if (!quiet) std::cerr << line << "\n";
    });
    if (o.json) std::cout << train_summary_json(c, s).dump() << "\n";
    return 0;
  } catch (const Error& e) {  // the exit codes of `waymark` (README, Commands)
    std::cerr << "waymark-train: error: " << e.what() << "\n";
    return static_cast<int>(e.kind());
  } catch (const std::exception& e) {
    std::cerr << "waymark-train: internal error: " << e.what() << "\n";
    return 1;
  }
}
