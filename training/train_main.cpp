// waymark-train: the trainer alone (the `waymark train` command without the rest of Waymark),
// built by the trainer-only configuration (-DWAYMARK_TRAINER_ONLY=ON) where only LibTorch,
// Eigen, CLI11 and nlohmann-json are at hand — a GPU machine (scripts/train-device.sh).
#include <unistd.h>

#include <iostream>

#include "core/error.h"
#include "training/train_options.h"

int main(int argc, char** argv) {
  using namespace waymark;
  CLI::App app("waymark-train: train one Waymark model stage on the feature files of 'waymark dataset build'");
  TrainCliOptions o;
  bool quiet = false;
  int threads = 0;
  std::string recorded;
  add_train_options(&app, o);
  app.add_option("--threads", threads, "CPU threads (0: LibTorch's default)")->check(CLI::NonNegativeNumber);
  app.add_flag("-q,--quiet", quiet, "No progress lines");
  // `waymark train` runs this program; the model card records the command as the user typed it.
  app.add_option("--recorded-as", recorded, "The command line the model card records")->group("");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  try {
    TrainCommand c = train_command_of(o, argc, argv, "waymark-train");
    c.threads = threads;
    if (!recorded.empty()) c.command_line = recorded;
    // On a terminal the step lines update one line; other lines stay.
    const bool tty = ::isatty(STDERR_FILENO) != 0;
    const TrainSummary s = run_train_command(c, [&](const std::string& line) {
      if (quiet) return;
      const bool step = line.find(": step ") != std::string::npos;
      if (tty)
        std::cerr << "\r\033[K" << line << (step ? "" : "\n") << std::flush;
      else
        std::cerr << line << "\n";
    });
    if (tty && !quiet) std::cerr << "\r\033[K" << std::flush;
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
