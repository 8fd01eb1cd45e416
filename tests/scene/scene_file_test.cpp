#include "scene/scene_file.h"

#include <gtest/gtest.h>

#include <cmath>

#include "core/error.h"
#include "scene/scene.h"
#include "test_util.h"

namespace waymark {
namespace {
using test::TempDir;

std::string error_of(const std::string& text, const TempDir& dir) {
  try {
    parse_scene_text(text, dir / "scene.json");
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

class SceneFileTest : public ::testing::Test {
 protected:
  void SetUp() override { test::write_text(dir / "box.obj", test::box_obj(0, 0, 0, 1, 1, 1)); }
  TempDir dir;
};

TEST_F(SceneFileTest, ParsesEveryKeyOfTheFormat) {
  const std::string text = R"({
    "waymark_scene": 1, "units": "cm", "up": "z", "floor": 0.0,
    "objects": [
      {"name": "armchair", "mesh": "box.obj", "position": [1.2, 0.0, 3.0], "rotation_deg": [0, 90, 0],
       "scale": 1.0, "target": true, "action": "sit",
       "anchor": {"position": [1.2, 0.55, 3.1], "facing_deg": 180}},
      {"name": "table", "mesh": "box.obj", "position": [2, 0, 1], "rotation_wxyz": [1, 0, 0, 0], "scale": [1, 2, 3]}
    ],
    "start": {"position": [0, 0], "facing_deg": 0},
    "end": {"position": [4, 3]},
    "bounds": {"min": [-1, -1], "max": [6, 6]}
  })";
  SceneFile s = parse_scene_text(text, dir / "scene.json");
  EXPECT_DOUBLE_EQ(s.unit_scale, 0.01);
  EXPECT_EQ(s.up, UpAxis::Z);
  ASSERT_EQ(s.objects.size(), 2u);
  EXPECT_EQ(s.target_index(), 0);
  EXPECT_EQ(s.objects[0].action, Action::Sit);
  ASSERT_TRUE(s.objects[0].anchor.has_value());
  EXPECT_DOUBLE_EQ(s.objects[0].anchor->facing_deg, 180);
  EXPECT_EQ(s.objects[1].scale, Eigen::Vector3d(1, 2, 3));
  EXPECT_EQ(s.objects[0].mesh, (dir / "box.obj").lexically_normal());
  ASSERT_TRUE(s.start && s.end && s.bounds);
  EXPECT_FALSE(s.end->facing_deg.has_value());
  EXPECT_EQ(s.bounds->max, Eigen::Vector2d(6, 6));
}

TEST_F(SceneFileTest, UnknownKeyIsAnErrorNamingKeyPathAndFile) {
  std::string e = error_of(R"({"waymark_scene": 1, "objects": [
      {"name": "a", "mesh": "box.obj"}, {"name": "b", "mesh": "box.obj", "positon": [0, 0, 0]}]})",
                           dir);
  EXPECT_NE(e.find("objects[1].positon"), std::string::npos) << e;
  EXPECT_NE(e.find("unknown key"), std::string::npos) << e;
  EXPECT_NE(e.find("scene.json"), std::string::npos) << e;
  e = error_of(R"({"waymark_scene": 1, "objects": [], "start": {"position": [0, 0], "facing": 3}})", dir);
  EXPECT_NE(e.find("start.facing"), std::string::npos) << e;
}

TEST_F(SceneFileTest, WrongTypesNameTheKeyAndWhatWasExpected) {
  std::string e =
      error_of(R"({"waymark_scene": 1, "objects": [{"name": "a", "mesh": "box.obj", "position": [0, "x", 0]}]})", dir);
  EXPECT_NE(e.find("objects[0].position[1]"), std::string::npos) << e;
  EXPECT_NE(e.find("expected a number"), std::string::npos) << e;
  e = error_of(R"({"waymark_scene": 1, "objects": [{"name": "a", "mesh": "box.obj", "position": [0, 0]}]})", dir);
  EXPECT_NE(e.find("an array of 3 numbers"), std::string::npos) << e;
  e = error_of(R"({"waymark_scene": 1, "objects": {"name": "a"}})", dir);
  EXPECT_NE(e.find("objects: expected an array"), std::string::npos) << e;
  e = error_of(R"({"waymark_scene": 1, "objects": [{"name": "a", "mesh": "box.obj", "target": "yes"}]})", dir);
  EXPECT_NE(e.find("objects[0].target: expected true or false"), std::string::npos) << e;
  e = error_of(R"({"waymark_scene": 2, "objects": []})", dir);
  EXPECT_NE(e.find("waymark_scene"), std::string::npos) << e;
  e = error_of(R"({"objects": []})", dir);
  EXPECT_NE(e.find("waymark_scene: required key is missing"), std::string::npos) << e;
  e = error_of(R"({"waymark_scene": 1, "units": "feet", "objects": []})", dir);
  EXPECT_NE(e.find("units"), std::string::npos) << e;
}

