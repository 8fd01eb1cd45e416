// End-to-end tests of the `waymark` executable: outputs, exit codes, messages, and that a
// failed run leaves nothing behind.
#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <cstdio>
#include <sstream>
#include <nlohmann/json.hpp>

#include "core/safetensors.h"
#include "motion/bvh.h"
#include "motion/representation.h"
#include "motion/skeleton.h"
#include "test_util.h"

namespace waymark {
namespace {
namespace fs = std::filesystem;

using test::CliRun;
CliRun run(const std::string& args) { return test::run_waymark(args); }

std::string example(const std::string& name) {
  return (test::source_dir() / "examples" / name / "scene.json").string();
}

TEST(Cli, PlanWritesPlanJsonAndSvg) {
  test::TempDir dir;
  CliRun r = run("plan " + example("cluttered_room") + " -o " + (dir / "out").string());
  ASSERT_EQ(r.rc, 0) << r.out;
  EXPECT_NE(r.out.find("leg approach"), std::string::npos) << r.out;
  nlohmann::json j = nlohmann::json::parse(test::read_text(dir / "out/plan.json"));
  EXPECT_EQ(j["target"]["name"], "sofa");
  ASSERT_EQ(j["legs"].size(), 2u);
  EXPECT_GE(j["legs"][0]["milestones"].size(), 3u);
  EXPECT_GT(j["grid"]["blocked_cells"].get<int>(), 100);
  std::string svg = test::read_text(dir / "out/plan.svg");
  EXPECT_EQ(svg.rfind("<svg", 0), 0u);
  for (const char* s : {"start", "target", "end", "approach path", "scale 1 m", "table", "polyline", "guide milestone"})
    EXPECT_NE(svg.find(s), std::string::npos) << s;
  EXPECT_TRUE(fs::is_directory(dir / "out"));
  for (const auto& e : fs::directory_iterator(dir / "out"))
    EXPECT_TRUE(e.path().filename() == "plan.json" || e.path().filename() == "plan.svg") << e.path();
}

// Object names come from users: the SVG escapes them (a raw "<" or "&" would break the file).
TEST(Cli, PlanSvgEscapesObjectNamesAndLabelsEveryObject) {
  test::TempDir dir;
  test::write_text(dir / "chair.obj", test::read_text(test::source_dir() / "examples/meshes/armchair.obj"));
  test::write_text(dir / "crate.obj", test::box_obj(-0.3, 0, -0.3, 0.3, 0.8, 0.3));
  test::write_text(dir / "s.json", R"({"waymark_scene": 1, "objects": [
      {"name": "seat <1> & \"co\"", "mesh": "chair.obj", "target": true},
      {"name": "crate", "mesh": "crate.obj", "position": [1.5, 0, 1.5]}], "start": {"position": [3, 3]}})");
  CliRun r = run("plan " + (dir / "s.json").string() + " -o " + (dir / "out").string());
  ASSERT_EQ(r.rc, 0) << r.out;
  const std::string svg = test::read_text(dir / "out/plan.svg");
  EXPECT_NE(svg.find(">seat &lt;1&gt; &amp; &quot;co&quot;</text>"), std::string::npos);
  EXPECT_EQ(svg.find("seat <1>"), std::string::npos);
  EXPECT_NE(svg.find(">crate</text>"), std::string::npos);
  EXPECT_NE(svg.find("top view"), std::string::npos);
}

// A small room gives the narrowest page (560 px): every legend entry must still fit inside
// it (the legend used to run off the right edge: "guide milestone (tic…" was cut).
TEST(Cli, PlanSvgLegendStaysInsideThePage) {
  test::TempDir dir;
  test::write_text(dir / "chair.obj", test::read_text(test::source_dir() / "examples/meshes/armchair.obj"));
  test::write_text(dir / "s.json", R"({"waymark_scene": 1, "objects": [
      {"name": "chair", "mesh": "chair.obj", "target": true}],
      "start": {"position": [1.5, 1.5]}, "end": {"position": [-1.5, 1.5]}})");
  CliRun r = run("plan " + (dir / "s.json").string() + " -o " + (dir / "out").string());
  ASSERT_EQ(r.rc, 0) << r.out;
  const std::string svg = test::read_text(dir / "out/plan.svg");
  const double width = std::stod(svg.substr(svg.find("width=\"") + 7));
  EXPECT_LE(width, 600.0);  // the narrow case this test is for
  const std::size_t legend = svg.rfind("<g font-size=\"12\">");
  ASSERT_NE(legend, std::string::npos);
  int entries = 0;
  for (std::size_t at = svg.find("<text x=\"", legend); at != std::string::npos; at = svg.find("<text x=\"", at + 1)) {
    const double x = std::stod(svg.substr(at + 9));
    const std::size_t open = svg.find('>', at) + 1, close = svg.find("</text>", open);
    const std::string label = svg.substr(open, close - open);
    if (svg.substr(at, close - at).find("text-anchor=\"end\"") != std::string::npos) {
      EXPECT_LE(x, width) << label;  // right-aligned: ends at x
    } else {
      // 12 px sans-serif: at most ~7 px per character (DejaVu Sans averages 6.5 on these labels).
      EXPECT_LE(x + 7.0 * static_cast<double>(label.size()), width) << label;
    }
    ++entries;
  }
  EXPECT_GE(entries, 10);  // blocked … end, and the scale bar
  EXPECT_NE(svg.find(">guide milestone (tick: facing)</text>"), std::string::npos);
  EXPECT_NE(svg.find(">end</text>"), std::string::npos);
}

TEST(Cli, SameInputsGiveByteIdenticalFilesOnAnyThreadCount) {
  test::TempDir dir;
  ASSERT_EQ(run("--threads 1 plan " + example("bed") + " -o " + (dir / "a").string()).rc, 0);
  ASSERT_EQ(run("--threads 2 plan " + example("bed") + " -o " + (dir / "b").string()).rc, 0);
  ASSERT_EQ(run("--threads 5 plan " + example("bed") + " -o " + (dir / "c").string()).rc, 0);
  for (const char* f : {"plan.json", "plan.svg"}) {
    EXPECT_EQ(test::read_text(dir / "a" / f), test::read_text(dir / "b" / f)) << f;
    EXPECT_EQ(test::read_text(dir / "a" / f), test::read_text(dir / "c" / f)) << f;
  }
}

