// The bad-input catalogue (docs/user-guide.md, "Errors and exit codes"): every case runs the
// real CLI and must exit with its documented code, print "waymark: error:" with the file and
// the problem, and leave no output file behind.
#include <gtest/gtest.h>

#include <map>
#include <sstream>

#include "motion/bvh.h"
#include "test_util.h"

namespace waymark {
namespace {
namespace fs = std::filesystem;

struct BadInput {
  const char* name;
  std::map<std::string, std::string> files;  // written into the case's folder
  std::string command;                       // {dir}: the case's folder, {out}: its output folder
  int rc;
  std::vector<std::string> message;
};

std::string replace_all(std::string s, const std::string& from, const std::string& to) {
  for (std::size_t p = 0; (p = s.find(from, p)) != std::string::npos; p += to.size()) s.replace(p, from.size(), to);
  return s;
}

// A scene with the armchair as target and extra JSON members / objects.
std::string scene(const std::string& extra_objects = "", const std::string& extra = "",
                  const std::string& start = R"("start": {"position": [2, 2]})") {
  return R"({"waymark_scene": 1, "objects": [{"name": "armchair", "mesh": "chair.obj", "target": true})" +
         extra_objects + "], " + start + extra + "}";
}
// A chain scene: the armchair (no target flag) and `tasks`.
std::string chain(const std::string& tasks, const std::string& start = R"("start": {"position": [2, 2]})",
                  const std::string& extra_objects = "") {
  return R"({"waymark_scene": 1, "objects": [{"name": "armchair", "mesh": "chair.obj"})" + extra_objects + "], " + start +
         R"(, "tasks": )" + tasks + "}";
}
std::string obstacle(const std::string& mesh, const std::string& more = "") {
  return R"(, {"name": "x", "mesh": ")" + mesh + R"(", "position": [0, 0, 3])" + more + "}";
}

std::string standing_bvh(int frames) {
  MotionClip clip;
  clip.skeleton = default_adult_skeleton();
  for (int f = 0; f < frames; ++f) {
    PoseFrame p;
    p.root = Eigen::Vector3d(2, 0.93, 2 - 0.01 * f);
    for (auto& r : p.local) r.setIdentity();
    clip.frames.push_back(p);
  }
  return write_bvh(clip);
}

// A BVH of write_bvh's 22 joints with `joint` (a leaf: a foot or the head) replaced by an End
// Site, its three channels taken out of every frame.
std::string without_leaf_joint(const std::string& bvh, int joint) {
  const std::string name = kJointNames[static_cast<std::size_t>(joint)];
  std::size_t at = bvh.find("JOINT " + name + "\n");
  const std::size_t line_start = bvh.rfind('\n', at) + 1;
  const std::string indent = bvh.substr(line_start, at - line_start);
  const std::size_t close = bvh.find("\n" + indent + "}\n", at);
  std::string out = bvh.substr(0, line_start) + indent + "End Site\n" + indent + "{\n" + indent + "  OFFSET 0 -5 10\n" +
                    indent + "}\n" + bvh.substr(close + indent.size() + 3);
  // Channels: the root's 6, then 3 per joint in kBvhOrder.
  int column = 6;
  for (int j : kBvhOrder) {
    if (j == joint) break;
    if (j != kPelvis) column += 3;
  }
  const std::size_t motion = out.find("Frame Time:");
  std::istringstream lines(out.substr(out.find('\n', motion) + 1));
  std::string head = out.substr(0, out.find('\n', motion) + 1), line, body;
  while (std::getline(lines, line)) {
    std::istringstream values(line);
    std::string v, kept;
    for (int c = 0; values >> v; ++c)
      if (c < column || c >= column + 3) kept += (kept.empty() ? "" : " ") + v;
    body += kept + "\n";
  }
  return head + body;
}

std::vector<BadInput> catalogue() {
  const std::string chair = test::read_text(test::source_dir() / "examples/meshes/armchair.obj");
  const std::string models = (test::source_dir() / "models").string();
  const std::string bvh = standing_bvh(40);
  const std::string trajectory = test::read_text(test::source_dir() / "models/trajectory.safetensors");
  const std::string plan = "plan {dir}/scene.json -o {out}";
  const std::string check = "check {dir}/scene.json {dir}/walk.bvh -o {out}";
  const std::string gen = "generate {dir}/scene.json -o {out} --steps 2 --models ";
  auto with_chair = [&](std::map<std::string, std::string> f) {
    f["chair.obj"] = chair;
    return f;
  };
  // A model folder with one stage replaced.
  auto models_with = [&](const std::string& stage_bytes) {
    std::map<std::string, std::string> f = with_chair({{"scene.json", scene()}});
    for (const auto& e : fs::directory_iterator(test::source_dir() / "models"))
      if (e.path().extension() == ".safetensors")
        f["m/" + e.path().filename().string()] =
            e.path().stem() == "trajectory" ? stage_bytes : test::read_text(e.path());
    return f;
  };
  std::string truncated_bvh = bvh.substr(0, bvh.size() - 200);
  // The left foot gone: the names know 21 joints, the structure finds no pelvis with two legs.
  std::string footless_bvh = without_leaf_joint(bvh, kLeftFoot);
  const std::string legless_bvh =
      "HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
      " JOINT Spine\n {\n  OFFSET 0 10 0\n  CHANNELS 3 Zrotation Xrotation Yrotation\n  End Site\n  {\n   OFFSET 0 10 0\n"
      "  }\n }\n}\nMOTION\nFrames: 1\nFrame Time: 0.0333333\n0 90 0 0 0 0 0 0 0\n";
  const std::string hierarchy = bvh.substr(0, bvh.find("MOTION"));
  const std::string two_roots_bvh = hierarchy + hierarchy.substr(hierarchy.find("ROOT")) + bvh.substr(bvh.find("MOTION"));
  std::string short_bvh = replace_all(bvh, "Frames: 40", "Frames: 41");
  std::string word_bvh = bvh;
  word_bvh.replace(word_bvh.rfind("0.000000"), 8, "zero");
  return {
      // ---- scene files ----
      {"malformed JSON",
       with_chair({{"scene.json", "{\"waymark_scene\": 1, \"objects\": [}"}}),
       plan,
       3,
       {"scene.json", "malformed JSON", "line 1"}},
      {"truncated JSON",
       with_chair({{"scene.json", scene().substr(0, 40)}}),
       plan,
       3,
       {"scene.json", "malformed JSON"}},
      {"not an object", with_chair({{"scene.json", "[1, 2, 3]"}}), plan, 3, {"scene.json", "object"}},
      {"number overflow (fuzzer finding)",
       with_chair({{"scene.json", scene("", ", \"floor\": 1e999")}}),
       plan,
       3,
       {"scene.json", "malformed JSON"}},
      {"unknown key",
       with_chair({{"scene.json", scene("", ", \"statr\": 1")}}),
       plan,
       3,
       {"scene.json", "statr", "unknown key"}},
      {"unknown object key",
       with_chair({{"scene.json", scene(obstacle("chair.obj", ", \"colour\": 1"))}}),
       plan,
       3,
       {"scene.json", "objects[1].colour"}},
      {"wrong type",
       with_chair({{"scene.json", scene(obstacle("chair.obj", ", \"scale\": \"big\""))}}),
       plan,
       3,
       {"scene.json", "objects[1].scale"}},
      {"wrong version",
       with_chair({{"scene.json", replace_all(scene(), "\"waymark_scene\": 1", "\"waymark_scene\": 7")}}),
       plan,
       3,
       {"scene.json", "waymark_scene"}},
      {"zero scale",
       with_chair({{"scene.json", scene(obstacle("chair.obj", ", \"scale\": [1, 0, 1]"))}}),
       plan,
       3,
       {"scene.json", "objects[1].scale"}},
      {"duplicate names",
       with_chair({{"scene.json", scene(replace_all(obstacle("chair.obj"), "\"x\"", "\"armchair\""))}}),
       plan,
       3,
       {"scene.json", "duplicate object name"}},
      {"separator in an object name",
       with_chair({{"scene.json", scene(replace_all(obstacle("chair.obj"), "\"x\"", "\"chair, left\""))}}),
       plan,
       3,
       {"scene.json", "objects[1].name", "must not contain"}},
      {"two targets",
       with_chair({{"scene.json", scene(obstacle("chair.obj", ", \"target\": true, \"action\": \"sit\""))}}),
       plan,
       3,
       {"scene.json", "target"}},
      {"no start",
       with_chair({{"scene.json", scene("", "", "\"floor\": 0")}}),
       plan,
       3,
       {"scene.json", "\"start\" is required"}},
      // ---- meshes ----
      {"missing mesh", with_chair({{"scene.json", scene(obstacle("gone.obj"))}}), plan, 3, {"scene.json", "gone.obj"}},
      {"empty mesh",
       with_chair({{"scene.json", scene(obstacle("e.obj"))}, {"e.obj", ""}}),
       plan,
       3,
       {"e.obj", "mesh file is empty"}},
      {"mesh is a folder",
       with_chair({{"scene.json", scene(obstacle("d.obj"))}, {"d.obj/x", "x"}}),
       plan,
       3,
       {"d.obj", "not a regular file"}},
      {"unsupported format",
       with_chair({{"scene.json", scene(obstacle("m.xyz"))}, {"m.xyz", "1 2 3\n"}}),
       plan,
       3,
       {"m.xyz", "unsupported mesh format"}},
      {"NaN vertex",
       with_chair({{"scene.json", scene(obstacle("n.obj"))}, {"n.obj", "v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"}}),
       plan,
       3,
       {"n.obj", "non-finite coordinate"}},
      {"face index out of range",
       with_chair({{"scene.json", scene(obstacle("r.obj"))}, {"r.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n"}}),
       plan,
       3,
       {"r.obj:4", "face index 9"}},
      {"no triangles",
       with_chair({{"scene.json", scene(obstacle("p.obj"))}, {"p.obj", "v 0 0 0\nv 1 0 0\n"}}),
       plan,
       3,
       {"p.obj", "no triangles"}},
      {"degenerate mesh",
       with_chair({{"scene.json", scene(obstacle("g.obj"))},
                   {"g.obj", "v 0 0 0\nv 1 0 0\nv 2 0 0\nv 3 0 0\nf 1 2 3\nf 2 3 4\n"}}),
       plan,
       3,
       {"g.obj", "degenerate"}},
      {"huge mesh (wrong units)",
       with_chair({{"scene.json", scene(obstacle("h.obj"))}, {"h.obj", test::box_obj(0, 0, 0, 5e4, 1, 5e4)}}),
       plan,
       3,
       {"scene.json", "too large", "\"x\" (h.obj)", "units"}},
      {"PLY header without end_header (fuzzer finding)",
       with_chair({{"scene.json", scene(obstacle("b.ply"))}, {"b.ply", "ply\nformat ascii 1.0\nelement vertex 3\n"}}),
       plan,
       3,
       {"b.ply", "end_header"}},
      {"truncated binary STL",
       with_chair({{"scene.json", scene(obstacle("t.stl"))}, {"t.stl", std::string(80, ' ') + "\x10\0\0\0" + "xyz"}}),
       plan,
       3,
       {"t.stl", "truncated"}},
      // ---- the task itself ----
      {"start inside an obstacle",
       with_chair({{"scene.json", scene(obstacle("c.obj"), "", R"("start": {"position": [0, 3]})")},
                   {"c.obj", test::box_obj(-0.5, 0, -0.5, 0.5, 1, 0.5)}}),
       plan,
       4,
       {"scene.json", "start (0.00, 3.00) is inside obstacle \"x\""}},
      {"end inside an obstacle",
       with_chair({{"scene.json", scene(obstacle("c.obj"), R"(, "end": {"position": [0, 3]})")},
                   {"c.obj", test::box_obj(-0.5, 0, -0.5, 0.5, 1, 0.5)}}),
       plan,
       4,
       {"scene.json", "end (0.00, 3.00) is inside obstacle \"x\""}},
      {"unreachable target (walled in)",
       with_chair({{"scene.json", R"({"waymark_scene": 1, "objects": [
          {"name": "armchair", "mesh": "chair.obj", "target": true},
          {"name": "north", "mesh": "ns.obj", "position": [0, 0, -1.5]},
          {"name": "south", "mesh": "ns.obj", "position": [0, 0, 1.5]},
          {"name": "west", "mesh": "ew.obj", "position": [-1.5, 0, 0]},
          {"name": "east", "mesh": "ew.obj", "position": [1.5, 0, 0]}], "start": {"position": [4, 4]}})"},
                   {"ns.obj", test::box_obj(-1.7, 0, -0.1, 1.7, 2, 0.1)},
                   {"ew.obj", test::box_obj(-0.1, 0, -1.7, 0.1, 2, 1.7)}}),
       plan,
       4,
       {"scene.json", "no path"}},
      // ---- chains of interactions (formats.md, "Chains of interactions") ----
      {"tasks and a target",
       with_chair({{"scene.json", scene("", R"(, "tasks": [{"target": "armchair", "action": "sit"}])")}}),
       plan,
       3,
       {"scene.json", "tasks: give either \"tasks\" or an object with \"target\": true, not both"}},
      {"a task on an unknown object",
       with_chair({{"scene.json", chain(R"([{"target": "armchair", "action": "sit"}, {"target": "bed", "action": "lie"}])")}}),
       plan,
       3,
       {"scene.json", "tasks[1].target", "no object is named \"bed\""}},
      {"a hold of zero seconds",
       with_chair({{"scene.json", chain(R"([{"target": "armchair", "action": "sit", "hold_s": 0}])")}}),
       plan,
       3,
       {"scene.json", "tasks[0].hold_s", "more than 0"}},
      {"a start on an unknown object",
       with_chair({{"scene.json", chain(R"([{"target": "armchair", "action": "sit"}])",
                                        R"("start": {"on": "stool", "action": "sit"})")}}),
       plan,
       3,
       {"scene.json", "start.on", "no object is named \"stool\""}},
      {"a start on an object with no anchor",
       with_chair({{"scene.json", chain(R"([{"target": "armchair", "action": "sit"}])",
                                        R"("start": {"on": "pole", "action": "sit"})",
                                        R"(, {"name": "pole", "mesh": "pole.obj", "position": [2, 0, 2]})")},
                   {"pole.obj", test::box_obj(-0.05, 0, -0.05, 0.05, 2, 0.05)}}),
       plan,
       4,
       {"scene.json", "start.on: object \"pole\" has no usable anchor"}},
      {"a task that cannot be reached (walled in)",
       with_chair({{"scene.json", R"({"waymark_scene": 1, "objects": [
          {"name": "armchair", "mesh": "chair.obj"},
          {"name": "north", "mesh": "ns.obj", "position": [0, 0, -1.5]},
          {"name": "south", "mesh": "ns.obj", "position": [0, 0, 1.5]},
          {"name": "west", "mesh": "ew.obj", "position": [-1.5, 0, 0]},
          {"name": "east", "mesh": "ew.obj", "position": [1.5, 0, 0]}], "start": {"position": [4, 4]},
          "tasks": [{"target": "armchair", "action": "sit"}]})"},
                   {"ns.obj", test::box_obj(-1.7, 0, -0.1, 1.7, 2, 0.1)},
                   {"ew.obj", test::box_obj(-0.1, 0, -1.7, 0.1, 2, 1.7)}}),
       plan,
       4,
       {"scene.json", "no path", "tasks[0] (\"armchair\")"}},
      {"no target object",
       with_chair({{"scene.json", replace_all(scene(), "\"target\": true", "\"target\": false")}}),
       gen + models,
       3,
       {"scene.json", "target"}},
      // ---- motions (check) ----
      {"truncated BVH",
       with_chair({{"scene.json", scene()}, {"walk.bvh", truncated_bvh}}),
       check,
       3,
       {"walk.bvh", "frame"}},
      {"BVH frame count mismatch",
       with_chair({{"scene.json", scene()}, {"walk.bvh", short_bvh}}),
       check,
       3,
       {"walk.bvh"}},
      {"BVH missing joints",
       with_chair({{"scene.json", scene()}, {"walk.bvh", footless_bvh}}),
       check,
       3,
       {"walk.bvh", "missing: left_foot", "no pelvis found"}},
      {"BVH skeleton without legs",
       with_chair({{"scene.json", scene()}, {"walk.bvh", legless_bvh}}),
       check,
       3,
       {"walk.bvh", "no pelvis found", "--joint-map"}},
      {"BVH with two roots",
       with_chair({{"scene.json", scene()}, {"walk.bvh", two_roots_bvh}}),
       check,
       3,
       {"walk.bvh:", "a second ROOT"}},
      {"BVH with an empty hierarchy",
       with_chair({{"scene.json", scene()}, {"walk.bvh", "HIERARCHY\nMOTION\nFrames: 0\nFrame Time: 0.0333\n"}}),
       check,
       3,
       {"walk.bvh:2", "the hierarchy is empty"}},
      {"joint map naming an unknown joint",
       with_chair({{"scene.json", scene()}, {"walk.bvh", bvh}, {"map.json", "{\"left_hand\": \"left_wrist\"}"}}),
       check + " --joint-map {dir}/map.json",
       3,
       {"map.json", "\"left_hand\" is not one of the 22 joints"}},
      {"joint map naming a joint the file lacks",
       with_chair({{"scene.json", scene()}, {"walk.bvh", bvh}, {"map.json", "{\"left_wrist\": \"hand_l\"}"}}),
       check + " --joint-map {dir}/map.json",
       3,
       {"map.json", "left_wrist: \"hand_l\" is not a joint of"}},
      {"malformed joint map",
       with_chair({{"scene.json", scene()}, {"walk.bvh", bvh}, {"map.json", "{\"left_wrist\": "}}),
       check + " --joint-map {dir}/map.json",
       3,
       {"map.json", "not valid JSON"}},
      {"BVH word for a number",
       with_chair({{"scene.json", scene()}, {"walk.bvh", word_bvh}}),
       check,
       3,
       {"walk.bvh:174", "expected a number in frame 40"}},
      {"empty BVH", with_chair({{"scene.json", scene()}, {"walk.bvh", ""}}), check, 3, {"walk.bvh"}},
      {"malformed BVH sidecar",
       with_chair({{"scene.json", scene()}, {"walk.bvh", bvh}, {"walk.json", "{\"fps\": 30,"}}),
       check,
       3,
       {"walk.json", "malformed JSON"}},
      {"missing motion", with_chair({{"scene.json", scene()}}), check, 3, {"walk.bvh"}},
      // ---- model files (generate) ----
      {"missing model folder", with_chair({{"scene.json", scene()}}), gen + "{dir}/nomodels", 3, {"nomodels"}},
      {"truncated model file",
       models_with(trajectory.substr(0, trajectory.size() / 3)),
       gen + "{dir}/m",
       3,
       {"trajectory.safetensors"}},
      {"model file of garbage", models_with(std::string(4096, '\x7f')), gen + "{dir}/m", 3, {"trajectory.safetensors"}},
      {"model of the wrong stage",
       models_with(test::read_text(test::source_dir() / "models/milestone_poses.safetensors")),
       gen + "{dir}/m",
       3,
       {"trajectory.safetensors", "not a trajectory model"}},
      {"start pose frame out of range",
       with_chair({{"scene.json", scene()}, {"walk.bvh", bvh}}),
       gen + models + " --start-pose {dir}/walk.bvh:4000",
       3,
       {"walk.bvh", "outside the motion"}},
      {"character with a cyclic hierarchy",
       with_chair({{"scene.json", scene()},
                   {"c.gltf", R"({"asset": {"version": "2.0"}, "nodes": [{"name": "a", "children": [1]},
                      {"name": "b", "children": [0]}], "scenes": [{"nodes": [0]}]})"}}),
       gen + models + " --skeleton {dir}/c.gltf",
       3,
       {"c.gltf", "recursive reference"}},
      {"character that is no humanoid",
       with_chair({{"scene.json", scene()}, {"pole.bvh", legless_bvh}}),
       gen + models + " --skeleton {dir}/pole.bvh",
       3,
       {"pole.bvh", "no pelvis found"}},
      // ---- outputs and other commands ----
      {"output folder is a file",
       with_chair({{"scene.json", scene()}, {"blocker", "x"}}),
       "plan {dir}/scene.json -o {dir}/blocker/sub",
       5,
       {"blocker"}},
      {"view of a folder without report.json", {}, "view {dir}", 3, {"report.json"}},
      {"manifest missing", {}, "generate --manifest {dir}/list.txt -o {out}", 3, {"list.txt"}},
      {"bad shard",
       {{"list.txt", "a.json\n"}},
       "generate --manifest {dir}/list.txt --shard 2/2 -o {out}",
       3,
       {"--shard '2/2'"}},
      {"malformed Moving AI map",
       {{"m.map", "type octile\nheight 2\nwidth x\n"}, {"m.scen", "version 1\n"}},
       "plan --movingai {dir}/m.map --scen {dir}/m.scen",
       3,
       {"m.map"}},
  };
}

