// waymark dataset build DATA_DIR -o FEATURES: the training arrays of every stage;
// waymark dataset scene TAKE.bvh -o SCENE.json: the scene of a mocap take;
// waymark dataset pack FEATURES -o PACKED: a compact copy of the features for another machine.
#include <chrono>
#include <iomanip>
#include <nlohmann/json.hpp>

#include "core/atomic_file.h"
#include "core/error.h"
#include "motion/dataset.h"
#include "pipeline/cli/cli.h"
#include "pipeline/dataset_builder.h"
#include "pipeline/plan_output.h"

namespace waymark::cli {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

struct DatasetCliOptions {
  std::string data_dir, out_dir, bvh_units = "auto", joint_map;
  bool json = false, mirror = false;
  double root_smoothing = 0;
  int bent_copies = 0;
  double bend = 0.08, bend_yaw = 8.0;
};

// `dataset scene`: the situation of a mocap take as a scene file — its object (the target,
// placed as in the take, the take's interaction goal as the anchor), the start at the first
// valid frame's root and the end at the last one's. Paths are written relative to the scene.
struct DatasetSceneOptions {
  std::string take, out, bvh_units = "auto", joint_map;
  bool json = false;
};

int run_dataset_scene(const DatasetSceneOptions& o, const GlobalOptions& g, std::ostream& out) {
  const Take take = read_take(o.take, bvh_import_options(o.bvh_units, o.joint_map));
  if (!take.object || take.object->mesh.empty())
    throw Error(take.sidecar.string() + ": the take has no object mesh to build a scene from");
  const auto [first, last] = take.valid.empty() ? std::make_pair(0, static_cast<int>(take.clip.frames.size()))
                                                : std::make_pair(take.valid.front().first, take.valid.back().second);
  const std::vector<GlobalPose> poses = forward_kinematics(take.clip);
  const Root r0 = root_of(poses[static_cast<std::size_t>(first)]);
  const Root r1 = root_of(poses[static_cast<std::size_t>(last - 1)]);
  bool lie = false;
  for (const auto& a : take.actions) lie = lie || a[kLie] > 0.5;
  const TakeObject& ob = *take.object;
  const fs::path scene_dir = fs::absolute(fs::path(o.out)).parent_path();
  json obj = {{"name", ob.name.empty() ? std::string("object") : ob.name},
              {"mesh", fs::relative(fs::absolute(ob.mesh), scene_dir).generic_string()},
              {"position", {ob.position.x(), ob.position.y(), ob.position.z()}},
              {"rotation_wxyz", {ob.rotation.w(), ob.rotation.x(), ob.rotation.y(), ob.rotation.z()}},
              {"scale", {ob.scale.x(), ob.scale.y(), ob.scale.z()}},
              {"target", true},
              {"action", lie ? "lie" : "sit"}};
  if (take.goal)
    obj["anchor"] = {{"position", {take.goal->position.x(), take.goal->position.y(), take.goal->position.z()}},
                     {"facing_deg", take.goal->facing_deg}};
  json scene = {{"waymark_scene", 1},
                {"objects", json::array({obj})},
                {"start",
                 {{"position", {round_to(r0.position.x(), 4), round_to(r0.position.y(), 4)}},
                  {"facing_deg", round_to(r0.facing_deg(), 2)}}}};
  // Takes that end seated or lying have no end point: the motion ends in the interaction.
  const auto& a_last = take.actions.empty() ? ActionWeights{} : take.actions[static_cast<std::size_t>(last - 1)];
  const bool ends_interacting = a_last[kSit] + a_last[kLie] > 0.5;
  if (!ends_interacting) scene["end"] = {{"position", {round_to(r1.position.x(), 4), round_to(r1.position.y(), 4)}}};
  ensure_output_dir(scene_dir);
  write_file_atomically(o.out, scene.dump(2) + "\n");
  if (o.json)
    out << json({{"scene", o.out},
                 {"take", take.name},
                 {"object", obj["name"]},
                 {"action", lie ? "lie" : "sit"},
                 {"has_end", !ends_interacting}})
               .dump()
        << "\n";
  else if (!g.quiet)
    out << "wrote " << o.out << " (" << take.name << ": " << obj["name"].get<std::string>() << ", "
        << (lie ? "lie" : "sit") << (ends_interacting ? ", ends in the interaction: no end point" : "") << ")\n";
  return 0;
}

int run_dataset_build(const DatasetCliOptions& o, const GlobalOptions& g, std::ostream& out, std::ostream& err) {
  DatasetBuildOptions opt;
  opt.threads = g.threads;
  opt.progress = progress_printer(g, err);
  opt.bvh_units = o.bvh_units;
  opt.joint_map = o.joint_map;
  opt.mirror = o.mirror;
  opt.root_smoothing = o.root_smoothing;
  opt.bent_copies = o.bent_copies;
  opt.bend = o.bend;
  opt.bend_yaw = o.bend_yaw;
  const auto t0 = std::chrono::steady_clock::now();
  DatasetBuildSummary s = build_dataset(o.data_dir, o.out_dir, opt);
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (opt.progress && stderr_is_terminal()) err << "\n";
  if (o.json) {
    json j = {{"takes", s.takes},
              {"frames", s.frames},
              {"data_hash", s.data_hash},
              {"mirrored", o.mirror},
              {"root_smoothing", o.root_smoothing},
              {"bent_copies", o.bent_copies},
              {"files", s.files},
              {"seconds", round_to(secs, 2)}};
    for (const auto& [k, v] : s.samples) j["samples"][k] = v;
    j["skipped"] = json::array();
    for (const auto& [k, v] : s.skipped) j["skipped"].push_back({{"take", k}, {"reason", v}});
    out << j.dump() << "\n";
    return 0;
  }
  if (g.quiet) return 0;
  const std::string bent =
      o.bent_copies > 0 ? std::to_string(o.bent_copies) + " bent copies of each of " +
                              std::to_string(s.takes / static_cast<std::size_t>(1 + o.bent_copies))
                        : std::string();
  out << "built " << o.out_dir << " from " << s.takes << " takes"
      << (o.mirror ? " (half of them mirror images" + (bent.empty() ? "" : "; " + bent) + ")"
                   : bent.empty() ? "" : " (" + bent + ")")
      << " (" << s.frames << " frames) in " << std::fixed
      << std::setprecision(1) << secs << " s, data hash " << s.data_hash << "\n";
  for (const auto& [k, v] : s.samples) out << "  " << std::left << std::setw(18) << k << v << " samples\n";
  for (const auto& [k, v] : s.skipped) out << "  skipped " << k << ": " << v << "\n";
  return 0;
}

// `dataset pack`: the compact copy of the features (pipeline/dataset_builder.h).
struct DatasetPackOptions {
  std::string features, out;
  bool json = false;
};

int run_dataset_pack(const DatasetPackOptions& o, const GlobalOptions& g, std::ostream& out) {
  const DatasetPackSummary s = pack_dataset(o.features, o.out);
  if (o.json) {
    out << json({{"out", o.out}, {"files", s.files}, {"bytes_in", s.bytes_in}, {"bytes_out", s.bytes_out}}).dump()
        << "\n";
  } else if (!g.quiet) {
    out << "packed " << o.features << " into " << o.out << ": " << s.bytes_in / 1000000 << " MB -> "
        << s.bytes_out / 1000000 << " MB (compress it further with: tar -C " << o.out << " -cJf PACK.tar.xz .)\n";
  }
  return 0;
}

}  // namespace