TEST(Cli, InspectShowsObjectsChecksAndAnchors) {
  CliRun r = run("inspect " + example("cluttered_room"));
  ASSERT_EQ(r.rc, 0) << r.out;
  for (const char* s :
       {"8 objects", "sofa", "[target: sit]", "closed, oriented outward", "inside test", "anchors of \"sofa\""})
    EXPECT_NE(r.out.find(s), std::string::npos) << s << "\n" << r.out;
  CliRun j = run("inspect --json " + example("armchair"));
  ASSERT_EQ(j.rc, 0) << j.out;
  nlohmann::json doc = nlohmann::json::parse(j.out);
  EXPECT_EQ(doc["objects"][0]["checks"]["closed"], true);
  EXPECT_EQ(doc["objects"][0]["inside_test"], "embree_first_hit_3_rays");
  EXPECT_EQ(doc["anchors"].size(), 1u);
}

// Each bad input: its exit code, a message naming the file and the problem, no output.
struct BadCase {
  const char* name;
  std::string scene_text;  // written as bad.json next to the example meshes' copies
  int rc;
  std::vector<std::string> message;
};

TEST(Cli, BadInputsFailClearlyAndWriteNothing) {
  test::TempDir dir;
  test::write_text(dir / "chair.obj", test::read_text(test::source_dir() / "examples/meshes/armchair.obj"));
  test::write_text(dir / "crate.obj", test::box_obj(-0.5, 0, -0.5, 0.5, 1, 0.5));
  test::write_text(dir / "broken.obj", "v 0 0 0\nf 1 2 3\n");
  const std::string ok_objects = R"("objects": [{"name": "armchair", "mesh": "chair.obj", "target": true},
      {"name": "crate", "mesh": "crate.obj", "position": [0, 0, 2.5]}])";
  const std::vector<BadCase> cases = {
      {"malformed JSON", "{\"waymark_scene\": 1, \"objects\": [}", 3, {"bad.json", "malformed JSON", "line 1"}},
      {"unknown key", "{\"waymark_scene\": 1, \"objets\": []}", 3, {"bad.json", "objets", "unknown key"}},
      {"wrong type",
       "{\"waymark_scene\": 1, \"objects\": [{\"name\": 3, \"mesh\": \"chair.obj\"}]}",
       3,
       {"bad.json", "objects[0].name", "expected a string"}},
      {"missing mesh",
       "{\"waymark_scene\": 1, \"objects\": [{\"name\": \"a\", \"mesh\": \"gone.obj\", \"target\": true}], \"start\": "
       "{\"position\": [1, 1]}}",
       3,
       {"bad.json", "objects[0].mesh", "gone.obj"}},
      {"broken mesh",
       "{\"waymark_scene\": 1, \"objects\": [{\"name\": \"b\", \"mesh\": \"broken.obj\", \"target\": true}], "
       "\"start\": {\"position\": [1, 1]}}",
       3,
       {"broken.obj"}},
      {"no start", "{\"waymark_scene\": 1, " + ok_objects + "}", 3, {"bad.json", "\"start\" is required"}},
      {"start inside",
       "{\"waymark_scene\": 1, " + ok_objects + ", \"start\": {\"position\": [0, 2.5]}}",
       4,
       {"bad.json", "start (0.00, 2.50) is inside obstacle \"crate\""}},
      {"end outside",
       "{\"waymark_scene\": 1, " + ok_objects +
           ", \"start\": {\"position\": [1, 3]}, \"end\": {\"position\": [40, 0]}, \"bounds\": {\"min\": [-3, -3], "
           "\"max\": [5, 5]}}",
       4,
       {"bad.json", "end (40.00, 0.00) is outside the planning bounds"}},
      {"no anchor",
       "{\"waymark_scene\": 1, \"objects\": [{\"name\": \"crate\", \"mesh\": \"crate.obj\", \"target\": true, "
       "\"scale\": [1, 2.2, 1]}], \"start\": {\"position\": [2, 2]}}",
       4,
       {"bad.json", "\"crate\" has no usable anchor"}},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.name);
    test::write_text(dir / "bad.json", c.scene_text);
    const fs::path out = dir / ("out_" + std::to_string(&c - cases.data()));
    CliRun r = run("plan " + (dir / "bad.json").string() + " -o " + out.string());
    EXPECT_EQ(r.rc, c.rc) << r.out;
    EXPECT_NE(r.out.find("waymark: error:"), std::string::npos) << r.out;
    for (const auto& m : c.message) EXPECT_NE(r.out.find(m), std::string::npos) << m << "\n" << r.out;
    EXPECT_FALSE(fs::exists(out)) << "a failed run created " << out;
  }
  // Usage errors exit 2.
  EXPECT_EQ(run("plan --voxel -1 x.json").rc, 2);
  EXPECT_EQ(run("frobnicate").rc, 2);
  // An output folder that cannot be created.
  test::write_text(dir / "file", "x");
  CliRun r = run("plan " + example("armchair") + " -o " + (dir / "file/sub").string());
  EXPECT_EQ(r.rc, 5) << r.out;
}

TEST(Cli, MovingAiModePrintsOneJsonLinePerScenario) {
  if (!test::have_shared()) GTEST_SKIP() << "../shared/data is absent";
  // Every 10th scenario of the rooms map (the A* tests check all of them against their optimal
  // lengths; this checks the command's output): the version line, then 214 scenarios.
  const fs::path d = test::shared_dir() / "data/movingai";
  test::TempDir dir;
  std::istringstream all(test::read_text(d / "8room_000.map.scen"));
  std::string scen, l;
  std::getline(all, l);
  scen += l + "\n";
  for (int i = 0; std::getline(all, l); ++i)
    if (i % 10 == 0) scen += l + "\n";
  test::write_text(dir / "some.scen", scen);
  CliRun r = run("plan --movingai " + (d / "8room_000.map").string() + " --scen " + (dir / "some.scen").string());
  ASSERT_EQ(r.rc, 0) << r.out.substr(0, 500);
  std::istringstream lines(r.out);
  std::string line;
  int n = 0;
  while (std::getline(lines, line)) {
    nlohmann::json j = nlohmann::json::parse(line);
    EXPECT_EQ(j["id"].get<int>(), n);
    EXPECT_NEAR(j["length"].get<double>(), j["optimal"].get<double>(), 1e-4 * j["optimal"].get<double>() + 1e-9);
    EXPECT_GE(j["expanded"].get<int>(), 1);
    EXPECT_TRUE(j.contains("micros"));
    ++n;
  }
  EXPECT_EQ(n, 214);
}