TEST(BadInputs, EveryCaseOfTheCatalogueFailsClearlyAndLeavesNoOutput) {
  const std::vector<BadInput> cases = catalogue();
  ASSERT_GE(cases.size(), 30u);
  for (std::size_t i = 0; i < cases.size(); ++i) {
    const BadInput& c = cases[i];
    SCOPED_TRACE(c.name);
    test::TempDir dir;
    for (const auto& [name, text] : c.files) test::write_text(dir / name, text);
    const fs::path out = dir / "out";
    const std::string cmd = replace_all(replace_all(c.command, "{out}", out.string()), "{dir}", dir.path().string());
    const test::CliRun r = test::run_waymark(cmd);
    EXPECT_EQ(r.rc, c.rc) << cmd << "\n" << r.out;
    EXPECT_NE(r.out.find("waymark: error:"), std::string::npos) << r.out;
    for (const auto& m : c.message)
      EXPECT_NE(r.out.find(m), std::string::npos) << "expected \"" << m << "\" in\n" << r.out;
    if (fs::exists(out)) {
      std::vector<std::string> left;
      for (const auto& e : fs::recursive_directory_iterator(out))
        if (e.is_regular_file()) left.push_back(e.path().filename().string());
      EXPECT_TRUE(left.empty()) << "left behind: " << (left.empty() ? "" : left.front());
    }
    // No temporary files of the atomic writer either.
    for (const auto& e : fs::recursive_directory_iterator(dir.path()))
      EXPECT_EQ(e.path().filename().string().find(".tmp"), std::string::npos) << e.path();
  }
}

}  // namespace
}  // namespace waymark
