// waymark generate SCENE -o DIR: the hierarchy (generate_motions), the collision check of
// every sample and the outputs (BVH/glTF, sidecars, report.json, frames.csv, plan.svg);
// generate --manifest FILE [--shard I/N]: the same for a list of scenes.
#include <chrono>
#include <cstdlib>
#include <fstream>
#include <iomanip>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <sstream>

#include "collision/penetration.h"
#include "core/atomic_file.h"
#include "core/error.h"
#include "core/hash.h"
#include "motion/bvh.h"
#include "motion/character.h"
#include "motion/foot_contact.h"
#include "motion/fbx.h"
#include "motion/gltf.h"
#include "pipeline/cli/cli.h"
#include "pipeline/generate.h"
#include "pipeline/plan_output.h"
#include "pipeline/reports.h"
#include "scene/scene.h"

namespace waymark::cli {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

// Best of N: five points of obstacle-penetrating frames (%) weigh as much as 1 cm/frame of
// foot sliding (generated motions: 0–60 % and 1.5–3 cm/frame).
constexpr double kKeepSlidingWeight = 5.0;

struct GenerateCliOptions {
  std::string scene, out_dir, models, start_pose, bvh_units = "cm", fbx_units = "cm", format = "bvh", joint_map;
  std::string skeleton, skeleton_joint_map;  // --skeleton CHARACTER.bvh: the motion written on it
  int points = 2048;
  bool no_guidance = false, json = false, raw = false, milestones_only = false, reference_ddim = false;
  int keep = 0;  // best of N: write the K best samples (0: all, as drawn)
  GenerateOptions generate;     // the hierarchy's options, bound to the flags directly
  std::string manifest, shard;  // batch mode
};

// $WAYMARK_MODELS, ./models, the installed models beside the binary
// (PREFIX/share/waymark/models for PREFIX/bin/waymark), then the source tree's.
std::filesystem::path default_models_dir() {
  if (const char* env = std::getenv("WAYMARK_MODELS")) return env;
  if (fs::is_directory("models")) return "models";
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    const fs::path installed = exe.parent_path().parent_path() / "share/waymark/models";
    if (fs::is_directory(installed, ec)) return installed;
  }
  return fs::path(WAYMARK_DEFAULT_MODELS);
}

// --format: "bvh", "gltf", "fbx", "both" (bvh and gltf), "all", or a comma list ("bvh,fbx").
std::set<std::string> motion_formats(const std::string& spec) {
  std::set<std::string> out;
  std::stringstream ss(spec);
  std::string item;
  while (std::getline(ss, item, ',')) {
    if (item == "both") out.insert({"bvh", "gltf"});
    else if (item == "all") out.insert({"bvh", "gltf", "fbx"});
    else if (item == "bvh" || item == "gltf" || item == "fbx") out.insert(item);
    else throw Error("unknown motion format \"" + item + "\" (bvh, gltf, fbx, both, all or a list: bvh,fbx)");
  }
  if (out.empty()) throw Error("no motion format given");
  return out;
}

GlobalPose start_pose_from(const std::string& spec, const std::string& joint_map) {
  std::string file = spec;
  int frame = 0;
  const auto colon = spec.rfind(':');
  if (colon != std::string::npos && colon + 1 < spec.size() &&
      spec.find_first_not_of("0123456789", colon + 1) == std::string::npos) {
    file = spec.substr(0, colon);
    frame = std::stoi(spec.substr(colon + 1));
  }
  const MotionClip clip = read_bvh(file, bvh_import_options("auto", joint_map)).clip;
  if (frame < 0 || static_cast<std::size_t>(frame) >= clip.frames.size())
    throw Error(file + ": --start-pose frame " + std::to_string(frame) + " is outside the motion (0.." +
                std::to_string(static_cast<long>(clip.frames.size()) - 1) + ")");
  return forward_kinematics(clip.skeleton, clip.frames[static_cast<std::size_t>(frame)]);
}