void add_dataset(CLI::App& app, const GlobalOptions& g, const Io& io, std::vector<Command>& commands) {
  auto dso = std::make_shared<DatasetCliOptions>();
  auto dsc = std::make_shared<DatasetSceneOptions>();
  CLI::App* dataset = app.add_subcommand("dataset", "Motion datasets");
  dataset->require_subcommand(1);
  CLI::App* dbuild = dataset->add_subcommand("build", "Write the training arrays of every model stage");
  dbuild->add_option("DATA_DIR", dso->data_dir, "Dataset folder (BVH + JSON takes, as formats.md)")->required();
  dbuild->add_option("-o,--out", dso->out_dir, "Output folder for the feature files")->required();
  dbuild->add_flag("--mirror", dso->mirror,
                   "Mirror augmentation: also every take reflected left to right (NAME~mirrored, held out with NAME)");
  dbuild->add_option("--root-smoothing", dso->root_smoothing,
                     "Roots smoothed by a Gaussian of SIGMA frames: the steps' sway then lies in the poses (default 0: "
                     "the pelvis as it is)")
      ->check(CLI::Range(0.0, 30.0));
  dbuild->add_option("--bent-copies", dso->bent_copies,
                     "Bend augmentation: also N copies of every take with its roots moved off their path by a smooth "
                     "random offset, the body where it was (NAME~bent1 ..., held out with NAME; for the motion-infilling "
                     "model)")
      ->check(CLI::Range(0, 8));
  dbuild->add_option("--bend", dso->bend, "The bent copies' offset, metres rms (sideways and along)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 0.5));
  dbuild->add_option("--bend-yaw", dso->bend_yaw, "The bent copies' facing turned, degrees rms")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 45.0));
  dbuild->add_flag("--json", dso->json, "Machine-readable summary");
  CLI::App* dscene = dataset->add_subcommand("scene", "Write the scene of a take (its object, start and end)");
  dscene->add_option("TAKE", dsc->take, "The take's BVH (its .json sidecar beside it)")->required();
  dscene->add_option("-o,--out", dsc->out, "Scene file to write")->required();
  dscene->add_flag("--json", dsc->json, "Print what was written as JSON");
  auto dpk = std::make_shared<DatasetPackOptions>();
  CLI::App* dpack = dataset->add_subcommand(
      "pack", "Write a compact copy of the feature files for another machine (the trainer reads it as is)");
  dpack->add_option("FEATURES_DIR", dpk->features, "Feature folder written by 'dataset build'")->required();
  dpack->add_option("-o,--out", dpk->out, "Output folder for the packed copy")->required();
  dpack->add_flag("--json", dpk->json, "Machine-readable summary");
  add_bvh_units_option(dscene, dsc->bvh_units, "the BVH");
  add_joint_map_option(dscene, dsc->joint_map, "the BVH");
  add_bvh_units_option(dbuild, dso->bvh_units, "the BVH files");
  add_joint_map_option(dbuild, dso->joint_map, "the BVH files");
  commands.push_back({dbuild, [dso, &g, io] { return run_dataset_build(*dso, g, io.out, io.err); }});
  commands.push_back({dscene, [dsc, &g, io] { return run_dataset_scene(*dsc, g, io.out); }});
  commands.push_back({dpack, [dpk, &g, io] { return run_dataset_pack(*dpk, g, io.out); }});
}

}  // namespace waymark::cli
