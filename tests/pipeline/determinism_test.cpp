// Determinism: the same command and seed give byte-identical files across runs and across
// thread counts (1 and 2), for every command that writes files. (generate_test.cpp checks
// generate's BVH; cli_test.cpp plan and dataset build.)
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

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
