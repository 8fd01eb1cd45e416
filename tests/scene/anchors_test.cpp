#include "scene/anchors.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>

#include "core/error.h"
#include "scene/mesh_io.h"
#include "scene/scene.h"
#include "test_util.h"

namespace waymark {
namespace {

double angle_diff(double a, double b) {
  double d = std::fmod(std::abs(a - b), 360.0);
  return d > 180 ? 360 - d : d;
}

TriangleMesh example_mesh(const std::string& name) { return load_mesh(test::source_dir() / "examples/meshes" / name); }

TEST(Anchors, GeneratedArmchairSeatFacesAwayFromItsBack) {
  std::vector<Anchor> a = find_anchors(example_mesh("armchair.obj"), Action::Sit, 0.0, std::nullopt);
  ASSERT_EQ(a.size(), 1u);
  EXPECT_NEAR(a[0].surface_height, 0.45, 0.02);
  EXPECT_NEAR(a[0].position.y(), 0.55, 0.03);
  EXPECT_NEAR(a[0].position.x(), 0.0, 0.03);
  EXPECT_GT(a[0].position.z(), -0.15);                              // on the seat, in front of the back (z < -0.25)
  EXPECT_LT(a[0].position.z(), 0.28);                               // and not off its front edge (z = 0.40)
  EXPECT_LT(angle_diff(a[0].facing_deg, 0), 5) << a[0].facing_deg;  // the back is at -z
}

TEST(Anchors, RotatedArmchairRotatesItsAnchor) {
  TriangleMesh m = transformed(example_mesh("armchair.obj"),
                               Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitY()).toRotationMatrix(),
                               Eigen::Vector3d::Ones(), Eigen::Vector3d(2, 0, 1));
  std::vector<Anchor> a = find_anchors(m, Action::Sit, 0.0, std::nullopt);
  ASSERT_FALSE(a.empty());
  EXPECT_LT(angle_diff(a[0].facing_deg, 90), 5) << a[0].facing_deg;
  EXPECT_NEAR(a[0].position.z(), 1.0, 0.03);
}

TEST(Anchors, BedGivesLyingCandidatesAlongItsLength) {
  std::vector<Anchor> a = find_anchors(example_mesh("bed.obj"), Action::Lie, 0.0, std::nullopt);
  ASSERT_EQ(a.size(), 2u);
  EXPECT_NEAR(a[0].surface_height, 0.55, 0.02);
  // The bed is 2.1 m long along z: the two candidates face +z and -z.
  EXPECT_LT(std::min(angle_diff(a[0].facing_deg, 0), angle_diff(a[0].facing_deg, 180)), 5);
  EXPECT_GT(angle_diff(a[0].facing_deg, a[1].facing_deg), 170);
  // Too short a surface to lie on: the armchair.
  std::string why;
  EXPECT_TRUE(find_anchors(example_mesh("armchair.obj"), Action::Lie, 0.0, std::nullopt, {}, &why).empty());
  EXPECT_NE(why.find("lie"), std::string::npos) << why;
}

// Furniture nobody tuned for (issue 14): Poly Haven's sofa_03 (2.73 m wide, three seat
// cushions with bulging tops and seams between them) can be lain on, along its seat.
TEST(Anchors, ACushionedSofaCanBeLainOnAlongItsSeat) {
  std::string why;
  std::vector<Anchor> a = find_anchors(example_mesh("sofa_03_1k.gltf"), Action::Lie, 0.0, std::nullopt, {}, &why);
  ASSERT_FALSE(a.empty()) << why;
  EXPECT_NEAR(a[0].surface_height, 0.55, 0.05);
  for (const auto& c : a) {
    EXPECT_LT(std::min(angle_diff(c.facing_deg, 90), angle_diff(c.facing_deg, 270)), 10) << c.facing_deg;
    EXPECT_LT(std::abs(c.position.x()), 0.9);  // on the seat, not on an armrest
    EXPECT_LT(std::abs(c.position.z()), 0.45);
  }
}

TEST(Anchors, SofaGivesSeveralSeatsAndBacklessStoolsFaceTheApproach) {
  std::vector<Anchor> sofa = find_anchors(example_mesh("sofa_03_1k.gltf"), Action::Sit, 0.0, std::nullopt);
  ASSERT_GE(sofa.size(), 3u);
  double spread = 0;
  for (const auto& a : sofa) spread = std::max(spread, std::abs(a.position.x() - sofa[0].position.x()));
  EXPECT_GT(spread, 0.4);
  for (const auto& a : sofa) EXPECT_LT(angle_diff(a.facing_deg, 0), 30) << a.facing_deg;  // front is +z

  TriangleMesh box = example_mesh("box_small.obj");  // 0.5 m cube: a backless seat
  std::vector<Anchor> a = find_anchors(box, Action::Sit, 0.0, Eigen::Vector2d(-3, 0));
  ASSERT_EQ(a.size(), 1u);
  EXPECT_LT(angle_diff(a[0].facing_deg, 270), 1) << a[0].facing_deg;  // towards -x, the hint
}

TEST(Anchors, TallOrTinyObjectsHaveNoAnchorAndSayWhy) {
  std::string why;
  EXPECT_TRUE(find_anchors(example_mesh("shelf.obj"), Action::Sit, 0.0, std::nullopt, {}, &why).empty());
  EXPECT_NE(why.find("no near-horizontal surface"), std::string::npos) << why;
  test::TempDir dir;
  test::write_text(dir / "post.obj", test::box_obj(0, 0, 0, 0.1, 0.5, 0.1));
  why.clear();
  EXPECT_TRUE(find_anchors(load_mesh(dir / "post.obj"), Action::Sit, 0.0, std::nullopt, {}, &why).empty());
  EXPECT_NE(why.find("wide enough"), std::string::npos) << why;
}

TEST(Anchors, SceneFileAnchorWinsAndMissingAnchorIsAPlanError) {
  test::TempDir dir;
  test::write_text(dir / "shelf.obj", test::box_obj(-0.5, 0, -0.2, 0.5, 2, 0.2));
  test::write_text(dir / "a.json", R"({"waymark_scene": 1, "objects": [{"name": "shelf", "mesh": "shelf.obj",
      "target": true, "anchor": {"position": [0, 0.5, 0.6], "facing_deg": 45}}]})");
  std::vector<Anchor> a = target_anchors(load_scene(dir / "a.json"));
  ASSERT_EQ(a.size(), 1u);
  EXPECT_EQ(a[0].source, "scene file");
  EXPECT_EQ(a[0].facing_deg, 45);
  test::write_text(dir / "b.json",
                   R"({"waymark_scene": 1, "objects": [{"name": "shelf", "mesh": "shelf.obj", "target": true}]})");
  try {
    target_anchors(load_scene(dir / "b.json"));
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::Plan);
    EXPECT_NE(std::string(e.what()).find("\"shelf\" has no usable anchor"), std::string::npos) << e.what();
  }
}

