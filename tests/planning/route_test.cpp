#include "planning/route.h"

#include <gtest/gtest.h>

#include "core/error.h"
#include "planning/smoothing.h"
#include "test_util.h"

namespace waymark {
namespace {

std::string plan_error(const std::filesystem::path& scene_file, ErrorKind* kind = nullptr) {
  try {
    plan_scene(load_scene(scene_file));
  } catch (const Error& e) {
    if (kind) *kind = e.kind();
    return e.what();
  }
  return "";
}

TEST(Route, ExamplePlansStayInFreeSpaceAndEndAtTheAnchor) {
  for (const char* name : {"armchair", "cluttered_room", "bed"}) {
    SCOPED_TRACE(name);
    Scene scene = load_scene(test::source_dir() / "examples" / name / "scene.json");
    ScenePlan plan = plan_scene(scene);
    ASSERT_EQ(plan.legs.size(), 2u);
    const GridGeometry2& g = plan.map->inflated.map.geom;
    const GridView view{plan.map->inflated.map.blocked.data(), g.width, g.height};
    for (const auto& leg : plan.legs) {
      EXPECT_GE(leg.milestones.size(), 3u);
      EXPECT_LE(leg.milestones.size(), 19u);
      for (const auto& p : leg.grid_path) {
        Eigen::Vector2i c = g.cell_of(p);
        EXPECT_FALSE(plan.map->inflated.map.is_blocked(c.x(), c.y()));
      }
      // Every smoothed segment between the first and last (which join the anchor) is in
      // line of sight on the inflated map.
      for (std::size_t i = 2; i + 1 < leg.path.size(); ++i)
        EXPECT_TRUE(line_of_sight(view, (leg.path[i - 1] - g.origin) / g.cell, (leg.path[i] - g.origin) / g.cell));
      for (std::size_t i = 1; i < leg.milestones.size(); ++i)
        EXPECT_LE((leg.milestones[i].position - leg.milestones[i - 1].position).norm(), 1.5 + 1e-9);
    }
    const Eigen::Vector2d anchor(plan.anchor.position.x(), plan.anchor.position.z());
    EXPECT_NEAR((plan.legs[0].path.back() - anchor).norm(), 0, 1e-9);
    EXPECT_NEAR((plan.legs[1].path.front() - anchor).norm(), 0, 1e-9);
    EXPECT_NEAR((plan.legs[0].milestones.front().position - scene.file.start->position).norm(), 0, 1e-9);
    EXPECT_NEAR((plan.legs[1].milestones.back().position - scene.file.end->position).norm(), 0, 1e-9);
    EXPECT_EQ(plan.legs[0].milestones.back().facing_deg, plan.anchor.facing_deg);
  }
}

TEST(Route, ClutteredRoomPathGoesAroundTheTable) {
  Scene scene = load_scene(test::source_dir() / "examples/cluttered_room/scene.json");
  ScenePlan plan = plan_scene(scene);
  const double straight = (scene.file.start->position - plan.approach).norm();
  EXPECT_GT(plan.legs[0].length, straight + 0.3);
}

class RouteErrors : public ::testing::Test {
 protected:
  void SetUp() override {
    test::write_text(dir / "chair.obj", test::read_text(test::source_dir() / "examples/meshes/armchair.obj"));
    test::write_text(dir / "box.obj", test::box_obj(-0.5, 0, -0.5, 0.5, 1.0, 0.5));
    test::write_text(dir / "wall.obj", test::box_obj(-3, 0, -0.05, 3, 2.2, 0.05));
  }
  std::filesystem::path scene(const std::string& extra_objects, const std::string& start, const std::string& end) {
    test::write_text(dir / "s.json", R"({"waymark_scene": 1, "objects": [
        {"name": "armchair", "mesh": "chair.obj", "target": true})" +
                                         extra_objects + R"(],
        "start": {"position": )" + start +
                                         R"(}, "end": {"position": )" + end + R"(},
        "bounds": {"min": [-3, -3], "max": [3, 3]}})");
    return dir / "s.json";
  }
  test::TempDir dir;
};

TEST_F(RouteErrors, StartOrEndInsideAnObstacleNamesIt) {
  ErrorKind kind{};
  std::string e = plan_error(
      scene(R"(, {"name": "crate", "mesh": "box.obj", "position": [0, 0, 2]})", "[0.1, 2.1]", "[2, 2]"), &kind);
  EXPECT_EQ(kind, ErrorKind::Plan);
  EXPECT_NE(e.find("start (0.10, 2.10) is inside obstacle \"crate\""), std::string::npos) << e;
  e = plan_error(scene(R"(, {"name": "crate", "mesh": "box.obj", "position": [0, 0, 2]})", "[2, 2]", "[0, 2]"));
  EXPECT_NE(e.find("end (0.00, 2.00) is inside obstacle \"crate\""), std::string::npos) << e;
}

TEST_F(RouteErrors, OutsideTheBoundsIsAnError) {
  std::string e = plan_error(scene("", "[5, 0]", "[2, 2]"));
  EXPECT_NE(e.find("start (5.00, 0.00) is outside the planning bounds"), std::string::npos) << e;
}

TEST_F(RouteErrors, AWallAcrossTheRoomMeansNoPath) {
  ErrorKind kind{};
  std::string e = plan_error(
      scene(R"(, {"name": "wall", "mesh": "wall.obj", "position": [0, 0, 1.5]})", "[0, 2.5]", "[2, -2]"), &kind);
  EXPECT_EQ(kind, ErrorKind::Plan);
  EXPECT_NE(e.find("no path from the start (0.00, 2.50)"), std::string::npos) << e;
}

TEST_F(RouteErrors, NearAnObstacleTheStartMovesToFreeSpaceWithAWarning) {
  Scene s =
      load_scene(scene(R"(, {"name": "crate", "mesh": "box.obj", "position": [0, 0, 2]})", "[0.65, 2.0]", "[2, -2]"));
  ScenePlan plan = plan_scene(s);
  ASSERT_FALSE(plan.warnings.empty());
  EXPECT_NE(plan.warnings[0].find("within the body radius of \"crate\""), std::string::npos) << plan.warnings[0];
}

}  // namespace
}  // namespace waymark
