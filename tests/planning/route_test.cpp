#include "planning/route.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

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
      // At most the spacing apart, or that and the prune / merge radius where a point near
      // the goal or the previous milestone was dropped.
      const MilestoneOptions mo;
      for (std::size_t i = 1; i < leg.milestones.size(); ++i)
        EXPECT_LE((leg.milestones[i].position - leg.milestones[i - 1].position).norm(),
                  mo.spacing + std::max(mo.prune_radius, mo.merge_radius) + 1e-9);
    }
    const Eigen::Vector2d anchor(plan.first_task().anchor.position.x(), plan.first_task().anchor.position.z());
    EXPECT_NEAR((plan.legs[0].path.back() - anchor).norm(), 0, 1e-9);
    EXPECT_NEAR((plan.legs[1].path.front() - anchor).norm(), 0, 1e-9);
    EXPECT_NEAR((plan.legs[0].milestones.front().position - scene.file.start->position).norm(), 0, 1e-9);
    EXPECT_NEAR((plan.legs[1].milestones.back().position - scene.file.end->position).norm(), 0, 1e-9);
    EXPECT_EQ(plan.legs[0].milestones.back().facing_deg, plan.first_task().anchor.facing_deg);
  }
}

TEST(Route, ClutteredRoomPathGoesAroundTheTable) {
  Scene scene = load_scene(test::source_dir() / "examples/cluttered_room/scene.json");
  ScenePlan plan = plan_scene(scene);
  const double straight = (scene.file.start->position - plan.first_task().approach).norm();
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

// A crate 0.5 m in front of a chair, a little to one side (the office bench scene): the first
// free cell straight ahead lies beyond the crate, and the final steps from there onto the seat
// brushed it (every sample sat down across it). The approach is on a ray whose final steps
// keep body radius + kApproachClearance from the crate; with no crate it is straight ahead.
TEST(Route, TheApproachKeepsItsFinalStepsClearOfOtherObjects) {
  test::TempDir dir;
  test::write_text(dir / "chair.obj", test::read_text(test::source_dir() / "examples/meshes/chair.obj"));
  test::write_text(dir / "crate.obj", test::box_obj(-0.25, 0, -0.25, 0.25, 0.5, 0.25));
  const auto plan_with = [&](const std::string& crate) {
    test::write_text(dir / "s.json", R"({"waymark_scene": 1, "objects": [
        {"name": "chair", "mesh": "chair.obj", "target": true, "action": "sit"})" + crate + R"(],
        "start": {"position": [-0.8, 3.2]}, "end": {"position": [1.8, 2.4]}})");
    const Scene scene = load_scene(dir / "s.json");
    return std::make_pair(scene, plan_scene(scene));
  };
  const auto [open_scene, open] = plan_with("");
  const Eigen::Vector2d a(open.first_task().anchor.position.x(), open.first_task().anchor.position.z());
  ASSERT_NEAR(open.first_task().anchor.facing_deg, 0.0, 1e-9);  // the chair faces +z
  EXPECT_NEAR(open.first_task().approach.x(), a.x(), 0.05);     // straight ahead
  const auto [crate_scene, cluttered] = plan_with(R"(, {"name": "crate", "mesh": "crate.obj", "position": [0.3, 0, 1.0]})");
  const Eigen::Vector2d p = cluttered.first_task().approach;
  // Distance from a floor point to the crate's footprint, x [0.05, 0.55], z [0.75, 1.25].
  const auto to_crate = [](const Eigen::Vector2d& q) {
    const double dx = std::max({0.05 - q.x(), q.x() - 0.55, 0.0}), dz = std::max({0.75 - q.y(), q.y() - 1.25, 0.0});
    return std::hypot(dx, dz);
  };
  const double wanted = PlanOptions{}.body_radius + kApproachClearance;
  const double chair_front = crate_scene.objects[0].box.max.z();
  for (double u = 0; u <= 1.0 + 1e-9; u += 0.01) {
    const Eigen::Vector2d q = a + u * (p - a);
    if (q.y() > chair_front) {
      EXPECT_GE(to_crate(q), wanted - 0.05) << u;  // a cell of slack
    }
  }
  EXPECT_LT(p.x(), a.x() - 0.1);  // round the side away from the crate
  EXPECT_LT((p - a).norm(), 1.0);  // not beyond the crate
  // The straight-ahead rule's cell, for comparison, was beyond the crate, its steps brushing it.
  EXPECT_LT(to_crate(Eigen::Vector2d(a.x(), 1.3)), 0.1);
}