int run_generate(const GenerateCliOptions& o, const GlobalOptions& g, std::ostream& out, std::ostream& err) {
  TimingContext timing;
  const auto t0 = std::chrono::steady_clock::now();
  const fs::path models_dir = o.models.empty() ? default_models_dir() : fs::path(o.models);
  const auto printer = progress_printer(g, err);
  auto progress = [&](const std::string& line) {
    if (printer) printer(line);
  };
  // Everything that can fail on input is checked before any work: models, scene, start pose.
  ensure_output_dir(o.out_dir);
  ModelSet models;
  {
    ScopedTimer t(&timing, "load_models");
    models = ModelSet::load(models_dir);
  }
  SceneLoadOptions lo;
  lo.threads = g.threads;
  Scene scene = load_scene(o.scene, lo, &timing);
  GenerateOptions go = o.generate;
  go.guided = !o.no_guidance;
  go.path_guidance = !o.milestones_only;
  go.foot_lock = !o.raw;
  go.eps_from_prediction = !o.reference_ddim;
  go.threads = g.threads;
  go.plan.threads = g.threads;
  go.progress = progress;
  if (!o.start_pose.empty()) go.start_pose = start_pose_from(o.start_pose, o.joint_map);
  std::optional<Character> character;
  if (!o.skeleton.empty()) character = read_character(o.skeleton, bvh_import_options("auto", o.skeleton_joint_map));
  GenerateResult res = generate_motions(scene, models, go, &timing);

  // On the user's character: every report below is of the motion as written on it (its
  // 22 joints read back from the written BVH through the character's mapping).
  std::vector<TreeMotion> on_character;
  std::vector<std::string> character_bvh;
  if (character) {
    ScopedTimer t(&timing, "retarget");
    progress("generate: retargeting " + std::to_string(res.samples.size()) + " samples onto " + o.skeleton);
    const BvhImportOptions read_back = bvh_import_options("auto", o.skeleton_joint_map);
    // The 22 joints of a motion as written on the character (its BVH text read back).
    auto view_of = [&](const std::string& bvh) {
      return bvh_to_clip(parse_bvh_text(bvh, o.skeleton), o.skeleton, read_back).clip;
    };
    for (GeneratedSample& smp : res.samples) {
      TreeMotion tm = retarget(smp.clip, *character, scene.file.floor);
      if (go.foot_lock) {
        // Other legs take other strides: the feet are planted again on the character (its
        // 22 joints, then back onto it; their rest is the character's, so nothing is turned).
        MotionClip view = view_of(write_character_bvh(tm, *character));
        for (const GeneratedTask& task : smp.tasks)
          if (task.seated_feet) place_seated_feet(view, smp.actions, scene.file.floor, seated_feet_range(task));
        lock_foot_contacts(view, smp.contacts, scene.file.floor, go.foot);
        tm = retarget(view, *character, scene.file.floor);
      }
      character_bvh.push_back(write_character_bvh(tm, *character));
      on_character.push_back(std::move(tm));
      smp.clip = view_of(character_bvh.back());
    }
  }

  progress("generate: collision check of " + std::to_string(res.samples.size()) + " samples");
  SceneIndex index;
  {
    ScopedTimer t(&timing, "scene_index");
    // The planning voxels (every plan of a scene shares one map) serve the index too.
    const OccupancyGrid* voxels = res.plans.empty() || !res.plans.front().map ? nullptr : &res.plans.front().map->occupancy;
    index = build_scene_index(scene, go.plan.voxel, g.threads, voxels);
  }
  const LengthUnit units = parse_length_unit(o.bvh_units), fbx_units = parse_length_unit(o.fbx_units);
  const std::set<std::string> formats = motion_formats(o.format);
  AtomicOutputSet files;
  std::ostringstream csv;
  csv << kFramesCsvHeader;
  json samples = json::array();
  std::vector<PenetrationReport> reps;
  BodyProxy body;
  SvgSamples svg;
  std::vector<SampleOutcome> outcomes;
  for (std::size_t si = 0; si < res.samples.size(); ++si) {
    const GeneratedSample& smp = res.samples[si];
    if (res.samples.size() > 1)
      progress("generate: collision check of sample " + std::to_string(si + 1) + "/" +
               std::to_string(res.samples.size()));
    // Every sample is written on the same skeleton: one body proxy serves them all.
    if (si == 0) {
      ScopedTimer t(&timing, "body_proxy");
      body = build_body_proxy(smp.clip.skeleton, BodyShape{}, o.points);
    }
    {
      ScopedTimer t(&timing, "collision");
      // Each frame's target is its task's object (the seat of that interaction only).
      PenetrationOptions po;
      po.threads = g.threads;
      po.frame_target = frame_targets(smp, res.plans[static_cast<std::size_t>(smp.plan)]);
      reps.push_back(check_penetration(index, smp.clip, body, smp.actions, po));
    }
    outcomes.push_back(sample_outcome(smp, res.plans[static_cast<std::size_t>(smp.plan)]));
  }
  // Best of N (--keep K): successful samples first, then by obstacle frames (%) plus five
  // times the foot sliding (cm/frame), then as drawn. Without --keep every sample is written
  // in the order drawn.
  std::vector<std::size_t> order(res.samples.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  auto score = [&](std::size_t i) {
    return reps[i].summary.pct_frames_obstacle + kKeepSlidingWeight * reps[i].summary.foot_sliding_cm;
  };
  const bool ranked = o.keep > 0 && static_cast<std::size_t>(o.keep) < res.samples.size();
  if (ranked) {
    std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
      if (outcomes[a].success != outcomes[b].success) return outcomes[a].success;
      return score(a) < score(b);
    });
    order.resize(static_cast<std::size_t>(o.keep));
  }
  std::vector<PenetrationReport> kept_reps;
  for (std::size_t k = 0; k < order.size(); ++k) {
    const std::size_t si = order[k];
    const GeneratedSample& smp = res.samples[si];
    const ScenePlan& plan = res.plans[static_cast<std::size_t>(smp.plan)];
    const std::vector<std::string> frame_task = frame_task_names(smp, plan);
    append_frames_csv(csv, static_cast<int>(k), reps[si], index, smp.clip.fps, &frame_task);
    json sj = generated_sample_json(k, smp, reps[si], outcomes[si], scene, plan);
    if (ranked) {
      sj["drawn"] = si;  // its index in the batch of --samples (the seed's stream)
      sj["keep_score"] = round_to(score(si), 3);
    }
    samples.push_back(sj);
    std::vector<Eigen::Vector2d> traj, ms;
    for (const auto& r : smp.roots) traj.push_back(r.position);
    for (const auto& l : smp.legs)
      for (const auto& m : l.milestones) ms.push_back(m.position);
    svg.trajectories.push_back(traj);
    svg.milestones.push_back(ms);
    char name[32];
    std::snprintf(name, sizeof name, "sample_%03zu", k);
    const fs::path stem = fs::path(o.out_dir) / name;
    if (character) {
      // BVH in the character's own units and axes; glTF and FBX in Waymark's (they say so).
      if (formats.count("bvh")) files.add(stem.string() + ".bvh", character_bvh[si]);
      if (formats.count("gltf")) files.add(stem.string() + ".glb", write_glb(on_character[si], name));
      if (formats.count("fbx")) files.add(stem.string() + ".fbx", write_fbx(on_character[si], name, fbx_units));
    } else {
      if (formats.count("bvh")) files.add(stem.string() + ".bvh", write_bvh(smp.clip, units));
      if (formats.count("gltf")) files.add(stem.string() + ".glb", write_glb(smp.clip, name));
      if (formats.count("fbx")) files.add(stem.string() + ".fbx", write_fbx(smp.clip, name, fbx_units));
    }
    files.add(fs::path(o.out_dir) / (std::string(name) + ".json"),
              motion_sidecar_json(scene, si, smp, plan, outcomes[si], go.seed).dump(1) + "\n");
    kept_reps.push_back(reps[si]);
  }
  reps = std::move(kept_reps);
  std::vector<const PenetrationReport*> rp;
  for (const auto& r : reps) rp.push_back(&r);
  json model_hashes = json::object();
  for (const auto& [stage, hash] : models.files) model_hashes[stage] = hash;
  json timings = timings_json(timing, 1);
  const double total = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  timings["total"] = round_to(total * 1000, 1);
  json report = {{"waymark_report", 1},
                 {"command", "generate"},
                 {"inputs",
                  {{"scene", fs::path(o.scene).filename().string()},
                   // Relative to the output folder, for `waymark view`.
                   {"scene_path", fs::relative(fs::absolute(o.scene), fs::absolute(o.out_dir)).generic_string()},
                   {"scene_hash", fnv1a_hex(o.scene)},
                   {"models", model_hashes}}},
                 {"options", [&] {
                    json opts = generate_options_json(go, o.points, o.bvh_units, o.format, o.keep);
                    if (character) opts["skeleton"] = o.skeleton;
                    return opts;
                  }()},
                 {"objects", objects_json(index, rp)},
                 {"samples", samples},
                 {"timings_ms", timings}};
  files.add(fs::path(o.out_dir) / "report.json", report.dump(2) + "\n");
  files.add(fs::path(o.out_dir) / "frames.csv", csv.str());
  files.add(fs::path(o.out_dir) / "plan.svg", plan_to_svg(scene, res.plans[0], &svg));
  files.commit();
  end_progress_line(err, static_cast<bool>(printer));
  if (o.json) {
    out << json({{"out", o.out_dir}, {"samples", samples}, {"timings_ms", timings}}).dump() << "\n";
    return 0;
  }
  if (g.quiet) return 0;
  out << std::fixed << std::setprecision(2);
  out << "generated " << res.samples.size() << " sample" << (res.samples.size() == 1 ? "" : "s") << " for " << o.scene
      << " in " << total << " s -> " << o.out_dir;
  if (samples.size() < res.samples.size()) out << " (kept the best " << samples.size() << ")";
  out << "\n";
  for (const auto& sj : samples) {
    out << "  sample " << sj["sample"].get<int>() << ": " << sj["frames"].get<std::size_t>() << " frames, "
        << (sj["success"].get<bool>() ? "success" : "not successful");
    if (!sj["pe_cm"].is_null())
      out << ", PE " << sj["pe_cm"].get<double>() << " cm, RE " << sj["re_deg"].get<double>() << " deg";
    out << ", obstacle frames " << sj["pct_frames_obstacle"].get<double>() << " %, in the target > 3 cm "
        << sj["pct_frames_target_beyond_contact"].get<double>() << " %, foot sliding "
        << sj["foot_sliding_cm"].get<double>() << " cm/frame\n";
  }
  out << "  time:";
  for (const auto& [name, secs] : timing.stages())
    out << " " << name << " " << std::setprecision(0) << secs * 1000 << " ms";
  out << "\n";
  return 0;
}