TEST_F(SceneFileTest, MissingOrUnsupportedMeshIsAnError) {
  std::string e = error_of(R"({"waymark_scene": 1, "objects": [{"name": "a", "mesh": "nope.obj"}]})", dir);
  EXPECT_NE(e.find("objects[0].mesh"), std::string::npos) << e;
  EXPECT_NE(e.find("not found"), std::string::npos) << e;
  test::write_text(dir / "thing.xyz", "x");
  e = error_of(R"({"waymark_scene": 1, "objects": [{"name": "a", "mesh": "thing.xyz"}]})", dir);
  EXPECT_NE(e.find("unsupported mesh format"), std::string::npos) << e;
}

TEST_F(SceneFileTest, BadTransformsAreErrors) {
  auto obj = [](const std::string& extra) {
    return R"({"waymark_scene": 1, "objects": [{"name": "a", "mesh": "box.obj", )" + extra + "}]}";
  };
  EXPECT_NE(error_of(obj(R"("rotation_wxyz": [0, 0, 0, 0])"), dir).find("must not be zero"), std::string::npos);
  EXPECT_NE(error_of(obj(R"("rotation_wxyz": [2, 0, 0, 0])"), dir).find("not unit length"), std::string::npos);
  EXPECT_NE(error_of(obj(R"("scale": -1)"), dir).find("objects[0].scale"), std::string::npos);
  EXPECT_NE(error_of(obj(R"("scale": [1, 0, 1])"), dir).find("positive"), std::string::npos);
  EXPECT_NE(error_of(obj(R"("rotation_deg": [0, 0, 0], "rotation_wxyz": [1, 0, 0, 0])"), dir).find("not both"),
            std::string::npos);
  EXPECT_NE(error_of(obj(R"("action": "sit")"), dir).find("only the target"), std::string::npos);
  EXPECT_NE(
      error_of(R"({"waymark_scene": 1, "objects": [], "bounds": {"min": [1, 1], "max": [0, 2]}})", dir).find("bounds"),
      std::string::npos);
  EXPECT_NE(error_of(R"({"waymark_scene": 1, "objects": [{"name": "a", "mesh": "box.obj", "target": true},
      {"name": "b", "mesh": "box.obj", "target": true}]})",
                     dir)
                .find("more than one"),
            std::string::npos);
  EXPECT_NE(error_of(R"({"waymark_scene": 1, "objects": [{"name": "a", "mesh": "box.obj"},
      {"name": "a", "mesh": "box.obj"}]})",
                     dir)
                .find("duplicate object name"),
            std::string::npos);
}

TEST_F(SceneFileTest, MalformedJsonReportsLineAndColumn) {
  std::string e = error_of("{\n  \"waymark_scene\": 1,\n  \"objects\": [,]\n}", dir);
  EXPECT_NE(e.find("malformed JSON"), std::string::npos) << e;
  EXPECT_NE(e.find("line 3"), std::string::npos) << e;
  EXPECT_THROW(parse_scene_file(dir / "absent.json"), Error);
}