// ---- Real data: where SAMP's people sat --------------------------------------------------

struct Take {
  std::string name, object;
  TriangleMesh mesh;
  bool lie = false;
  Eigen::Vector3d pelvis;      // at the goal frame
  double facing_deg = 0;       // body forward at the goal frame
  Eigen::Vector2d first_root;  // where the take starts (the approach hint)
};

// Reads the root channels (position, ZXY Euler) of BVH frame `frame` (0-based).
bool bvh_root(const std::filesystem::path& p, int frame, Eigen::Vector3d* pos, Eigen::Matrix3d* rot) {
  std::ifstream in(p);
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("Frame Time", 0) == 0) break;
  for (int i = 0; i <= frame; ++i)
    if (!std::getline(in, line)) return false;
  std::istringstream s(line);
  double v[6];
  for (double& x : v) s >> x;
  *pos = Eigen::Vector3d(v[0], v[1], v[2]);
  const double k = M_PI / 180;
  *rot = (Eigen::AngleAxisd(v[3] * k, Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(v[4] * k, Eigen::Vector3d::UnitX()) * Eigen::AngleAxisd(v[5] * k, Eigen::Vector3d::UnitY()))
             .toRotationMatrix();
  return true;
}

std::vector<Take> samp_takes() {
  std::vector<Take> takes;
  const auto root = test::shared_dir() / "data/samp";
  std::vector<std::filesystem::path> files;
  for (const auto& e : std::filesystem::directory_iterator(root / "motions"))
    if (e.path().extension() == ".json") files.push_back(e.path());
  std::sort(files.begin(), files.end());
  std::map<std::string, TriangleMesh> meshes;
  for (const auto& f : files) {
    nlohmann::json j = nlohmann::json::parse(std::ifstream(f));
    const auto& o = j["object"];
    std::string mesh_rel = o["mesh"].is_null() ? o["proxy_mesh"].get<std::string>() : o["mesh"].get<std::string>();
    if (!meshes.count(mesh_rel)) meshes[mesh_rel] = load_mesh(root / mesh_rel);
    Take t;
    t.name = f.stem().string();
    t.object = o["name"];
    t.lie = t.name.rfind("lie", 0) == 0;
    auto q = o["rotation_wxyz"];
    Eigen::Quaterniond rq(q[0].get<double>(), q[1].get<double>(), q[2].get<double>(), q[3].get<double>());
    auto p = o["position"];
    t.mesh = transformed(meshes[mesh_rel], rq.normalized().toRotationMatrix(), Eigen::Vector3d::Ones(),
                         Eigen::Vector3d(p[0].get<double>(), p[1].get<double>(), p[2].get<double>()));
    Eigen::Matrix3d rot;
    if (!bvh_root(root / "motions" / (t.name + ".bvh"), j["goal_frame"].get<int>(), &t.pelvis, &rot)) continue;
    Eigen::Vector3d fwd = rot * Eigen::Vector3d::UnitZ();
    t.facing_deg = facing_deg_of(Eigen::Vector2d(fwd.x(), fwd.z()).normalized());
    Eigen::Vector3d p0;
    bvh_root(root / "motions" / (t.name + ".bvh"), 0, &p0, &rot);
    t.first_root = Eigen::Vector2d(p0.x(), p0.z());
    takes.push_back(std::move(t));
  }
  return takes;
}