TEST(Examples, FurnitureGeneratorReproducesTheBundledMeshes) {
  test::TempDir dir;
  std::string cmd = std::string(WAYMARK_FURNITURE_BINARY) + " " + dir.path().string();
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  int n = 0;
  for (const auto& e : fs::directory_iterator(dir.path())) {
    ++n;
    EXPECT_EQ(test::read_text(e.path()), test::read_text(test::source_dir() / "examples/meshes" / e.path().filename()))
        << e.path().filename();
  }
  EXPECT_EQ(n, 7);
}

}  // namespace
}  // namespace waymark

namespace waymark {
namespace {

// A small copy of three SAMP takes (a sofa, a stool, a lying take) in a temp folder.
void copy_samp_subset(const fs::path& dst) {
  const fs::path src = test::shared_dir() / "data/samp";
  fs::create_directories(dst / "motions");
  fs::create_directories(dst / "objects");
  for (const char* t : {"sofa002", "highstool004", "lie_down_9"})
    for (const char* ext : {".bvh", ".json"})
      fs::copy_file(src / "motions" / (std::string(t) + ext), dst / "motions" / (std::string(t) + ext));
  for (const auto& e : fs::directory_iterator(src / "objects"))
    fs::copy_file(e.path(), dst / "objects" / e.path().filename());
}

TEST(Cli, DatasetBuildWritesEveryStageIdenticallyOnAnyThreadCount) {
  if (!test::have_shared()) GTEST_SKIP() << "../shared/data is absent";
  test::TempDir dir;
  copy_samp_subset(dir / "data");
  CliRun a = run("--threads 1 dataset build " + (dir / "data").string() + " -o " + (dir / "f1").string());
  ASSERT_EQ(a.rc, 0) << a.out;
  EXPECT_NE(a.out.find("built"), std::string::npos) << a.out;
  EXPECT_NE(a.out.find("dataset: 3/3"), std::string::npos) << a.out;
  CliRun b = run("--threads 2 -q dataset build " + (dir / "data").string() + " -o " + (dir / "f2").string());
  ASSERT_EQ(b.rc, 0) << b.out;
  EXPECT_TRUE(b.out.empty()) << b.out;
  const char* files[] = {
      "frames.safetensors",     "object_grids.safetensors",    "goal_pose.safetensors", "milestone_points.safetensors",
      "trajectory.safetensors", "milestone_poses.safetensors", "infilling.safetensors", "summary.json"};
  for (const char* f : files) {
    ASSERT_TRUE(fs::exists(dir / "f1" / f)) << f;
    EXPECT_EQ(test::read_text(dir / "f1" / f), test::read_text(dir / "f2" / f)) << f;
  }
  nlohmann::json s = nlohmann::json::parse(test::read_text(dir / "f1/summary.json"));
  EXPECT_EQ(s["takes"], 3);
  for (const char* st : {"goal_pose", "milestone_points", "trajectory", "milestone_poses", "infilling"})
    EXPECT_GT(s["samples"][st].get<int>(), 0) << st;
}

// --root-smoothing: the roots follow a smoothed path (less frame-to-frame change of their
// velocity), the steps' sway moves into the poses (the pelvis off the root, up to a few cm;
// exactly on it without smoothing), the world motion stays the same, and the features say so
// (metadata, --json, another data hash).
TEST(Cli, DatasetBuildRootSmoothingMovesTheStepsSwayIntoThePoses) {
  if (!test::have_shared()) GTEST_SKIP() << "../shared/data is absent";
  test::TempDir dir;
  copy_samp_subset(dir / "data");
  CliRun a = run("-q dataset build " + (dir / "data").string() + " -o " + (dir / "plain").string() + " --json");
  ASSERT_EQ(a.rc, 0) << a.out;
  CliRun b = run("-q dataset build " + (dir / "data").string() + " -o " + (dir / "rs").string() +
                 " --root-smoothing 8 --json");
  ASSERT_EQ(b.rc, 0) << b.out;
  const nlohmann::json ja = nlohmann::json::parse(a.out), jb = nlohmann::json::parse(b.out);
  EXPECT_EQ(jb["root_smoothing"], 8.0);
  EXPECT_EQ(ja["root_smoothing"], 0.0);
  EXPECT_NE(jb["data_hash"], ja["data_hash"]);
  EXPECT_EQ(jb["frames"], ja["frames"]);
  const SafetensorsFile fa = read_safetensors(dir / "plain/frames.safetensors"),
                        fb = read_safetensors(dir / "rs/frames.safetensors");
  EXPECT_EQ(fb.metadata.at("root_smoothing"), "8");
  EXPECT_EQ(fa.metadata.count("root_smoothing"), 0u);
  EXPECT_EQ(read_safetensors(dir / "rs/infilling.safetensors").metadata.at("root_smoothing"), "8");
  const std::vector<float> pa = fa.at("pose", "").to_float(), pb = fb.at("pose", "").to_float(),
                           ra = fa.at("root", "").to_float(), rb = fb.at("root", "").to_float();
  const std::size_t N = ra.size() / 4;
  double off_a = 0, off_b = 0, world = 0, accel_a = 0, accel_b = 0;
  for (std::size_t t = 0; t < N; ++t) {
    const float* qa = &pa[t * kPoseDim + static_cast<std::size_t>(pose_offset(kPelvis, kPosePosition))];
    const float* qb = &pb[t * kPoseDim + static_cast<std::size_t>(pose_offset(kPelvis, kPosePosition))];
    off_a = std::max(off_a, static_cast<double>(std::hypot(qa[0], qa[2])));
    off_b = std::max(off_b, static_cast<double>(std::hypot(qb[0], qb[2])));
    // The pelvis in the world: the root plus its offset turned by the root's facing (right = (fz, −fx)).
    const float* rt = &rb[4 * t];
    const double wx = rt[0] + qb[0] * rt[3] + qb[2] * rt[2], wz = rt[1] - qb[0] * rt[2] + qb[2] * rt[3];
    world = std::max(world, std::hypot(wx - ra[4 * t], wz - ra[4 * t + 1]));
    if (t >= 2 && t + 1 < N)
      for (int d = 0; d < 2; ++d) {
        // (Rows of one take only: the first rows of a take follow the last of the one before.)
        const double ea = ra[4 * t + d] - 2 * ra[4 * (t - 1) + d] + ra[4 * (t - 2) + d];
        const double eb = rb[4 * t + d] - 2 * rb[4 * (t - 1) + d] + rb[4 * (t - 2) + d];
        if (std::abs(ea) < 0.05) accel_a += ea * ea, accel_b += eb * eb;
      }
  }
  EXPECT_LT(off_a, 1e-5);
  EXPECT_GT(off_b, 0.01);
  EXPECT_LT(off_b, 0.15);
  EXPECT_LT(world, 1e-3);
  EXPECT_LT(accel_b, 0.5 * accel_a);
  CliRun bad = run("dataset build " + (dir / "data").string() + " -o " + (dir / "x").string() + " --root-smoothing -1");
  EXPECT_NE(bad.rc, 0);
  EXPECT_FALSE(fs::exists(dir / "x"));
}

TEST(Cli, DatasetBuildMirrorAddsEveryTakeReflectedLeftToRight) {
  if (!test::have_shared()) GTEST_SKIP() << "../shared/data is absent";
  test::TempDir dir;
  copy_samp_subset(dir / "data");
  CliRun a = run("-q dataset build " + (dir / "data").string() + " -o " + (dir / "plain").string() + " --json");
  ASSERT_EQ(a.rc, 0) << a.out;
  CliRun b = run("-q dataset build " + (dir / "data").string() + " -o " + (dir / "mirror").string() + " --mirror --json");
  ASSERT_EQ(b.rc, 0) << b.out;
  const nlohmann::json ja = nlohmann::json::parse(a.out), jb = nlohmann::json::parse(b.out);
  EXPECT_EQ(jb["takes"], 6);
  EXPECT_EQ(jb["frames"].get<int>(), 2 * ja["frames"].get<int>());
  EXPECT_EQ(jb["mirrored"], true);
  EXPECT_NE(jb["data_hash"], ja["data_hash"]);  // other training data: another hash
  for (const char* st : {"goal_pose", "milestone_points", "trajectory", "milestone_poses", "infilling"})
    EXPECT_EQ(jb["samples"][st].get<int>(), 2 * ja["samples"][st].get<int>()) << st;

  const SafetensorsFile f = read_safetensors(dir / "mirror/frames.safetensors");
  const nlohmann::json takes = nlohmann::json::parse(f.metadata.at("takes"));
  ASSERT_EQ(takes.size(), 6u);
  const std::vector<float> pose = f.at("pose", "").to_float(), state = f.at("state", "").to_float(),
                           root = f.at("root", "").to_float();
  for (std::size_t k = 0; k < 6; k += 2) {
    const std::string name = takes[k]["name"];
    EXPECT_EQ(takes[k + 1]["name"], name + kMirroredTakeSuffix);
    EXPECT_EQ(takes[k + 1]["frames"], takes[k]["frames"]);
    const std::size_t o = takes[k]["first_row"], m = takes[k + 1]["first_row"], n = takes[k]["frames"];
    double worst = 0;
    int contacts = 0, differ = 0;
    for (std::size_t t = 0; t < n; t += 7) {
      // World root: x and the facing's x change sign.
      const float* ro = &root[4 * (o + t)];
      const float* rm = &root[4 * (m + t)];
      worst = std::max({worst, static_cast<double>(std::abs(rm[0] + ro[0])), static_cast<double>(std::abs(rm[1] - ro[1])),
                        static_cast<double>(std::abs(rm[2] + ro[2])),
                        static_cast<double>(std::abs(rm[3] - ro[3]))});
      // Pose in the root frame: each joint is its counterpart with x negated (positions, both
      // rotation axes, velocities).
      for (int j = 0; j < kJoints; ++j)
        for (int q = 0; q < 12; ++q) {
          const float vo = pose[(o + t) * kPoseDim + static_cast<std::size_t>(12 * kMirrorJoint[static_cast<std::size_t>(j)] + q)];
          const float vm = pose[(m + t) * kPoseDim + static_cast<std::size_t>(12 * j + q)];
          worst = std::max(worst, static_cast<double>(std::abs(q % 3 == 0 ? vm + vo : vm - vo)));
        }
      // State: the window's x and facing x negate, actions stay; contacts swap sides.
      for (int w = 0; w < kWindowDim; ++w) {
        const float vo = state[(o + t) * kStateDim + static_cast<std::size_t>(w)];
        const float vm = state[(m + t) * kStateDim + static_cast<std::size_t>(w)];
        const int q = w % kWindowSampleDim;
        worst = std::max(worst, static_cast<double>(std::abs(q == 0 || q == 2 ? vm + vo : vm - vo)));
      }
      // (The mirrored object's distance grid is not cell for cell the mirror of the original's,
      // so a contact at its threshold may flip: allow 2 % of them.)
      const int swap[kContacts] = {0, 2, 1, 4, 3};  // pelvis, wrists, ankles
      for (int c = 0; c < kContacts; ++c) {
        ++contacts;
        differ += state[(m + t) * kStateDim + static_cast<std::size_t>(kWindowDim + c)] !=
                  state[(o + t) * kStateDim + static_cast<std::size_t>(kWindowDim + swap[c])];
      }
    }
    EXPECT_LT(worst, 1e-4) << name;
    EXPECT_LE(differ, contacts / 50) << name << ": " << differ << " of " << contacts << " contacts differ";
  }
}

// --bent-copies: each take is followed by its bent copies, whose roots leave the take's path
// by smooth offsets of the asked size (sideways and along: --bend metres rms each; facing
// --bend-yaw degrees rms) while the body stays where it was in the world, and the features say
// so (names, metadata, --json, another data hash).
TEST(Cli, DatasetBuildBentCopiesMoveTheRootsNotTheBody) {
  if (!test::have_shared()) GTEST_SKIP() << "../shared/data is absent";
  test::TempDir dir;
  copy_samp_subset(dir / "data");
  CliRun a = run("-q dataset build " + (dir / "data").string() + " -o " + (dir / "plain").string() + " --json");
  ASSERT_EQ(a.rc, 0) << a.out;
  CliRun b = run("-q dataset build " + (dir / "data").string() + " -o " + (dir / "bent").string() +
                 " --bent-copies 2 --bend 0.06 --bend-yaw 10 --json");
  ASSERT_EQ(b.rc, 0) << b.out;
  const nlohmann::json ja = nlohmann::json::parse(a.out), jb = nlohmann::json::parse(b.out);
  EXPECT_EQ(jb["takes"], 9);
  EXPECT_EQ(jb["bent_copies"], 2);
  EXPECT_EQ(jb["frames"].get<int>(), 3 * ja["frames"].get<int>());
  EXPECT_NE(jb["data_hash"], ja["data_hash"]);
  EXPECT_EQ(jb["samples"]["infilling"].get<int>(), 3 * ja["samples"]["infilling"].get<int>());
  const SafetensorsFile f = read_safetensors(dir / "bent/frames.safetensors");
  EXPECT_EQ(f.metadata.at("bent_copies"), "2");
  EXPECT_EQ(f.metadata.at("bend"), "0.06,10");
  const nlohmann::json takes = nlohmann::json::parse(f.metadata.at("takes"));
  ASSERT_EQ(takes.size(), 9u);
  const std::vector<float> pose = f.at("pose", "").to_float(), root = f.at("root", "").to_float();
  // World position of joint j at row t: the root plus the joint's offset turned by the facing.
  auto world = [&](std::size_t t, int j) {
    const float* q = &pose[t * kPoseDim + static_cast<std::size_t>(pose_offset(j, kPosePosition))];
    const float* r = &root[4 * t];
    return Eigen::Vector3d(r[0] + q[0] * r[3] + q[2] * r[2], q[1], r[1] - q[0] * r[2] + q[2] * r[3]);
  };
  for (std::size_t k = 0; k < 9; k += 3) {
    const std::string name = takes[k]["name"];
    const std::size_t o = takes[k]["first_row"], n = takes[k]["frames"];
    for (int c = 1; c <= 2; ++c) {
      EXPECT_EQ(takes[k + static_cast<std::size_t>(c)]["name"], name + kBentTakeSuffix + std::to_string(c));
      EXPECT_EQ(source_take_name(takes[k + static_cast<std::size_t>(c)]["name"]), name);
      const std::size_t m = takes[k + static_cast<std::size_t>(c)]["first_row"];
      double body = 0, along = 0, side = 0, yaw = 0, step = 0, steps = 0, copies_apart = 0;
      for (std::size_t t = 0; t < n; ++t) {
        for (int j : {kPelvis, kLeftFoot, kRightWrist}) body = std::max(body, (world(m + t, j) - world(o + t, j)).norm());
        const Eigen::Vector2d d(root[4 * (m + t)] - root[4 * (o + t)], root[4 * (m + t) + 1] - root[4 * (o + t) + 1]);
        const Eigen::Vector2d fw(root[4 * (o + t) + 2], root[4 * (o + t) + 3]), right(fw.y(), -fw.x());
        along += d.dot(fw) * d.dot(fw);
        side += d.dot(right) * d.dot(right);
        const double turn = std::atan2(fw.x() * root[4 * (m + t) + 3] - fw.y() * root[4 * (m + t) + 2],
                                       fw.dot(Eigen::Vector2d(root[4 * (m + t) + 2], root[4 * (m + t) + 3])));
        yaw += turn * turn;
        if (t > 0) {
          const double s = std::hypot(d.x() - (root[4 * (m + t - 1)] - root[4 * (o + t - 1)]),
                                      d.y() - (root[4 * (m + t - 1) + 1] - root[4 * (o + t - 1) + 1]));
          step = std::max(step, s);
          steps += s * s;
        }
        if (c == 2) {
          const std::size_t m1 = takes[k + 1]["first_row"];
          copies_apart += std::hypot(root[4 * (m + t)] - root[4 * (m1 + t)], root[4 * (m + t) + 1] - root[4 * (m1 + t) + 1]);
        }
      }
      const double nn = static_cast<double>(n);
      EXPECT_LT(body, 1e-3) << name << " copy " << c;  // the body where it was
      EXPECT_NEAR(std::sqrt(along / nn), 0.06, 0.003) << name << " copy " << c;
      EXPECT_NEAR(std::sqrt(side / nn), 0.06, 0.003) << name << " copy " << c;
      EXPECT_NEAR(std::sqrt(yaw / nn) * 180 / M_PI, 10.0, 0.5) << name << " copy " << c;
      // Smooth: the offset changes by 3–4 mm per frame rms (unsmoothed noise of this size would
      // change by 8 cm); at most 2.5 cm where the take turns on the spot (the offset turns with
      // the facing).
      std::printf("  %s copy %d: offset change per frame %.4f m rms, %.4f m at most\n", name.c_str(), c,
                  std::sqrt(steps / nn), step);
      EXPECT_LT(std::sqrt(steps / nn), 0.006) << name << " copy " << c;
      EXPECT_LT(step, 0.025) << name << " copy " << c;
      if (c == 2) {
        EXPECT_GT(copies_apart / nn, 0.02) << name << ": the two copies bend alike";
      }
    }
  }
  CliRun bad = run("dataset build " + (dir / "data").string() + " -o " + (dir / "x").string() + " --bent-copies -1");
  EXPECT_NE(bad.rc, 0);
  EXPECT_FALSE(fs::exists(dir / "x"));
}

TEST(Cli, EvalOfRealMocapAgainstItselfGivesTheFloors) {
  if (!test::have_shared()) GTEST_SKIP() << "../shared/data is absent";
  test::TempDir dir;
  copy_samp_subset(dir / "data");
  const std::string d = (dir / "data").string();
  CliRun r = run("-q eval --reference " + d + " --generated " + d + " --json");
  ASSERT_EQ(r.rc, 0) << r.out;
  nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["generated"]["fd"].get<double>(), 0.0);
  EXPECT_GT(j["generated"]["foot_sliding_cm"].get<double>(), 0.02);
  EXPECT_LT(j["generated"]["foot_sliding_cm"].get<double>(), 0.5);
  EXPECT_EQ(j["generated"]["success_rate"].get<double>(), 1.0);
  EXPECT_EQ(j["generated"]["takes"], 3);
  // FD by part: the four blocks cover the 1,807 features once; a set against itself is 0 in
  // each, and its halves are not (three takes: even against odd).
  ASSERT_EQ(j["fd_parts"].size(), 4u);
  int dims = 0;
  for (const auto& p : j["fd_parts"]) {
    dims += p["dims"].get<int>();
    EXPECT_EQ(p["generated"].get<double>(), 0.0) << p["part"];
    EXPECT_GT(p["reference_halves"].get<double>(), 0.0) << p["part"];
    // Each block's total variance, the same set on both sides: the same positive figure.
    EXPECT_GT(p["reference_variance"].get<double>(), 0.0) << p["part"];
    EXPECT_EQ(p["generated_variance"], p["reference_variance"]) << p["part"];
  }
  EXPECT_EQ(dims, kFdDim);
  EXPECT_EQ(j["fd_parts"][2]["part"], "legs");
  EXPECT_EQ(j["fd_parts"][2]["dims"], 13 * 8 * 6);
  // FD by phase: each phase of a set against the same phase of itself is 0; the three
  // phases' samples are all of the set's (SAMP takes sit or lie once: each phase has some).
  ASSERT_EQ(j["fd_phases"].size(), 3u);
  std::size_t rows = 0;
  for (const auto& p : j["fd_phases"]) {
    EXPECT_EQ(p["generated"].get<double>(), 0.0) << p["phase"];
    EXPECT_EQ(p["generated_rows"], p["reference_rows"]) << p["phase"];
    EXPECT_GT(p["reference_rows"].get<std::size_t>(), 10u) << p["phase"];
    rows += p["reference_rows"].get<std::size_t>();
  }
  EXPECT_EQ(j["fd_phases"][1]["phase"], "interaction");
  // Every 5th valid frame is an FD sample.
  EXPECT_GE(rows * 5, j["generated"]["frames"].get<std::size_t>());
  EXPECT_LT(rows * 5, j["generated"]["frames"].get<std::size_t>() + 5 * 3);
  // The FDs run in parallel on the threads: one thread gives the same report.
  CliRun one = run("-q --threads 1 eval --reference " + d + " --generated " + d + " --json");
  ASSERT_EQ(one.rc, 0) << one.out;
  EXPECT_EQ(nlohmann::json::parse(one.out), j);
  CliRun t = run("eval --reference " + d + " --generated " + d);
  EXPECT_NE(t.out.find("foot sliding"), std::string::npos) << t.out;
  EXPECT_NE(t.out.find("FD by part"), std::string::npos) << t.out;
  EXPECT_NE(t.out.find("FD by phase"), std::string::npos) << t.out;
  CliRun bad = run("eval --reference " + (dir / "nothing").string() + " --generated " + d);
  EXPECT_EQ(bad.rc, 3) << bad.out;
  EXPECT_NE(bad.out.find("not a dataset folder"), std::string::npos) << bad.out;
  fs::create_directories(dir / "empty");
  CliRun empty = run("dataset build " + (dir / "empty").string() + " -o " + (dir / "o").string());
  EXPECT_EQ(empty.rc, 3) << empty.out;
  EXPECT_NE(empty.out.find("no .bvh files"), std::string::npos) << empty.out;
  EXPECT_FALSE(fs::exists(dir / "o"));
}

// APD is over samples of one input. Two takes of the same sofa that start in different places
// are two inputs (as two benchmark scenes that each have a "sofa"), not one group.
TEST(Cli, EvalDiversityPairsOnlySamplesOfTheSameInput) {
  if (!test::have_shared()) GTEST_SKIP() << "../shared/data is absent";
  test::TempDir dir;
  const fs::path src = test::shared_dir() / "data/samp";
  fs::create_directories(dir / "gen/motions");
  fs::copy(src / "objects", dir / "gen/objects");
  for (const auto& [take, as] : std::vector<std::pair<std::string, std::string>>{
           {"sofa002", "a_0"}, {"sofa002", "a_1"}, {"sofa005", "b_0"}})
    for (const char* ext : {".bvh", ".json"})
      fs::copy_file(src / "motions" / (take + ext), dir / "gen/motions" / (as + ext));
  copy_samp_subset(dir / "ref");
  CliRun r = run("-q eval --reference " + (dir / "ref").string() + " --generated " + (dir / "gen").string() + " --json");
  ASSERT_EQ(r.rc, 0) << r.out;
  const nlohmann::json g = nlohmann::json::parse(r.out)["generated"];
  // One group: the two copies of sofa002 (identical: no diversity); sofa005 (the same sofa,
  // another start; all three succeed) is alone.
  ASSERT_EQ(g["success_rate"].get<double>(), 1.0) << g;
  EXPECT_EQ(g["apd_groups"], 1) << g;
  // FD is the means' term plus the covariances' (a squared Bures distance, >= 0).
  EXPECT_GT(g["fd_mean"].get<double>(), 0.0) << g;
  EXPECT_LE(g["fd_mean"].get<double>(), g["fd"].get<double>()) << g;
  EXPECT_EQ(g["apd_trajectory_cm"].get<double>(), 0.0) << g;
  EXPECT_EQ(g["apd_motion"].get<double>(), 0.0) << g;
  // The table: the reference (every take its own input) has no APD, shown as "-", not 0.
  const CliRun t = run("-q eval --reference " + (dir / "ref").string() + " --generated " + (dir / "gen").string());
  ASSERT_EQ(t.rc, 0) << t.out;
  std::istringstream lines(t.out);
  std::string line, apd_t, inputs;
  while (std::getline(lines, line)) {
    if (line.rfind("  APD trajectory", 0) == 0) apd_t = line;
    if (line.rfind("  APD inputs", 0) == 0) inputs = line;
  }
  std::istringstream at(apd_t), in(inputs);
  std::string w1, w2, ref, gen;
  at >> w1 >> w2 >> ref >> gen;
  EXPECT_EQ(ref, "-") << t.out;
  EXPECT_EQ(gen, "0.00") << t.out;
  in >> w1 >> w2 >> ref >> gen;
  EXPECT_EQ(ref, "0") << t.out;
  EXPECT_EQ(gen, "1") << t.out;
}

}  // namespace
}  // namespace waymark

