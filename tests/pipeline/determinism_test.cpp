// Determinism: the same command and seed give byte-identical files across runs and across
// thread counts (1 and 2), for every command that writes files (generate_test.cpp checks
// generate's BVH; cli_test.cpp plan and dataset build); batch mode; progress output.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "motion/bvh.h"
#include "test_util.h"

namespace waymark {
namespace {
namespace fs = std::filesystem;

std::string example(const std::string& name) {
  return (test::source_dir() / "examples" / name / "scene.json").string();
}

// Every file of a folder, report.json without its timings.
std::map<std::string, std::string> contents(const fs::path& dir) {
  std::map<std::string, std::string> out;
  for (const auto& e : fs::directory_iterator(dir)) {
    std::string text = test::read_text(e.path());
    if (e.path().filename() == "report.json") {
      nlohmann::json j = nlohmann::json::parse(text);
      j.erase("timings_ms");
      text = j.dump();
    }
    out[e.path().filename().string()] = text;
  }
  return out;
}

TEST(Determinism, GenerateBothFormatsViewAndCheckAreByteIdenticalAcrossRunsAndThreads) {
  test::TempDir dir;
  const std::string models = " --models " + (test::source_dir() / "models").string();
  // Two runs on 2 threads and one on 1 thread, same seed.
  const std::vector<std::string> runs = {"--threads 2", "--threads 2", "--threads 1"};
  std::vector<std::map<std::string, std::string>> gen, chk;
  for (std::size_t i = 0; i < runs.size(); ++i) {
    const fs::path g = dir / ("g" + std::to_string(i)), c = dir / ("c" + std::to_string(i));
    test::CliRun r = test::run_waymark(runs[i] + " -q generate " + example("armchair") + " -o " + g.string() + models +
                                       " --samples 2 --steps 4 --seed 11 --format both");
    ASSERT_EQ(r.rc, 0) << r.out;
    r = test::run_waymark(runs[i] + " -q view " + g.string());
    ASSERT_EQ(r.rc, 0) << r.out;
    r = test::run_waymark(runs[i] + " -q check " + example("armchair") + " " + (g / "sample_001.bvh").string() +
                          " -o " + c.string());
    ASSERT_EQ(r.rc, 0) << r.out;
    gen.push_back(contents(g));
    chk.push_back(contents(c));
  }
  for (const char* f :
       {"sample_000.bvh", "sample_001.glb", "sample_001.json", "frames.csv", "plan.svg", "report.json", "view.html"})
    ASSERT_TRUE(gen[0].count(f)) << f;
  EXPECT_EQ(gen[0].size(), 10u);  // 2 × (bvh, glb, json) + report, frames, plan, view
  for (std::size_t i = 1; i < runs.size(); ++i) {
    for (const auto& [name, text] : gen[0]) EXPECT_EQ(text, gen[i].at(name)) << name << " of run " << i;
    for (const auto& [name, text] : chk[0]) EXPECT_EQ(text, chk[i].at(name)) << name << " of check run " << i;
  }
  EXPECT_EQ(chk[0].size(), 2u);  // report.json, frames.csv
  // A different seed changes the motion (the test can fail).
  const fs::path other = dir / "other";
  ASSERT_EQ(test::run_waymark("-q generate " + example("armchair") + " -o " + other.string() + models +
                              " --samples 2 --steps 4 --seed 12 --format both")
                .rc,
            0);
  EXPECT_NE(test::read_text(other / "sample_000.glb"), gen[0].at("sample_000.glb"));
}

}  // namespace
}  // namespace waymark

