#pragma once
// The `waymark` command line: subcommands registered on a CLI11 app. `run_cli` parses,
// runs, prints errors as "waymark: error: MESSAGE" on stderr and returns the exit code:
//   0 success · 1 internal error · 2 usage error · 3 bad input file · 4 impossible task
//   (no path, start inside an obstacle, no anchor) · 5 output could not be written.
#include <ostream>

namespace waymark {

int run_cli(int argc, char** argv, std::ostream& out, std::ostream& err);

}  // namespace waymark