TEST(SceneConventions, YawTurnsPlusZTowardsPlusX) {
  Eigen::Vector3d z = euler_xyz_deg({0, 90, 0}) * Eigen::Vector3d::UnitZ();
  EXPECT_NEAR((z - Eigen::Vector3d::UnitX()).norm(), 0, 1e-12);
  EXPECT_NEAR((facing_vector(90) - Eigen::Vector2d(1, 0)).norm(), 0, 1e-12);
  EXPECT_NEAR((facing_vector(0) - Eigen::Vector2d(0, 1)).norm(), 0, 1e-12);
  EXPECT_NEAR(facing_deg_of({-1, 0}), 270, 1e-9);
  // X is applied before Z: rotating (0, 1, 0) by X 90° gives +z, then Z 90° keeps it.
  Eigen::Vector3d v = euler_xyz_deg({90, 0, 90}) * Eigen::Vector3d::UnitY();
  EXPECT_NEAR((v - Eigen::Vector3d::UnitZ()).norm(), 0, 1e-12);
}

TEST_F(SceneFileTest, UnitsUpAxisAndPlacementAreApplied) {
  // A 100 × 200 × 300 cm box authored Z-up: after conversion it is 1 m wide (x), 3 m tall
  // (y) and 2 m deep (z), then moved by the object position.
  test::write_text(dir / "cm.obj", test::box_obj(0, 0, 0, 100, 200, 300));
  test::write_text(dir / "scene.json", R"({"waymark_scene": 1, "units": "cm", "up": "z",
     "objects": [{"name": "a", "mesh": "cm.obj", "position": [5, 0, 0]}]})");
  Scene s = load_scene(dir / "scene.json");
  ASSERT_EQ(s.objects.size(), 1u);
  const Aabb3& b = s.objects[0].box;
  EXPECT_NEAR(b.min.x(), 5, 1e-12);
  EXPECT_NEAR(b.max.x(), 6, 1e-12);
  EXPECT_NEAR(b.max.y() - b.min.y(), 3, 1e-12);
  EXPECT_NEAR(b.max.z() - b.min.z(), 2, 1e-12);
  EXPECT_NEAR(b.min.y(), 0, 1e-12);
  EXPECT_TRUE(s.objects[0].checks.closed);
  EXPECT_TRUE(s.objects[0].checks.outward_oriented);
  EXPECT_NEAR(s.objects[0].checks.volume_m3, 6.0, 1e-9);
}

TEST_F(SceneFileTest, BrokenMeshErrorNamesObjectAndFile) {
  test::write_text(dir / "bad.obj", "this is not an obj\n");
  test::write_text(dir / "scene.json", R"({"waymark_scene": 1, "objects": [{"name": "bad", "mesh": "bad.obj"}]})");
  try {
    load_scene(dir / "scene.json");
    FAIL() << "expected an error";
  } catch (const Error& e) {
    std::string m = e.what();
    EXPECT_NE(m.find("objects[0]"), std::string::npos) << m;
    EXPECT_NE(m.find("bad.obj"), std::string::npos) << m;
  }
}

TEST_F(SceneFileTest, TasksAndASeatedStartAreParsedAndTheOneTargetFormIsOneTask) {
  const SceneFile s = parse_scene_text(R"({"waymark_scene": 1,
    "objects": [{"name": "stool", "mesh": "box.obj"}, {"name": "sofa", "mesh": "box.obj"},
                {"name": "bed", "mesh": "box.obj"}],
    "start": {"on": "stool", "action": "sit"},
    "tasks": [{"target": "sofa", "action": "sit", "hold_s": 3},
              {"target": "bed", "action": "lie", "anchor": {"position": [3, 0.5, 1], "facing_deg": 90}},
              {"target": "sofa", "action": "lie", "hold_s": 0.5}]})",
                                       dir / "scene.json");
  EXPECT_TRUE(s.task_list);
  EXPECT_FALSE(s.start.has_value());
  ASSERT_TRUE(s.start_on.has_value());
  EXPECT_EQ(s.start_on->object, 0);
  EXPECT_EQ(s.start_on->action, Action::Sit);
  EXPECT_DOUBLE_EQ(s.start_on->hold_s, kSeatedStartHoldSeconds);
  ASSERT_EQ(s.tasks.size(), 3u);
  EXPECT_EQ(s.tasks[0].object, 1);
  EXPECT_DOUBLE_EQ(s.tasks[0].hold_s, 3);
  EXPECT_EQ(s.tasks[1].object, 2);
  EXPECT_EQ(s.tasks[1].action, Action::Lie);
  EXPECT_DOUBLE_EQ(s.tasks[1].hold_s, kDefaultHoldSeconds);
  ASSERT_TRUE(s.tasks[1].anchor.has_value());
  EXPECT_DOUBLE_EQ(s.tasks[1].anchor->facing_deg, 90);
  EXPECT_EQ(s.tasks[2].object, 1);  // the same object twice: sit, then lie
  EXPECT_FALSE(s.end.has_value());  // optional with tasks
  EXPECT_EQ(s.target_index(), -1);

  const SceneFile one = parse_scene_text(R"({"waymark_scene": 1, "objects": [
      {"name": "a", "mesh": "box.obj"},
      {"name": "b", "mesh": "box.obj", "target": true, "action": "lie",
       "anchor": {"position": [0, 0.5, 0], "facing_deg": 0}}],
    "start": {"position": [0, 3]}})",
                                         dir / "scene.json");
  EXPECT_FALSE(one.task_list);
  ASSERT_EQ(one.tasks.size(), 1u);
  EXPECT_EQ(one.tasks[0].object, 1);
  EXPECT_EQ(one.tasks[0].action, Action::Lie);
  EXPECT_DOUBLE_EQ(one.tasks[0].hold_s, kDefaultHoldSeconds);
  EXPECT_TRUE(one.tasks[0].anchor.has_value());
  EXPECT_TRUE(parse_scene_text(R"({"waymark_scene": 1, "objects": []})", dir / "scene.json").tasks.empty());
}

