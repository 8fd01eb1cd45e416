// The `waymark` entry: global options, every command's registration, dispatch, errors.
#include <unistd.h>

#include "core/error.h"
#include "pipeline/cli/cli.h"
#include "pipeline/commands.h"

namespace waymark {

namespace cli {

std::function<void(const std::string&)> progress_printer(const GlobalOptions& g, std::ostream& err) {
  if (g.quiet) return {};
  const bool tty = stderr_is_terminal();
  return [&err, tty](const std::string& line) {
    if (tty)
      err << "\r\033[K" << line << std::flush;
    else
      err << line << "\n";
  };
}

void end_progress_line(std::ostream& err, bool had_progress) {
  if (had_progress && stderr_is_terminal()) err << "\r\033[K" << std::flush;
}

bool stderr_is_terminal() { return ::isatty(STDERR_FILENO) != 0; }

CLI::Option* add_bvh_units_option(CLI::App* app, std::string& units, const std::string& what) {
  return app->add_option("--bvh-units", units, "Length unit of " + what + ": auto, m, cm, mm, in")
      ->capture_default_str()
      ->check(CLI::IsMember({"auto", "m", "cm", "mm", "in"}));
}

CLI::Option* add_joint_map_option(CLI::App* app, std::string& path, const std::string& what) {
  return app->add_option("--joint-map", path,
                         "JSON object naming the file's joint for any of the 22 (e.g. {\"left_wrist\": \"hand_l\"}) "
                         "where the automatic mapping of " + what + " is wrong or fails");
}

}  // namespace cli

using namespace cli;

int run_cli(int argc, char** argv, std::ostream& out, std::ostream& err) {
  CLI::App app{"Waymark: long human motions in cluttered 3D scenes, and their penetration of the scene"};
  app.require_subcommand(1);
  app.fallthrough();  // global options (--threads, --quiet) may also follow the subcommand
  app.set_version_flag("--version", "waymark 0.1.0");
  GlobalOptions g;
  app.add_option("--threads", g.threads, "Worker threads (default: all cores; results do not depend on it)")
      ->check(CLI::NonNegativeNumber);
  app.add_flag("-q,--quiet", g.quiet, "No progress and no summaries (errors and --json results still print)");

  const Io io{out, err, argc, argv};
  std::vector<Command> commands;
  add_inspect(app, g, io, commands);
  add_plan(app, g, io, commands);
  add_dataset(app, g, io, commands);
  add_eval(app, g, io, commands);
  add_check(app, g, io, commands);
  add_generate(app, g, io, commands);
  add_view(app, g, io, commands);
  add_train(app, g, io, commands);

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    out << app.help();
    return 0;
  } catch (const CLI::CallForAllHelp& e) {
    out << app.help("", CLI::AppFormatMode::All);
    return 0;
  } catch (const CLI::CallForVersion& e) {
    out << e.what() << "\n";
    return 0;
  } catch (const CLI::ParseError& e) {
    err << "waymark: error: " << e.what() << "\n";
    err << "run 'waymark --help' for usage\n";
    return 2;
  }
  try {
    for (const Command& c : commands)
      if (c.app->parsed()) return c.run();
  } catch (const Error& e) {
    err << "waymark: error: " << e.what() << "\n";
    return static_cast<int>(e.kind());
  } catch (const std::exception& e) {
    err << "waymark: internal error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}

}  // namespace waymark