struct ManifestEntry {
  std::size_t index = 0;  // among the manifest's scenes, from 0
  int line = 0;
  fs::path scene;
  std::string name;  // output folder under -o
};

// One scene per line ("SCENE [NAME]"); blank lines and lines starting with # are skipped;
// relative paths are relative to the manifest's folder. NAME defaults to the scene's index
// (4 digits) and its folder's name, e.g. 0003-armchair.
std::vector<ManifestEntry> read_manifest(const fs::path& path) {
  std::ifstream in(path);
  if (!in) throw Error(path.string() + ": cannot read the manifest");
  std::vector<ManifestEntry> out;
  std::set<std::string> names;
  std::string line;
  for (int n = 1; std::getline(in, line); ++n) {
    std::istringstream ss(line);
    std::string scene, name, extra;
    if (!(ss >> scene) || scene[0] == '#') continue;
    ss >> name;
    if (ss >> extra) throw Error(path.string() + ":" + std::to_string(n) + ": expected 'SCENE [NAME]', got more");
    ManifestEntry e;
    e.index = out.size();
    e.line = n;
    e.scene = fs::path(scene).is_absolute() ? fs::path(scene) : path.parent_path() / scene;
    if (name.empty()) {
      char buf[16];
      std::snprintf(buf, sizeof buf, "%04zu-", e.index);
      std::string base = fs::absolute(e.scene).parent_path().filename().string();
      if (base.empty()) base = e.scene.stem().string();
      name = buf + base;
    }
    if (name.find('/') != std::string::npos || name == "." || name == "..")
      throw Error(path.string() + ":" + std::to_string(n) + ": NAME '" + name + "' must be a plain folder name");
    if (!names.insert(name).second)
      throw Error(path.string() + ":" + std::to_string(n) + ": output name '" + name + "' is used twice");
    e.name = name;
    out.push_back(e);
  }
  if (out.empty()) throw Error(path.string() + ": the manifest lists no scenes");
  return out;
}