TEST_F(SceneFileTest, ChainErrorsNameTheKeyPath) {
  const std::string objects = R"("objects": [{"name": "sofa", "mesh": "box.obj"}, {"name": "bed", "mesh": "box.obj"}])";
  auto err = [&](const std::string& rest) { return error_of("{\"waymark_scene\": 1, " + objects + ", " + rest + "}", dir); };
  std::string e = err(R"("tasks": [{"target": "sofa", "action": "sit"}, {"target": "chair", "action": "sit"}])");
  EXPECT_NE(e.find("tasks[1].target: no object is named \"chair\" (objects: \"sofa\", \"bed\")"), std::string::npos) << e;
  e = err(R"("tasks": [{"target": "sofa", "action": "sit", "hold_s": 0}])");
  EXPECT_NE(e.find("tasks[0].hold_s: must be more than 0 seconds"), std::string::npos) << e;
  e = err(R"("tasks": [{"target": "sofa", "action": "sit", "hold_s": -2}])");
  EXPECT_NE(e.find("tasks[0].hold_s"), std::string::npos) << e;
  e = err(R"("tasks": [{"target": "sofa", "action": "stand"}])");
  EXPECT_NE(e.find("tasks[0].action: expected \"sit\" or \"lie\", got \"stand\""), std::string::npos) << e;
  e = err(R"("tasks": [{"target": "sofa", "action": "sit", "hold": 2}])");
  EXPECT_NE(e.find("tasks[0].hold: unknown key"), std::string::npos) << e;
  e = err(R"("tasks": [])");
  EXPECT_NE(e.find("tasks: must list at least one task"), std::string::npos) << e;
  e = err(R"("tasks": {"target": "sofa"})");
  EXPECT_NE(e.find("tasks: expected an array of tasks"), std::string::npos) << e;
  e = err(R"("start": {"on": "stool", "action": "sit"}, "tasks": [{"target": "sofa", "action": "sit"}])");
  EXPECT_NE(e.find("start.on: no object is named \"stool\""), std::string::npos) << e;
  e = err(R"("start": {"on": "bed"}, "tasks": [{"target": "sofa", "action": "sit"}])");
  EXPECT_NE(e.find("start.action: required key is missing"), std::string::npos) << e;
  e = err(R"("start": {"on": "bed", "action": "lie", "position": [0, 0]})");
  EXPECT_NE(e.find("start.position: unknown key"), std::string::npos) << e;
  // Both forms at once.
  e = error_of(R"({"waymark_scene": 1, "objects": [{"name": "sofa", "mesh": "box.obj", "target": true}],
                   "tasks": [{"target": "sofa", "action": "sit"}]})",
               dir);
  EXPECT_NE(e.find("tasks: give either \"tasks\" or an object with \"target\": true, not both"), std::string::npos) << e;
  EXPECT_NE(e.find("scene.json"), std::string::npos) << e;
}

}  // namespace
}  // namespace waymark
