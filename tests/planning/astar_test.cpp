#include "planning/astar.h"

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdlib>

#include "core/error.h"
#include "planning/movingai.h"
#include "test_util.h"

namespace waymark {
namespace {

using Grid = test::TextGrid;

TEST(AStar, StraightAndDiagonalCostsAreOctile) {
  Grid g({"......", "......", "......", "......"});
  AStar a;
  AStarResult r = a.search(g.view(), {0, 0}, {5, 3});
  ASSERT_TRUE(r.found);
  EXPECT_NEAR(r.length, 2 + 3 * std::sqrt(2.0), 1e-12);
  EXPECT_EQ(r.cells.front(), Eigen::Vector2i(0, 0));
  EXPECT_EQ(r.cells.back(), Eigen::Vector2i(5, 3));
  for (std::size_t i = 1; i < r.cells.size(); ++i) EXPECT_LE((r.cells[i] - r.cells[i - 1]).cwiseAbs().maxCoeff(), 1);
}

TEST(AStar, NeverCutsCorners) {
  // The diagonal (1,1)->(2,2) squeezes between two blocked cells; (1,0)->(2,1) grazes one.
  Grid g({"..#.", ".#..", "....", "...."});
  AStar a;
  AStarResult r = a.search(g.view(), {0, 0}, {3, 0});
  ASSERT_TRUE(r.found);
  for (std::size_t i = 1; i < r.cells.size(); ++i) {
    Eigen::Vector2i p = r.cells[i - 1], q = r.cells[i];
    if (p.x() != q.x() && p.y() != q.y()) {
      EXPECT_TRUE(g.view().free(q.x(), p.y()));
      EXPECT_TRUE(g.view().free(p.x(), q.y()));
    }
  }
  // Round the blocks: (0,0) down to (0,2), right to (2,2), diagonally to (3,1), up to (3,0).
  EXPECT_NEAR(r.length, 5 + std::sqrt(2.0), 1e-12);
  Grid squeeze({".#", "#."});
  EXPECT_FALSE(a.search(squeeze.view(), {0, 0}, {1, 1}).found);
}

TEST(AStar, UnreachableOrBlockedEndsAreNotFound) {
  Grid g({"..#..", "..#..", "..#.."});
  AStar a;
  AStarResult r = a.search(g.view(), {0, 0}, {4, 2});
  EXPECT_FALSE(r.found);
  EXPECT_EQ(r.expanded, 6u);  // the whole left component
  EXPECT_FALSE(a.search(g.view(), {2, 0}, {4, 2}).found);
  EXPECT_TRUE(a.search(g.view(), {3, 0}, {4, 2}).found);  // arrays reused after a failure
}

// An extra cost per cell entered: the path leaves a costly band when going round it is
// cheaper, its cost is the length plus the costs entered, and no cost changes nothing.
TEST(AStar, ExtraCostKeepsThePathOffCostlyCells) {
  Grid g({".........", ".........", ".........", "........."});
  AStar a;
  const AStarResult plain = a.search(g.view(), {0, 0}, {8, 0});
  ASSERT_TRUE(plain.found);
  EXPECT_NEAR(plain.length, 8, 1e-12);
  std::vector<float> cost(9 * 4, 0.0f);
  for (int x = 2; x <= 6; ++x) cost[static_cast<std::size_t>(x)] = 3.0f;  // row 0, columns 2..6
  const AStarResult r = a.search(g.view(), {0, 0}, {8, 0}, cost.data());
  ASSERT_TRUE(r.found);
  for (const Eigen::Vector2i& c : r.cells) EXPECT_EQ(cost[static_cast<std::size_t>(c.y()) * 9 + c.x()], 0.0f);
  EXPECT_NEAR(r.length, 6 + 2 * std::sqrt(2.0), 1e-12);  // up one row, along it, back down
  // Dearer detours than the band: straight through it.
  std::vector<float> everywhere(9 * 4, 3.0f);
  const AStarResult through = a.search(g.view(), {0, 0}, {8, 0}, everywhere.data());
  ASSERT_TRUE(through.found);
  EXPECT_EQ(through.cells.size(), 9u);
  EXPECT_NEAR(through.length, 8 + 8 * 3.0, 1e-9);
  std::vector<float> none(9 * 4, 0.0f);
  EXPECT_EQ(a.search(g.view(), {0, 0}, {8, 0}, none.data()).cells, plain.cells);
}

// Every `stride`-th scenario (the files list 10 per path-length bucket: at 10 every bucket is
// still checked, at the sanitizers' 30 every third, short and long paths alike).
void check_map(const std::string& name, std::size_t default_stride = 1) {
  const auto dir = test::shared_dir() / "data/movingai";
  MovingAiMap map = read_movingai_map(dir / name);
  std::vector<MovingAiScenario> scen = read_movingai_scenarios(dir / (name + ".scen"));
  ASSERT_GT(scen.size(), 1000u);
  AStar a;
  std::size_t bad = 0;
  double worst = 0;
  // Under the sanitizers (scripts/sanitize.sh) every k-th scenario: the same code in a
  // fraction of the time.
  const char* stride_env = std::getenv("WAYMARK_TEST_SCENARIO_STRIDE");
  const std::size_t stride = stride_env ? static_cast<std::size_t>(std::max(1, std::atoi(stride_env))) : default_stride;
  for (std::size_t i = 0; i < scen.size(); i += stride) {
    const auto& s = scen[i];
    AStarResult r = a.search(map.view(), {s.start_x, s.start_y}, {s.goal_x, s.goal_y});
    double rel = r.found ? std::abs(r.length - s.optimal) / std::max(1.0, s.optimal) : 1.0;
    worst = std::max(worst, rel);
    bad += rel > 1e-4;
  }
  std::printf("  %s: %zu of %zu scenarios, worst relative error %.2e\n", name.c_str(),
              (scen.size() + stride - 1) / stride, scen.size(), worst);
  EXPECT_EQ(bad, 0u);
}

TEST(AStar, MatchesMovingAiOptimalLengthsOnRandomMap) {
  if (!test::have_shared()) GTEST_SKIP() << "../shared/data is absent";
  check_map("random512-10-0.map");
}
TEST(AStar, MatchesMovingAiOptimalLengthsOnRoomsMap) {
  if (!test::have_shared()) GTEST_SKIP() << "../shared/data is absent";
  check_map("8room_000.map");
}
TEST(AStar, MatchesMovingAiOptimalLengthsOnMazeMap) {
  if (!test::have_shared()) GTEST_SKIP() << "../shared/data is absent";
  // 12,120 scenarios whose searches expand most of the 512 × 512 maze (150 s on one core):
  // every third, 4,040 of them.
  check_map("maze512-1-0.map", 3);
}

TEST(MovingAi, ReaderErrorsNameTheLine) {
  test::TempDir dir;
  test::write_text(dir / "a.map", "type octile\nheight 2\nwidth 3\nmap\n...\n.x.\n");
  try {
    read_movingai_map(dir / "a.map");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("a.map:6: unknown map character 'x'"), std::string::npos) << e.what();
  }
  test::write_text(dir / "b.map", "type octile\nheight 3\nwidth 3\nmap\n...\n...\n");
  EXPECT_THROW(read_movingai_map(dir / "b.map"), Error);
  test::write_text(dir / "c.scen", "version 1\n0\tm\t3\t3\t0\t0\t2\n");
  try {
    read_movingai_scenarios(dir / "c.scen");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("c.scen:2: expected 9 tab-separated fields"), std::string::npos) << e.what();
  }
  test::write_text(dir / "d.map", "type octile\nheight 2\nwidth 3\nmap\n.@.\nTS.\n");
  MovingAiMap m = read_movingai_map(dir / "d.map");
  EXPECT_EQ(m.blocked, (std::vector<std::uint8_t>{0, 1, 0, 1, 0, 0}));
}

}  // namespace
}  // namespace waymark