// "I/N" with 0 <= I < N.
std::pair<std::size_t, std::size_t> parse_shard(const std::string& s) {
  const auto slash = s.find('/');
  std::size_t i = 0, n = 0;
  try {
    if (slash == std::string::npos) throw std::invalid_argument("");
    std::size_t used = 0;
    i = std::stoul(s.substr(0, slash), &used);
    if (used != slash) throw std::invalid_argument("");
    n = std::stoul(s.substr(slash + 1), &used);
    if (used != s.size() - slash - 1) throw std::invalid_argument("");
  } catch (const std::logic_error&) {
    throw Error("--shard '" + s + "': expected I/N, e.g. 0/4 (the first of four shards)");
  }
  if (n == 0 || i >= n) throw Error("--shard '" + s + "': needs 0 <= I < N");
  return {i, n};
}

// Runs `generate` for this shard's scenes of the manifest, each into OUT/NAME. A scene that
// fails is reported and the others still run; the exit status is that of the first failure.
// OUT/shard-I-of-N.json lists every scene of the shard with its status.
int run_generate_batch(const GenerateCliOptions& o, const GlobalOptions& g, std::ostream& out, std::ostream& err) {
  if (!o.scene.empty()) throw Error("generate: give either SCENE or --manifest, not both");
  const std::vector<ManifestEntry> all = read_manifest(o.manifest);
  const auto [shard, shards] = o.shard.empty() ? std::make_pair(std::size_t{0}, std::size_t{1}) : parse_shard(o.shard);
  std::vector<ManifestEntry> mine;
  for (const auto& e : all)
    if (e.index % shards == shard) mine.push_back(e);
  ensure_output_dir(o.out_dir);
  const auto progress = progress_printer(g, err);
  json listing = json::array();
  int status = 0;
  std::size_t failed = 0;
  for (std::size_t k = 0; k < mine.size(); ++k) {
    const ManifestEntry& e = mine[k];
    if (progress) {
      progress("batch: scene " + std::to_string(k + 1) + "/" + std::to_string(mine.size()) + " " + e.scene.string());
      if (stderr_is_terminal()) err << "\n";
    }
    GenerateCliOptions one = o;
    one.manifest.clear();
    one.scene = e.scene.string();
    one.out_dir = (fs::path(o.out_dir) / e.name).string();
    json item = {{"index", e.index}, {"scene", e.scene.string()}, {"out", one.out_dir}};
    try {
      run_generate(one, g, out, err);
      item["status"] = "ok";
    } catch (const Error& ex) {
      const std::string what = o.manifest + ":" + std::to_string(e.line) + ": " + ex.what();
      err << "waymark: error: " << what << "\n";
      item["status"] = "failed";
      item["error"] = what;
      std::error_code ec;
      fs::remove(one.out_dir, ec);  // only if empty: nothing of a failed scene is left
      item["exit_code"] = static_cast<int>(ex.kind());
      if (status == 0) status = static_cast<int>(ex.kind());
      ++failed;
    }
    listing.push_back(item);
  }
  char name[64];
  std::snprintf(name, sizeof name, "shard-%zu-of-%zu.json", shard, shards);
  write_file_atomically(
      fs::path(o.out_dir) / name,
      json({{"manifest", o.manifest}, {"shard", shard}, {"shards", shards}, {"scenes", listing}}).dump(2) + "\n");
  if (!g.quiet && !o.json)
    out << "batch: " << mine.size() - failed << " of " << mine.size() << " scenes of shard " << shard << "/" << shards
        << " done (" << all.size() << " in the manifest) -> " << o.out_dir << "/" << name << "\n";
  return status;
}

}  // namespace

