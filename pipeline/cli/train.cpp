// waymark train --stage S --data FEATURES -o MODEL: one model stage (needs the LibTorch build).
#include <nlohmann/json.hpp>
#include <sstream>

#include "pipeline/cli/cli.h"
#include "pipeline/plan_output.h"
#include "training/train_command.h"

namespace waymark::cli {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

int run_train(TrainCommand c, bool as_json, const GlobalOptions& g, int argc, char** argv, std::ostream& out,
              std::ostream& err) {
  c.threads = g.threads;
  for (int i = 0; i < argc; ++i) c.command_line += (i ? " " : "") + std::string(i == 0 ? "waymark" : argv[i]);
  const auto progress = progress_printer(g, err);
  const bool tty = stderr_is_terminal();
  const TrainSummary s = run_train_command(c, [&](const std::string& l) {
    if (!progress) return;
    // Step lines update one line on a terminal; other lines stay.
    progress(l);
    if (tty && l.find(": step ") == std::string::npos) err << "\n";
  });
  if (progress && tty) err << "\r\033[K" << std::flush;
  if (as_json)
    out << json({{"model", s.model.string()},
                 {"card", s.card.string()},
                 {"stage", c.stage},
                 {"steps", s.steps},
                 {"resumed_at", s.first_step},
                 {"final_loss", round_to(s.final_loss, 6)},
                 {"validation_loss", s.validation_loss >= 0 ? json(round_to(s.validation_loss, 6)) : json()},
                 {"seconds", round_to(s.seconds, 1)}})
               .dump()
        << "\n";
  return 0;
}

}  // namespace

void add_train(CLI::App& app, const GlobalOptions& g, const Io& io, std::vector<Command>& commands) {
  auto tc = std::make_shared<TrainCommand>();
  auto holdout = std::make_shared<std::string>();
  auto as_json = std::make_shared<bool>(false);
  CLI::App* train = app.add_subcommand("train", "Train one model stage on the feature files of 'dataset build'");
  train
      ->add_option("--stage", tc->stage,
                   "goal_pose_vq, goal_pose_gpt, milestone_points, trajectory, milestone_poses, infilling")
      ->required()
      ->check(CLI::IsMember(
          {"goal_pose_vq", "goal_pose_gpt", "milestone_points", "trajectory", "milestone_poses", "infilling"}));
  train->add_option("--data", tc->data, "Feature folder written by 'waymark dataset build'")->required();
  train->add_option("-o,--out", tc->out, "Model file to write (a model card NAME.md is written beside it)")->required();
  train->add_option("--steps", tc->steps, "Optimizer steps (default 3000 for the VQ-VAE, else 2000)")
      ->check(CLI::PositiveNumber);
  train->add_option("--batch", tc->batch, "Batch size")->capture_default_str()->check(CLI::PositiveNumber);
  train->add_option("--d-model", tc->d_model, "Transformer width")->capture_default_str()->check(CLI::Range(8, 4096));
  train->add_option("--layers", tc->layers, "Transformer layers")->capture_default_str()->check(CLI::Range(1, 64));
  train->add_option("--heads", tc->heads, "Attention heads")->capture_default_str()->check(CLI::Range(1, 64));
  train->add_option("--ff", tc->ff, "Feed-forward width (default 4 x d-model)")->check(CLI::PositiveNumber);
  train->add_option("--lr", tc->lr, "Learning rate (default 1e-4 diffusion, 3e-4 VQ-VAE and GPT)")
      ->check(CLI::PositiveNumber);
  train
      ->add_option("--lr-final", tc->lr_final,
                   "Cosine learning-rate decay to lr x this at the last step (1 = constant)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 1.0));
  train->add_option("--warmup", tc->warmup, "Linear learning-rate warm-up steps")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  train->add_option("--seed", tc->seed, "Random seed")->capture_default_str();
  train
      ->add_option("--t-power", tc->t_power,
                   "Diffusion steps drawn as T * u^p: 1 uniform, > 1 more low-noise steps (see docs/design-notes.md)")
      ->capture_default_str()
      ->check(CLI::Range(0.1, 10.0));
  train
      ->add_option("--skip-sigma", tc->skip_sigma,
                   "Skip preconditioning of the denoiser with this data std (0 = off; 0.33 suits SAMP)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 10.0));
  train->add_option("--holdout", *holdout, "Comma-separated take names kept out of training (validation)");
  train->add_option("--vq", tc->vq, "The trained goal_pose_vq model (for --stage goal_pose_gpt)");
  train->add_option("--checkpoint", tc->checkpoint, "Checkpoint folder (default OUT.ckpt)");
  train
      ->add_option("--init", tc->init,
                   "Warm start from this model file (same stage, size and feature normalization), e.g. the shipped one")
      ->check(CLI::ExistingFile);
  train->add_flag("--resume", tc->resume, "Continue from the checkpoint folder");
  train->add_flag("--f32", tc->f32, "Store the weights as F32 (default F16)");
  train->add_flag("--json", *as_json, "Print a summary of the run as JSON (progress stays on stderr)");
  commands.push_back({train, [tc, holdout, as_json, &g, io] {
                        TrainCommand c = *tc;
                        std::stringstream ss(*holdout);
                        for (std::string h; std::getline(ss, h, ',');)
                          if (!h.empty()) c.holdout.push_back(h);
                        return run_train(c, *as_json, g, io.argc, io.argv, io.out, io.err);
                      }});
}

}  // namespace waymark::cli
