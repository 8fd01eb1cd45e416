#include "planning/smoothing.h"

#include <gtest/gtest.h>

#include "planning/astar.h"
#include "test_util.h"

namespace waymark {
namespace {

using Grid = test::TextGrid;

TEST(LineOfSight, BlockedCellsAndExactCornersStopIt) {
  Grid g({"....", ".#..", "....", "...."});
  EXPECT_TRUE(line_of_sight(g.view(), {0.5, 0.5}, {3.5, 0.5}));
  EXPECT_FALSE(line_of_sight(g.view(), {0.5, 1.5}, {3.5, 1.5}));
  EXPECT_FALSE(line_of_sight(g.view(), {0.5, 0.5}, {3.5, 3.5}));  // through (1,1)
  // The anti-diagonal passes exactly through the corner shared by (1,1) and (2,2); (1,1)
  // is blocked, so the body would graze it.
  EXPECT_FALSE(line_of_sight(g.view(), {0.5, 3.5}, {3.5, 0.5}));
  EXPECT_TRUE(line_of_sight(g.view(), {0.5, 2.5}, {3.5, 2.5}));
  EXPECT_TRUE(line_of_sight(g.view(), {2.5, 0.5}, {3.5, 3.5}));
  Grid d({"#.", ".#"});
  EXPECT_FALSE(line_of_sight(d.view(), {1.5, 0.5}, {0.5, 1.5}));  // corner between two blocked
  Grid e({"..", ".#"});
  EXPECT_FALSE(line_of_sight(e.view(), {0.5, 0.5}, {1.5, 1.5}));
}

// An end exactly on a cell's lower edge or corner, reached from above (the cell floor(b)
// names lies beyond the segment's last cell): in sight when the cells it passes are free.
TEST(LineOfSight, EndsOnCellBoundariesReachedFromAbove) {
  Grid g({"....", "....", "....", "...."});
  EXPECT_TRUE(line_of_sight(g.view(), {0.37, 2.3}, {2.0, 1.0}));  // corner, going −y
  EXPECT_TRUE(line_of_sight(g.view(), {3.5, 3.5}, {2.0, 2.0}));   // corner, diagonally
  EXPECT_TRUE(line_of_sight(g.view(), {1.5, 3.2}, {1.5, 1.0}));   // lower edge
  Grid b({"....", ".#..", "....", "...."});
  EXPECT_FALSE(line_of_sight(b.view(), {1.5, 3.2}, {1.5, 1.0}));  // its last cell, (1,1), is blocked
  EXPECT_FALSE(line_of_sight(b.view(), {0.37, 2.3}, {2.0, 1.0}));  // passes (1,1)
}

TEST(StringPull, StraightensPathsAndKeepsThemFree) {
  Grid g({"..........", "..........", "....##....", "....##....", "..........", ".........."});
  AStar a;
  AStarResult r = a.search(g.view(), {0, 3}, {9, 2});
  ASSERT_TRUE(r.found);
  std::vector<Eigen::Vector2d> p = string_pull(g.view(), r.cells);
  ASSERT_GE(p.size(), 3u);
  EXPECT_LE(p.size(), 4u);
  EXPECT_EQ(p.front(), Eigen::Vector2d(0.5, 3.5));
  EXPECT_EQ(p.back(), Eigen::Vector2d(9.5, 2.5));
  double len = 0;
  for (std::size_t i = 1; i < p.size(); ++i) {
    EXPECT_TRUE(line_of_sight(g.view(), p[i - 1], p[i]));
    len += (p[i] - p[i - 1]).norm();
  }
  EXPECT_LE(len, r.length + 1e-9);
  Grid open({"....."});
  AStarResult s = a.search(open.view(), {0, 0}, {4, 0});
  EXPECT_EQ(string_pull(open.view(), s.cells).size(), 2u);
}

}  // namespace
}  // namespace waymark