namespace waymark {
namespace {

// Any humanoid BVH in (issue 16): the same walk under another tool's joint names is mapped by
// its structure, `inspect` says which joint is which and why, and `check` gives the same
// report as for the original; --joint-map overrides a joint.
// A scene with one crate (1 m tall, z 1.5–2.5) in `dir`, and a standing 22-joint walk along +z
// through it (4 cm per frame), written by our own BVH writer.
void crate_scene(const test::TempDir& dir) {
  test::write_text(dir / "box.obj", test::box_obj(-0.5, 0, 1.5, 0.5, 1.0, 2.5));
  test::write_text(dir / "s.json", R"({"waymark_scene": 1, "objects": [{"name": "crate", "mesh": "box.obj"}]})");
}
MotionClip walk_through_crate(int frames) {
  MotionClip clip;
  clip.fps = 30;
  clip.skeleton = default_adult_skeleton();
  for (int f = 0; f < frames; ++f) {
    PoseFrame p;
    for (auto& r : p.local) r.setIdentity();
    p.root = Eigen::Vector3d(0, 0.93, 0.04 * f);
    clip.frames.push_back(p);
  }
  return clip;
}

TEST(Cli, InspectShowsAMotionsMappingAndAnotherNamingChecksTheSame) {
  test::TempDir dir;
  crate_scene(dir);
  MotionClip clip = walk_through_crate(60);
  for (int f = 0; f < 60; ++f) {
    PoseFrame& p = clip.frames[static_cast<std::size_t>(f)];
    const double a = 0.5 * std::sin(0.2 * f);
    p.local[kLeftHip] = Eigen::AngleAxisd(a, Eigen::Vector3d::UnitX()).toRotationMatrix();
    p.local[kRightHip] = Eigen::AngleAxisd(-a, Eigen::Vector3d::UnitX()).toRotationMatrix();
    p.local[kLeftElbow] = Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitY()).toRotationMatrix();
  }
  const std::string ours = write_bvh(clip, LengthUnit::Centimetres);
  // Bandai-Namco-style names (its spine has one joint fewer; here every joint is kept).
  const std::vector<std::pair<std::string, std::string>> names = {
      {"pelvis", "Hips"}, {"spine1", "Spine"}, {"spine2", "Spine1"}, {"spine3", "Chest"}, {"neck", "Neck"},
      {"head", "Head"}, {"left_hip", "UpperLeg_L"}, {"left_knee", "LowerLeg_L"}, {"left_ankle", "Foot_L"},
      {"left_foot", "Toes_L"}, {"right_hip", "UpperLeg_R"}, {"right_knee", "LowerLeg_R"}, {"right_ankle", "Foot_R"},
      {"right_foot", "Toes_R"}, {"left_collar", "Shoulder_L"}, {"left_shoulder", "UpperArm_L"},
      {"left_elbow", "LowerArm_L"}, {"left_wrist", "Hand_L"}, {"right_collar", "Shoulder_R"},
      {"right_shoulder", "UpperArm_R"}, {"right_elbow", "LowerArm_R"}, {"right_wrist", "Hand_R"}};
  std::string theirs = ours;
  for (const auto& [a, b] : names) {
    int renamed = 0;
    for (const std::string kw : {"ROOT ", "JOINT "}) {
      const std::string from = kw + a + "\n", to = kw + b + "\n";
      const auto at = theirs.find(from);
      if (at == std::string::npos) continue;
      theirs.replace(at, from.size(), to);
      ++renamed;
    }
    ASSERT_EQ(renamed, 1) << a;
  }
  test::write_text(dir / "ours.bvh", ours);
  test::write_text(dir / "theirs.bvh", theirs);
  CliRun r = run("inspect " + (dir / "theirs.bvh").string());
  ASSERT_EQ(r.rc, 0) << r.out;
  for (const char* s : {"22 joints, 60 frames at 30 fps", "mapped by structure", "+Y is up, +Z forward, +X left",
                        "the arms branch there", "left_wrist     Hand_L", "left_collar    Shoulder_L", "dropped: 0"})
    EXPECT_NE(r.out.find(s), std::string::npos) << s << "\n" << r.out;
  const CliRun j = run("inspect --json " + (dir / "theirs.bvh").string());
  ASSERT_EQ(j.rc, 0) << j.out;
  const nlohmann::json doc = nlohmann::json::parse(j.out);
  EXPECT_EQ(doc["method"], "structure");
  for (const auto& [a, b] : names) EXPECT_EQ(doc["mapping"][a], b) << a;
  EXPECT_EQ(nlohmann::json::parse(run("inspect --json " + (dir / "ours.bvh").string()).out)["method"], "names (smplx)");
  // The same report, byte for byte, whichever names the file uses.
  ASSERT_EQ(run("-q check " + (dir / "s.json").string() + " " + (dir / "ours.bvh").string() + " -o " + (dir / "a").string()).rc, 0);
  ASSERT_EQ(run("-q check " + (dir / "s.json").string() + " " + (dir / "theirs.bvh").string() + " -o " + (dir / "b").string()).rc, 0);
  EXPECT_EQ(test::read_text(dir / "a/frames.csv"), test::read_text(dir / "b/frames.csv"));
  // --joint-map: a joint named by the map (here as the structure has it) is reported so; a map
  // that breaks the hierarchy is an error naming the joint.
  test::write_text(dir / "map.json", R"({"head": "Head"})");
  const CliRun m = run("inspect --json --joint-map " + (dir / "map.json").string() + " " + (dir / "theirs.bvh").string());
  ASSERT_EQ(m.rc, 0) << m.out;
  EXPECT_EQ(nlohmann::json::parse(m.out)["method"], "structure + joint map");
  test::write_text(dir / "bad.json", R"({"left_wrist": "LowerArm_L", "left_elbow": "Hand_L"})");
  const CliRun bad = run("check --joint-map " + (dir / "bad.json").string() + " " + (dir / "s.json").string() + " " +
                         (dir / "theirs.bvh").string() + " -o " + (dir / "c").string());
  EXPECT_EQ(bad.rc, 3) << bad.out;
  EXPECT_NE(bad.out.find("is not below"), std::string::npos) << bad.out;
  EXPECT_FALSE(fs::exists(dir / "c"));
}

TEST(Cli, CheckWritesReportAndFramesAndRejectsBadMotions) {
  test::TempDir dir;
  crate_scene(dir);
  const MotionClip clip = walk_through_crate(90);
  test::write_text(dir / "walk.bvh", write_bvh(clip, LengthUnit::Centimetres));
  CliRun r =
      run("check " + (dir / "s.json").string() + " " + (dir / "walk.bvh").string() + " -o " + (dir / "out").string());
  ASSERT_EQ(r.rc, 0) << r.out;
  EXPECT_NE(r.out.find("penetrating frames"), std::string::npos) << r.out;
  nlohmann::json rep = nlohmann::json::parse(test::read_text(dir / "out/report.json"));
  EXPECT_EQ(rep["objects"][0]["inside_test"], "embree_first_hit_3_rays");
  EXPECT_GT(rep["samples"][0]["pct_frames_penetrating"].get<double>(), 20.0);
  std::string csv = test::read_text(dir / "out/frames.csv");
  EXPECT_EQ(
      csv.rfind(
          "sample,frame,time_s,action,penetration_ratio,max_depth_cm,volume_cm3,objects_hit,foot_slide_cm,contacts,"
          "below_floor_cm,obstacle_ratio,target_depth_cm,walking,task\n",
          0),
      0u);
  // The crate is no task's target: every penetrating frame is an obstacle frame.
  EXPECT_EQ(rep["samples"][0]["pct_frames_obstacle"], rep["samples"][0]["pct_frames_penetrating"]);
  EXPECT_EQ(rep["samples"][0]["pct_frames_target_beyond_contact"].get<double>(), 0.0);
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 91);
  EXPECT_NE(csv.find(",crate,"), std::string::npos);
  // Same input, same bytes, any thread count.
  ASSERT_EQ(run("--threads 1 -q check " + (dir / "s.json").string() + " " + (dir / "walk.bvh").string() + " -o " +
                (dir / "o1").string())
                .rc,
            0);
  EXPECT_EQ(test::read_text(dir / "o1/frames.csv"), csv);
  EXPECT_EQ(test::read_text(dir / "o1/report.json"), test::read_text(dir / "out/report.json"));
  CliRun j = run("check " + (dir / "s.json").string() + " " + (dir / "walk.bvh").string() + " --json");
  ASSERT_EQ(j.rc, 0) << j.out;
  EXPECT_GT(nlohmann::json::parse(j.out)["max_depth_cm"].get<double>(), 10.0);

