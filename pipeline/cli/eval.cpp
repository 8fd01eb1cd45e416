// waymark eval --reference DATA --generated DIR: motion metrics of a set against a reference.
#include <iomanip>
#include <sstream>
#include <nlohmann/json.hpp>

#include "core/error.h"
#include "pipeline/cli/cli.h"
#include "pipeline/evaluation.h"
#include "pipeline/plan_output.h"

namespace waymark::cli {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

struct EvalCliOptions {
  std::string reference, generated, bvh_units = "auto", joint_map;
  int fd_stride = 5;
  bool json = false;
};

json metrics_json(const MotionSetMetrics& m) {
  return {{"takes", m.takes},
          {"frames", m.frames},
          {"foot_sliding_cm", round_to(m.foot_sliding_cm, 4)},
          {"sliding_frames", m.sliding_frames},
          {"pe_cm", round_to(m.pe_cm, 3)},
          {"re_deg", round_to(m.re_deg, 3)},
          {"goal_takes", m.goal_takes},
          {"success_rate", round_to(m.success_rate, 4)},
          {"fd", round_to(m.fd, 4)},
          {"fd_mean", round_to(m.fd_mean, 4)},
          {"apd_motion", round_to(m.apd_motion, 4)},
          {"apd_trajectory_cm", round_to(m.apd_trajectory, 3)},
          {"apd_pose", round_to(m.apd_pose, 4)},
          {"apd_groups", m.apd_groups}};
}

int run_eval(const EvalCliOptions& o, const GlobalOptions& g, std::ostream& out, std::ostream& err) {
  EvalOptions opt;
  opt.fd_stride = o.fd_stride;
  opt.bvh_units = o.bvh_units;
  opt.joint_map = o.joint_map;
  opt.threads = g.threads;
  opt.progress = progress_printer(g, err);
  EvalReport r = evaluate(o.reference, o.generated, opt);
  end_progress_line(err, static_cast<bool>(opt.progress));
  if (!g.quiet)
    for (const auto& [k, v] : r.skipped) err << "waymark: warning: skipped " << k << ": " << v << "\n";
  if (o.json) {
    json j = {{"reference", metrics_json(r.reference)},
              {"generated", metrics_json(r.generated)},
              {"fd_reference_halves", round_to(r.fd_reference_halves, 4)},
              {"fd_parts", [&] {
                 json parts = json::array();
                 for (const FdPart& p : r.fd_parts)
                   parts.push_back({{"part", p.name},
                                    {"dims", p.dims},
                                    {"generated", round_to(p.generated, 4)},
                                    {"generated_mean", round_to(p.generated_mean, 4)},
                                    {"reference_halves", round_to(p.reference_halves, 4)},
                                    {"generated_variance", round_to(p.generated_variance, 4)},
                                    {"reference_variance", round_to(p.reference_variance, 4)}});
                 return parts;
               }()},
              {"fd_phases", [&] {
                 json phases = json::array();
                 for (const FdPhase& p : r.fd_phases)
                   phases.push_back({{"phase", p.name},
                                     {"generated", round_to(p.generated, 4)},
                                     {"generated_rows", p.generated_rows},
                                     {"reference_halves", round_to(p.reference_halves, 4)},
                                     {"reference_rows", p.reference_rows}});
                 return phases;
               }()}};
    out << j.dump() << "\n";
    return 0;
  }
  auto row = [&](const char* name, double a, double b, int prec, const char* unit) {
    out << "  " << std::left << std::setw(22) << name << std::right << std::setw(12) << std::fixed
        << std::setprecision(prec) << a << std::setw(12) << b << "  " << unit << "\n";
  };
  out << "  " << std::left << std::setw(22) << "metric" << std::right << std::setw(12) << "reference" << std::setw(12)
      << "generated"
      << "\n";
  row("takes", static_cast<double>(r.reference.takes), static_cast<double>(r.generated.takes), 0, "");
  row("frames", static_cast<double>(r.reference.frames), static_cast<double>(r.generated.frames), 0, "");
  row("foot sliding", r.reference.foot_sliding_cm, r.generated.foot_sliding_cm, 3, "cm/frame (walking frames, by geometry)");
  row("PE", r.reference.pe_cm, r.generated.pe_cm, 2, "cm");
  row("RE", r.reference.re_deg, r.generated.re_deg, 2, "deg");
  row("success", 100 * r.reference.success_rate, 100 * r.generated.success_rate, 1, "%");
  row("FD", r.reference.fd, r.generated.fd, 3, "(vs reference)");
  row("  of it, means", r.reference.fd_mean, r.generated.fd_mean, 3, "(the rest: covariances)");
  // APD needs an input (object and start) sampled at least twice; "-" where a set has none.
  auto apd_row = [&](const char* name, double a, double b, int prec, const char* unit) {
    auto cell = [&](double v, std::size_t groups) {
      std::ostringstream c;
      if (groups > 0)
        c << std::fixed << std::setprecision(prec) << v;
      else
        c << "-";
      return c.str();
    };
    out << "  " << std::left << std::setw(22) << name << std::right << std::setw(12)
        << cell(a, r.reference.apd_groups) << std::setw(12) << cell(b, r.generated.apd_groups) << "  " << unit << "\n";
  };
  apd_row("APD motion", r.reference.apd_motion, r.generated.apd_motion, 3, "");
  apd_row("APD trajectory", r.reference.apd_trajectory, r.generated.apd_trajectory, 2, "cm");
  apd_row("APD pose", r.reference.apd_pose, r.generated.apd_pose, 3, "");
  row("APD inputs", static_cast<double>(r.reference.apd_groups), static_cast<double>(r.generated.apd_groups), 0, "(object and start sampled 2+ times)");
  out << "  FD between the even and odd takes of the reference: " << std::setprecision(3) << r.fd_reference_halves
      << "\n";
  if (!r.fd_parts.empty()) {
    out << "  FD by part of the features (each block alone; generated, of it the means' term, the even/odd floor; "
           "total variance generated / reference):\n";
    for (const FdPart& p : r.fd_parts)
      out << "    " << std::left << std::setw(12) << p.name << std::right << std::setw(6) << p.dims << " dims"
          << std::setw(10) << std::setprecision(2) << p.generated << std::setw(10) << p.generated_mean << std::setw(10)
          << p.reference_halves << std::setw(10) << std::setprecision(4) << p.generated_variance << " / "
          << p.reference_variance << "\n";
  }
  if (!r.fd_phases.empty()) {
    out << "  FD by phase (approach / interaction / leaving, split where sit + lie crosses half its peak; all features; "
           "generated, the even/odd floor of that phase, FD samples generated / reference):\n";
    for (const FdPhase& p : r.fd_phases)
      out << "    " << std::left << std::setw(12) << p.name << std::right << std::setw(10) << std::setprecision(2)
          << p.generated << std::setw(10) << p.reference_halves << std::setw(10) << p.generated_rows << " / "
          << p.reference_rows << "\n";
  }
  return 0;
}

}  // namespace

void add_eval(CLI::App& app, const GlobalOptions& g, const Io& io, std::vector<Command>& commands) {
  auto eo = std::make_shared<EvalCliOptions>();
  CLI::App* eval = app.add_subcommand("eval", "Motion metrics of a set of motions against a reference set");
  eval->add_option("--reference", eo->reference, "Reference dataset folder")->required();
  eval->add_option("--generated", eo->generated, "Folder of motions to evaluate (BVH + JSON)")->required();
  eval->add_option("--fd-stride", eo->fd_stride, "Frames between FD samples")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  eval->add_flag("--json", eo->json, "Machine-readable output");
  add_bvh_units_option(eval, eo->bvh_units, "the BVH files");
  add_joint_map_option(eval, eo->joint_map, "the BVH files");
  commands.push_back({eval, [eo, &g, io] { return run_eval(*eo, g, io.out, io.err); }});
}

}  // namespace waymark::cli