TEST(Route, AChainPlansOneLegPerTransitionCutAtItsMiddle) {
  Scene scene = load_scene(test::source_dir() / "examples/chain_room/scene.json");
  const ScenePlan plan = plan_scene(scene);
  // The seated start (chair), then the bed and the sofa, then the end.
  ASSERT_EQ(plan.tasks.size(), 3u);
  EXPECT_TRUE(plan.seated_start);
  EXPECT_EQ(plan.tasks[0].task, -1);
  EXPECT_EQ(scene.objects[static_cast<std::size_t>(plan.tasks[1].object)].spec.name, "bed");
  EXPECT_EQ(plan.tasks[1].action, Action::Lie);
  EXPECT_DOUBLE_EQ(plan.tasks[1].hold_s, 6);
  EXPECT_EQ(scene.objects[static_cast<std::size_t>(plan.tasks[2].object)].spec.name, "sofa");
  // The start is the chair's anchor; no approach leg before it.
  EXPECT_LT((plan.start - Eigen::Vector2d(plan.tasks[0].anchor.position.x(), plan.tasks[0].anchor.position.z())).norm(),
            1e-9);
  const std::vector<std::pair<std::string, int>> want = {
      {"leave", 0}, {"approach", 1}, {"leave", 1}, {"approach", 2}, {"leave", 2}};
  ASSERT_EQ(plan.legs.size(), want.size());
  for (std::size_t i = 0; i < want.size(); ++i) {
    EXPECT_EQ(plan.legs[i].name, want[i].first) << i;
    EXPECT_EQ(plan.legs[i].task, want[i].second) << i;
    EXPECT_GE(plan.legs[i].milestones.size(), 3u) << i;
  }
  for (std::size_t i = 0; i + 1 < plan.legs.size(); i += 2) {
    const PlannedLeg &out = plan.legs[i], &in = plan.legs[i + 1];
    const PlannedTask &a = plan.tasks[static_cast<std::size_t>(out.task)], &b = plan.tasks[static_cast<std::size_t>(in.task)];
    // Legs meet where the transition is cut, at half its length, facing the same way.
    EXPECT_LT((out.path.back() - in.path.front()).norm(), 1e-9) << i;
    EXPECT_NEAR(out.length, in.length, 1e-6) << i;
    EXPECT_DOUBLE_EQ(out.milestones.back().facing_deg, in.milestones.front().facing_deg) << i;
    // One walk from one object to the next, not out to a point and back: the two halves
    // together are no longer than anchor -> approach -> approach -> anchor by more than the
    // detours around obstacles (30 %).
    const Eigen::Vector2d aa(a.anchor.position.x(), a.anchor.position.z()), ba(b.anchor.position.x(), b.anchor.position.z());
    const double direct = (a.approach - aa).norm() + (b.approach - a.approach).norm() + (ba - b.approach).norm();
    EXPECT_LT(out.length + in.length, 1.3 * direct) << i;
    EXPECT_LT((out.path.front() - aa).norm(), 1e-9);
    EXPECT_LT((in.path.back() - ba).norm(), 1e-9);
  }
  EXPECT_LT((plan.legs.back().path.back() - scene.file.end->position).norm(), 1e-9);
}

TEST_F(RouteErrors, ChainsThatCannotBePlannedNameTheTask) {
  // The sofa boxed in by four walls: its task cannot be reached.
  test::write_text(dir / "c.json", R"({"waymark_scene": 1, "objects": [
      {"name": "armchair", "mesh": "chair.obj"},
      {"name": "sofa", "mesh": "box.obj", "position": [0, 0, -2]},
      {"name": "w1", "mesh": "wall.obj", "position": [0, 0, -1.2]},
      {"name": "w2", "mesh": "wall.obj", "position": [0, 0, -2.8]},
      {"name": "w3", "mesh": "wall.obj", "position": [-1.2, 0, -2], "rotation_deg": [0, 90, 0]},
      {"name": "w4", "mesh": "wall.obj", "position": [1.2, 0, -2], "rotation_deg": [0, 90, 0]}],
    "start": {"on": "armchair", "action": "sit"},
    "tasks": [{"target": "sofa", "action": "sit", "anchor": {"position": [0, 0.5, -2], "facing_deg": 0}}],
    "bounds": {"min": [-3, -3.5], "max": [3, 3]}})");
  ErrorKind kind{};
  std::string e = plan_error(dir / "c.json", &kind);
  EXPECT_EQ(kind, ErrorKind::Plan);
  EXPECT_NE(e.find("tasks[0] (\"sofa\")"), std::string::npos) << e;
  // A seated start with nowhere to go.
  test::write_text(dir / "d.json", R"({"waymark_scene": 1, "objects": [{"name": "armchair", "mesh": "chair.obj"}],
    "start": {"on": "armchair", "action": "sit"}})");
  e = plan_error(dir / "d.json", &kind);
  EXPECT_NE(e.find("a seated start with no \"tasks\" needs an \"end\""), std::string::npos) << e;
  // A start on an object with nothing to sit on.
  test::write_text(dir / "e.json", R"({"waymark_scene": 1, "objects": [{"name": "wall", "mesh": "wall.obj"},
      {"name": "armchair", "mesh": "chair.obj", "position": [0, 0, 2]}],
    "start": {"on": "wall", "action": "lie"}, "tasks": [{"target": "armchair", "action": "sit"}]})");
  e = plan_error(dir / "e.json", &kind);
  EXPECT_EQ(kind, ErrorKind::Plan);
  EXPECT_NE(e.find("start.on: object \"wall\" has no usable anchor to lie on"), std::string::npos) << e;
}

}  // namespace
}  // namespace waymark