  // A joint the naming does not know is found by the skeleton's structure: the same report.
  std::string text = test::read_text(dir / "walk.bvh");
  std::string renamed = text;
  renamed.replace(renamed.find("left_wrist"), 10, "left_thing");
  test::write_text(dir / "renamed.bvh", renamed);
  ASSERT_EQ(run("-q check " + (dir / "s.json").string() + " " + (dir / "renamed.bvh").string() + " -o " +
                (dir / "o2").string())
                .rc,
            0);
  EXPECT_EQ(test::read_text(dir / "o2/frames.csv"), csv);
  // A skeleton that cannot be mapped (no legs), an empty motion, a scene without objects.
  test::write_text(dir / "bad.bvh",
                   "HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation "
                   "Xrotation Yrotation\n End Site\n {\n  OFFSET 0 10 0\n }\n}\nMOTION\nFrames: 1\nFrame Time: "
                   "0.0333\n0 90 0 0 0 0\n");
  CliRun bad =
      run("check " + (dir / "s.json").string() + " " + (dir / "bad.bvh").string() + " -o " + (dir / "x").string());
  EXPECT_EQ(bad.rc, 3) << bad.out;
  EXPECT_NE(bad.out.find("bad.bvh: no pelvis found"), std::string::npos) << bad.out;
  std::string empty = text.substr(0, text.find("Frames:")) + "Frames: 0\nFrame Time: 0.0333333\n";
  test::write_text(dir / "empty.bvh", empty);
  CliRun e =
      run("check " + (dir / "s.json").string() + " " + (dir / "empty.bvh").string() + " -o " + (dir / "x").string());
  EXPECT_EQ(e.rc, 3) << e.out;
  EXPECT_NE(e.out.find("no frames"), std::string::npos) << e.out;
  test::write_text(dir / "none.json", R"({"waymark_scene": 1, "objects": []})");
  CliRun n =
      run("check " + (dir / "none.json").string() + " " + (dir / "walk.bvh").string() + " -o " + (dir / "x").string());
  EXPECT_EQ(n.rc, 3) << n.out;
  EXPECT_NE(n.out.find("no objects"), std::string::npos) << n.out;
  test::write_text(dir / "trunc.bvh", text.substr(0, text.size() - 300));
  CliRun tr =
      run("check " + (dir / "s.json").string() + " " + (dir / "trunc.bvh").string() + " -o " + (dir / "x").string());
  EXPECT_EQ(tr.rc, 3) << tr.out;
  EXPECT_NE(tr.out.find("truncated"), std::string::npos) << tr.out;
  EXPECT_FALSE(fs::exists(dir / "x"));
}

}  // namespace
}  // namespace waymark
