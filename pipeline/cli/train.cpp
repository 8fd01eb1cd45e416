// waymark train --stage S --data FEATURES -o MODEL: one model stage (needs the LibTorch build).
// The options are training/train_options.h's, shared with the stand-alone `waymark-train`.
#include "pipeline/cli/cli.h"
#include "training/train_options.h"

namespace waymark::cli {

namespace {

int run_train(TrainCommand c, bool as_json, const GlobalOptions& g, std::ostream& out, std::ostream& err) {
  c.threads = g.threads;
  const auto progress = progress_printer(g, err);
  const bool tty = stderr_is_terminal();
  const TrainSummary s = run_train_command(c, [&](const std::string& l) {
    if (!progress) return;
    // Step lines update one line on a terminal; other lines stay.
    progress(l);
    if (tty && l.find(": step ") == std::string::npos) err << "\n";
  });
  if (progress && tty) err << "\r\033[K" << std::flush;
  if (as_json) out << train_summary_json(c, s).dump() << "\n";
  return 0;
}

}  // namespace

void add_train(CLI::App& app, const GlobalOptions& g, const Io& io, std::vector<Command>& commands) {
  auto o = std::make_shared<TrainCliOptions>();
  CLI::App* train = app.add_subcommand("train", "Train one model stage on the feature files of 'dataset build'");
  add_train_options(train, *o);
  commands.push_back({train, [o, &g, io] {
                        return run_train(train_command_of(*o, io.argc, io.argv, "waymark"), o->json, g, io.out,
                                         io.err);
                      }});
}

}  // namespace waymark::cli