void add_generate(CLI::App& app, const GlobalOptions& g, const Io& io, std::vector<Command>& commands) {
  auto o = std::make_shared<GenerateCliOptions>();
  GenerateOptions& go = o->generate;
  CLI::App* gen = app.add_subcommand("generate", "Generate motions for a scene with the trained models");
  gen->add_option("SCENE", o->scene, "Scene file (JSON) with a target object or a list of tasks");
  gen->add_option("--manifest", o->manifest, "Batch mode: a file of scenes, one per line ('SCENE [NAME]')");
  gen->add_option("--shard", o->shard, "Batch mode: run only shard I of N of the manifest (I/N, I from 0)");
  gen->add_option("-o,--out", o->out_dir, "Output folder (BVH, JSON, report.json, frames.csv, plan.svg)")->required();
  gen->add_option("--models", o->models, "Model folder (default: $WAYMARK_MODELS, ./models, or the shipped models)");
  gen->add_option("--samples", go.samples, "Motions to draw (one batch)")
      ->capture_default_str()
      ->check(CLI::Range(1, 256));
  gen->add_option("--steps", go.steps, "DDIM steps per diffusion stage")
      ->capture_default_str()
      ->check(CLI::Range(1, 1000));
  gen->add_option("--infill-steps", go.infill_steps, "DDIM steps of the motion-infilling stage (0: --steps)")
      ->capture_default_str()
      ->check(CLI::Range(0, 1000));
  gen->add_option("--eta", go.eta, "DDIM eta of the path stages, milestone points and trajectory (0 deterministic, 1 DDPM-like)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 1.0));
  gen->add_option("--pose-eta", go.pose_eta, "DDIM eta of the pose stages, milestone poses and infilling")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 1.0));
  gen->add_flag("--reference-ddim", o->reference_ddim,
                "DDIM's noise estimate from the guided / inpainted x0, as the paper's code (default: from the network's own x0, so guidance moves the next step in full)");
  gen->add_option("--guidance", go.guidance, "A* guidance weight s of eq. 3 (1 = off)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 1.0));
  gen->add_option("--t-stop", go.t_stop, "Guidance applies while t >= t_stop")
      ->capture_default_str()
      ->check(CLI::Range(0, 999));
  gen->add_flag("--no-guidance", o->no_guidance,
                "No A* injection; K from the length head (roots still leave obstacles: see --milestones-only)");
  gen->add_flag("--milestones-only", o->milestones_only,
                "A* guidance on the milestones only, as in the paper (no path guidance of the trajectory, no push "
                "out of obstacles)");
  gen->add_option("--path-jitter", go.path_jitter,
                  "Metres (standard deviation) by which the guide path of every sample after the first wanders "
                  "sideways from the A* path, inside free space (0 = every sample follows the A* path, as in the paper)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 2.0));
  gen->add_flag("--raw", o->raw, "Write the network's motion as is (no foot-contact cleanup, no pelvis placed on the anchor, no seated feet)");
  gen->add_option("--fit-rotations", go.fit_rotations,
                  "Fit the written joints' rotations to the network's joint positions, which the predicted "
                  "rotations alone do not reproduce: none (default), legs (pelvis, hips, knees, ankles) or all")
      ->transform(CLI::CheckedTransformer(std::map<std::string, RotationFit>{{"none", RotationFit::None},
                                                                             {"legs", RotationFit::Legs},
                                                                             {"all", RotationFit::All}},
                                          CLI::ignore_case))
      ->default_str("none");
  gen->add_option("--toe-roll", go.foot.max_toe_roll_deg,
                  "Contact cleanup: a planted foot rolls about its toe with the generated foot's pitch, by at most "
                  "this many degrees (0: flat)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 90.0));
  gen->add_option("--heel-roll", go.foot.max_heel_roll_deg,
                  "Contact cleanup: a planted foot rolls about its heel with the generated foot's pitch, by at most "
                  "this many degrees (0: flat)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 90.0));
  gen->add_option("--seated-feet", go.seated_feet,
                  "Seated feet on the floor in front of the seat: auto (only where the generated legs hit an "
                  "obstacle and the placement hits less; a foot tucked back where that hits less still), always, "
                  "never")
      ->transform(CLI::CheckedTransformer(
          std::map<std::string, GenerateOptions::SeatedFeet>{{"auto", GenerateOptions::SeatedFeet::Auto},
                                                             {"always", GenerateOptions::SeatedFeet::Always},
                                                             {"never", GenerateOptions::SeatedFeet::Never}},
          CLI::ignore_case))
      ->default_str("auto");
  gen->add_option("--ankle-labels", go.ankle_labels,
                  "The ankle contact labels motion infilling reads: stride (default: from the stride of a first "
                  "infilling pass; infilling runs twice) or trajectory (the trajectory stage's, nearly always on)")
      ->transform(CLI::CheckedTransformer(
          std::map<std::string, GenerateOptions::AnkleLabels>{{"trajectory", GenerateOptions::AnkleLabels::Trajectory},
                                                              {"stride", GenerateOptions::AnkleLabels::Stride}},
          CLI::ignore_case))
      ->default_str("stride");
  gen->add_option("--stride-pass-steps", go.stride_pass_steps,
                  "DDIM steps of the first infilling pass, which the stride's ankle labels are read from (at most "
                  "the infilling steps; 0: as many)")
      ->capture_default_str()
      ->check(CLI::Range(0, 1000));
  gen->add_option("--keep", o->keep,
                  "Best of N: write the K best of the --samples drawn (successful first, then obstacle frames + "
                  "5 x foot sliding)")
      ->check(CLI::Range(1, 256));
  gen->add_option("--temperature", go.temperature, "Goal-pose code sampling temperature (0 = most likely)")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  gen->add_option("--seed", go.seed, "Random seed (same seed and inputs give identical outputs)")
      ->capture_default_str();
  gen->add_option("--start-pose", o->start_pose, "Start pose from a BVH frame: FILE[:FRAME] (default: standing)");
  add_joint_map_option(gen, o->joint_map, "the --start-pose BVH");
  gen->add_option("--skeleton", o->skeleton,
                  "Write the motion on this character (a BVH: its joint names, hierarchy, rest offsets and units; "
                  "extra joints held at rest; the pelvis height scaled by its legs); reports are of that motion");
  gen->add_option("--skeleton-joint-map", o->skeleton_joint_map,
                  "JSON object naming the --skeleton file's joint for any of the 22 (as --joint-map)");
  gen->add_option("--bvh-units", o->bvh_units, "Length unit of the written BVH: m or cm")
      ->capture_default_str()
      ->check(CLI::IsMember({"m", "cm"}));
  gen->add_option("--format", o->format,
                  "Motion files: bvh, gltf (binary .glb, metres), fbx (binary FBX 7.4), both (bvh and gltf), all, "
                  "or a list (bvh,fbx)")
      ->capture_default_str()
      ->check([](const std::string& v) {
        try {
          motion_formats(v);
        } catch (const Error& e) {
          return std::string(e.what());
        }
        return std::string();
      });
  gen->add_option("--fbx-units", o->fbx_units, "Length unit of the written FBX: m or cm")
      ->capture_default_str()
      ->check(CLI::IsMember({"m", "cm"}));
  gen->add_option("--points", o->points, "Body surface points for the collision check")
      ->capture_default_str()
      ->check(CLI::Range(1, 1000000));
  gen->add_option("--voxel", go.plan.voxel, "Voxel / map cell size in metres")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  gen->add_option("--radius", go.plan.body_radius, "Body radius for the path planner in metres")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  gen->add_option("--spacing", go.plan.milestones.spacing, "Guide milestone spacing along the planned path in metres")
      ->capture_default_str()
      ->check(CLI::Range(0.3, 5.0));
  gen->add_flag("--json", o->json, "Print the per-sample summary as JSON");
  commands.push_back({gen, [o, &g, io] {
                        if (!o->manifest.empty()) return run_generate_batch(*o, g, io.out, io.err);
                        if (!o->shard.empty()) throw Error("generate: --shard needs --manifest");
                        if (o->scene.empty()) throw Error("generate: give a SCENE file (or --manifest FILE)");
                        return run_generate(*o, g, io.out, io.err);
                      }});
}

}  // namespace waymark::cli