namespace waymark {
namespace {
// Batch mode: two shards cover the manifest between them, each scene lands in its folder,
// a bad scene fails alone (exit 3, listed in the shard's JSON), and a scene's files are
// the same as from a plain `generate` with the same options (independent of sharding).
TEST(Batch, ShardsCoverTheManifestAndMatchPlainGenerate) {
  test::TempDir dir;
  const std::string models = " --models " + (test::source_dir() / "models").string();
  test::write_text(dir / "scenes.txt",
                   "# three scenes\n" + example("armchair") + "\n\n" + example("bed") + " bed\nmissing/scene.json\n");
  const std::string common = " -o " + (dir / "out").string() + models + " --steps 2 --seed 4";
  test::CliRun r0 =
      test::run_waymark("-q generate --manifest " + (dir / "scenes.txt").string() + " --shard 0/2" + common);
  test::CliRun r1 =
      test::run_waymark("-q generate --manifest " + (dir / "scenes.txt").string() + " --shard 1/2" + common);
  EXPECT_EQ(r0.rc, 3) << r0.out;  // shard 0: armchair (index 0) and the missing scene (index 2)
  EXPECT_EQ(r1.rc, 0) << r1.out;  // shard 1: bed (index 1)
  EXPECT_NE(r0.out.find("scenes.txt:5: "), std::string::npos) << r0.out;
  EXPECT_TRUE(fs::exists(dir / "out/0000-armchair/sample_000.bvh"));
  EXPECT_TRUE(fs::exists(dir / "out/bed/sample_000.bvh"));
  EXPECT_FALSE(fs::exists(dir / "out/0002-missing"));  // nothing left of the failed scene
  const nlohmann::json s0 = nlohmann::json::parse(test::read_text(dir / "out/shard-0-of-2.json"));
  ASSERT_EQ(s0["scenes"].size(), 2u);
  EXPECT_EQ(s0["scenes"][0]["status"], "ok");
  EXPECT_EQ(s0["scenes"][1]["status"], "failed");
  EXPECT_EQ(s0["scenes"][1]["exit_code"], 3);
  const nlohmann::json s1 = nlohmann::json::parse(test::read_text(dir / "out/shard-1-of-2.json"));
  ASSERT_EQ(s1["scenes"].size(), 1u);
  EXPECT_EQ(s1["scenes"][0]["index"], 1);
  // The same scene through a plain generate.
  ASSERT_EQ(test::run_waymark("-q generate " + example("bed") + " -o " + (dir / "plain").string() + models +
                              " --steps 2 --seed 4")
                .rc,
            0);
  EXPECT_EQ(test::read_text(dir / "plain/sample_000.bvh"), test::read_text(dir / "out/bed/sample_000.bvh"));
  // Usage errors.
  EXPECT_EQ(test::run_waymark("generate --manifest " + (dir / "scenes.txt").string() + " --shard 2/2" + common).rc, 3);
  EXPECT_EQ(test::run_waymark("generate " + example("bed") + " --shard 0/2" + common).rc, 3);
}
}  // namespace
}  // namespace waymark

namespace waymark {
namespace {
// Progress: plain lines on stderr when it is not a terminal (here a pipe), none with -q;
// --json output stays parseable on stdout either way.
TEST(Progress, LongChecksReportProgressUnlessQuiet) {
  test::TempDir dir;
  MotionClip clip;
  clip.skeleton = default_adult_skeleton();
  for (int f = 0; f < 2100; ++f) {
    PoseFrame p;
    p.root = Eigen::Vector3d(2, 0.93, 2);
    for (auto& r : p.local) r.setIdentity();
    clip.frames.push_back(p);
  }
  test::write_text(dir / "long.bvh", write_bvh(clip));
  const std::string args = "check " + example("armchair") + " " + (dir / "long.bvh").string();
  test::CliRun r = test::run_waymark(args);
  ASSERT_EQ(r.rc, 0) << r.out;
  EXPECT_NE(r.out.find("/2100 frames\n"), std::string::npos) << r.out;  // "check: N/2100 frames"
  r = test::run_waymark("-q " + args + " --json 2>/dev/null");
  ASSERT_EQ(r.rc, 0) << r.out;
  EXPECT_EQ(r.out.find("check: "), std::string::npos) << r.out;
  EXPECT_EQ(nlohmann::json::parse(r.out)["frames"].get<int>(), 2100);
}
}  // namespace
}  // namespace waymark
