#pragma once
// The `waymark` command line, one file per command. Each file registers its subcommand on
// the CLI11 app and says how to run it; cli.cpp parses, dispatches, prints errors and picks
// the exit codes (pipeline/commands.h). Commands print; the library code they call throws.
#include <CLI/CLI.hpp>
#include <functional>
#include <ostream>
#include <string>
#include <vector>

namespace waymark::cli {

// Options before or after the subcommand.
struct GlobalOptions {
  int threads = 0;
  bool quiet = false;
};

struct Io {
  std::ostream& out;
  std::ostream& err;
  int argc = 0;
  char** argv = nullptr;
};

// A registered subcommand and what runs it once it is parsed (returns the exit code).
struct Command {
  CLI::App* app = nullptr;
  std::function<int()> run;
};

// Progress on stderr: one updating line on a terminal, plain lines otherwise, nothing with
// --quiet. Every command follows this; --json output goes to stdout, so progress never mixes
// with it. An empty function with --quiet.
std::function<void(const std::string&)> progress_printer(const GlobalOptions& g, std::ostream& err);
// Ends an updating progress line on a terminal (no-op otherwise).
void end_progress_line(std::ostream& err, bool had_progress);
bool stderr_is_terminal();

// "auto, m, cm, mm, in" for --bvh-units of the readers.
CLI::Option* add_bvh_units_option(CLI::App* app, std::string& units, const std::string& what);
// --joint-map FILE.json for the readers of `what` (motion/skeleton_mapping.h).
CLI::Option* add_joint_map_option(CLI::App* app, std::string& path, const std::string& what);

void add_inspect(CLI::App& app, const GlobalOptions& g, const Io& io, std::vector<Command>& commands);
void add_plan(CLI::App& app, const GlobalOptions& g, const Io& io, std::vector<Command>& commands);
void add_dataset(CLI::App& app, const GlobalOptions& g, const Io& io, std::vector<Command>& commands);
void add_eval(CLI::App& app, const GlobalOptions& g, const Io& io, std::vector<Command>& commands);
void add_check(CLI::App& app, const GlobalOptions& g, const Io& io, std::vector<Command>& commands);
void add_generate(CLI::App& app, const GlobalOptions& g, const Io& io, std::vector<Command>& commands);
void add_view(CLI::App& app, const GlobalOptions& g, const Io& io, std::vector<Command>& commands);
void add_train(CLI::App& app, const GlobalOptions& g, const Io& io, std::vector<Command>& commands);

}  // namespace waymark::cli
