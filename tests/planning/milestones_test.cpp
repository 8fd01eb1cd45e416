#include "planning/milestones.h"

#include <gtest/gtest.h>

namespace waymark {
namespace {

// The rule at the paper's code's spacing (1.5 m; Waymark's default is 1.0 m).
MilestoneOptions every_1_5() {
  MilestoneOptions o;
  o.spacing = 1.5;
  return o;
}

TEST(Milestones, OneEveryOneAndAHalfMetresAlongEachSegment) {
  std::vector<GuideMilestone> m = resample_milestones({{0, 0}, {0, 6}}, 10, 200, every_1_5());
  ASSERT_EQ(m.size(), 5u);
  for (int i = 0; i < 5; ++i) EXPECT_NEAR(m[i].position.y(), 1.5 * i, 1e-12);
  EXPECT_EQ(m.front().facing_deg, 10);    // the start's facing
  EXPECT_NEAR(m[2].facing_deg, 0, 1e-9);  // along the segment (+z)
  EXPECT_EQ(m.back().facing_deg, 200);    // the goal's facing
  // 4 m: ceil(4 / 1.5) = 3 equal steps of 1.333 m.
  m = resample_milestones({{0, 0}, {4, 0}}, 90, 90, every_1_5());
  ASSERT_EQ(m.size(), 4u);
  EXPECT_NEAR(m[1].position.x(), 4.0 / 3, 1e-12);
  EXPECT_NEAR(m[1].facing_deg, 90, 1e-9);
}

TEST(Milestones, CornersAreKeptAndPointsNearTheGoalPruned) {
  // An L: 3 m along +x, then 1.6 m along +z to the goal.
  std::vector<GuideMilestone> m = resample_milestones({{0, 0}, {3, 0}, {3, 1.6}}, 90, 0, every_1_5());
  // Segment 1: 1.5, 3.0 (the corner). Segment 2: ceil(1.6/1.5) = 2 steps: 0.8 (kept), goal.
  ASSERT_EQ(m.size(), 5u);
  EXPECT_NEAR((m[2].position - Eigen::Vector2d(3, 0)).norm(), 0, 1e-12);
  EXPECT_NEAR((m[3].position - Eigen::Vector2d(3, 0.8)).norm(), 0, 1e-12);
  // A corner 0.4 m before the goal is pruned (within 0.5 m).
  m = resample_milestones({{0, 0}, {3, 0}, {3, 0.4}}, 90, 0, every_1_5());
  for (std::size_t i = 0; i + 1 < m.size(); ++i) EXPECT_GT((m[i].position - m.back().position).norm(), 0.5 - 1e-9);
}

TEST(Milestones, ShortPathsStillGiveThreeMilestones) {
  std::vector<GuideMilestone> m = resample_milestones({{0, 0}, {0.8, 0}}, 0, 0);
  ASSERT_EQ(m.size(), 3u);
  EXPECT_NEAR(m[1].position.x(), 0.4, 1e-12);
  EXPECT_THROW(resample_milestones({{0, 0}}, 0, 0), std::exception);
}

}  // namespace
}  // namespace waymark
