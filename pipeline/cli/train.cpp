// waymark train --stage S --data FEATURES -o MODEL: one model stage. The trainer is the
// program `waymark-train` beside this one (built with -DWAYMARK_TRAINING=ON): `waymark`
// itself does not link LibTorch, whose loading alone took 0.6–0.7 s of CPU in every command. The
// options are training/train_options.h's, so both programs take the same flags; this command
// checks them, then runs `waymark-train` with them and the global --threads / --quiet, and
// the model card records the command as typed (`waymark train ...`).
#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>

#include "core/error.h"
#include "pipeline/cli/cli.h"
#include "training/train_options.h"

extern char** environ;

namespace waymark::cli {

namespace {

namespace fs = std::filesystem;

fs::path trainer_path() {
  std::error_code ec;
  const fs::path self = fs::read_symlink("/proc/self/exe", ec);
  return (ec ? fs::path(".") : self.parent_path()) / "waymark-train";
}

// The train command's own arguments: everything after the `train` token, less the global
// options (passed on from `g`, so none is given twice).
std::vector<std::string> trainer_arguments(int argc, char** argv, const GlobalOptions& g, const std::string& recorded) {
  int at = 1;
  while (at < argc && !(std::strcmp(argv[at], "train") == 0 && std::strcmp(argv[at - 1], "--threads") != 0)) ++at;
  std::vector<std::string> a = {"waymark-train"};
  for (int i = at + 1; i < argc; ++i) {
    const std::string s = argv[i];
    if (s == "-q" || s == "--quiet" || s.rfind("--threads=", 0) == 0) continue;
    if (s == "--threads") {
      ++i;
      continue;
    }
    a.push_back(s);
  }
  a.insert(a.end(), {"--threads", std::to_string(g.threads), "--recorded-as", recorded});
  if (g.quiet) a.push_back("-q");
  return a;
}

// Runs the trainer; its output goes to the standard streams, or through files to other
// streams (run_cli called by a program with its own).
int run_train(const TrainCliOptions& o, const GlobalOptions& g, const Io& io) {
  const fs::path trainer = trainer_path();
  if (!fs::exists(trainer))
    throw Error("the trainer " + trainer.string() +
                " is not installed beside this waymark: configure with -DWAYMARK_TRAINING=ON (needs Debian's "
                "libtorch-dev) and rebuild");
  const std::string recorded = train_command_of(o, io.argc, io.argv, "waymark").command_line;
  std::vector<std::string> args = trainer_arguments(io.argc, io.argv, g, recorded);
  std::vector<char*> argv;
  for (std::string& s : args) argv.push_back(s.data());
  argv.push_back(nullptr);
  io.out.flush();
  io.err.flush();
  std::cout.flush();
  std::cerr.flush();
  const bool standard = &io.out == &std::cout && &io.err == &std::cerr;
  fs::path captured[2];
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  if (!standard) {
    const fs::path dir = fs::temp_directory_path();
    for (int k = 0; k < 2; ++k) {
      captured[k] = dir / ("waymark-train-" + std::to_string(::getpid()) + (k ? ".err" : ".out"));
      posix_spawn_file_actions_addopen(&actions, k ? STDERR_FILENO : STDOUT_FILENO, captured[k].c_str(),
                                       O_WRONLY | O_CREAT | O_TRUNC, 0600);
    }
  }
  pid_t pid = 0;
  const int rc = posix_spawn(&pid, trainer.c_str(), &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (rc != 0) throw Error("could not start the trainer " + trainer.string() + ": " + std::strerror(rc));
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0)
    if (errno != EINTR) throw Error("lost the trainer " + trainer.string() + ": " + std::strerror(errno));
  if (!standard)
    for (int k = 0; k < 2; ++k) {
      std::ifstream in(captured[k], std::ios::binary);
      (k ? io.err : io.out) << in.rdbuf();
      std::error_code ec;
      fs::remove(captured[k], ec);
    }
  if (WIFEXITED(status)) return WEXITSTATUS(status);
  throw Error("the trainer " + trainer.string() + " was stopped by signal " + std::to_string(WTERMSIG(status)));
}

}  // namespace

void add_train(CLI::App& app, const GlobalOptions& g, const Io& io, std::vector<Command>& commands) {
  auto o = std::make_shared<TrainCliOptions>();
  CLI::App* train = app.add_subcommand("train", "Train one model stage on the feature files of 'dataset build'");
  add_train_options(train, *o);
  commands.push_back({train, [o, &g, io] { return run_train(*o, g, io); }});
}

}  // namespace waymark::cli