TEST(Anchors, MatchWhereSampPeopleReallySat) {
  if (!test::have_shared()) GTEST_SKIP() << "../shared/data is absent";
  std::vector<Take> takes = samp_takes();
  ASSERT_GE(takes.size(), 70u);
  std::map<std::string, std::vector<double>> horiz, vert, facing;
  int with_anchor = 0;
  for (const Take& t : takes) {
    std::vector<Anchor> a = find_anchors(t.mesh, t.lie ? Action::Lie : Action::Sit, 0.0, t.first_root);
    if (a.empty()) continue;
    ++with_anchor;
    const Anchor* best = &a[0];
    auto hd = [&](const Anchor& x) { return std::hypot(x.position.x() - t.pelvis.x(), x.position.z() - t.pelvis.z()); };
    for (const auto& x : a)
      if (hd(x) < hd(*best)) best = &x;
    if (getenv("WAYMARK_DEBUG_ANCHORS"))
      std::printf("%s pelvis %.2f %.2f %.2f best %.2f %.2f %.2f n=%zu\n", t.name.c_str(), t.pelvis.x(), t.pelvis.y(),
                  t.pelvis.z(), best->position.x(), best->position.y(), best->position.z(), a.size());
    horiz[t.object].push_back(hd(*best));
    vert[t.object].push_back(std::abs(best->position.y() - t.pelvis.y()));
    facing[t.object].push_back(angle_diff(best->facing_deg, t.facing_deg));
  }
  EXPECT_EQ(with_anchor, static_cast<int>(takes.size())) << "every SAMP object offers an anchor";
  auto median = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
  };
  for (const auto& [obj, h] : horiz) {
    const double mh = median(h), mv = median(vert[obj]), mf = median(facing[obj]);
    std::printf("  %-11s takes %2zu  median horizontal %.3f m  vertical %.3f m  facing %.1f deg\n", obj.c_str(),
                h.size(), mh, mv, mf);
    EXPECT_LT(mh, 0.20) << obj;
    EXPECT_LT(mv, 0.08) << obj;
    if (obj == "armchair" || obj == "chair_mo" || obj == "sofa") {
      EXPECT_LT(mf, 25) << obj;
    }
  }
}

}  // namespace
}  // namespace waymark
