#include "collision/penetration.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>
#include <random>

#include "collision/body.h"
#include "collision/cgal_index.h"
#include "collision/embree_index.h"
#include "core/error.h"
#include "motion/dataset.h"
#include "motion/rotation.h"
#include "planning/route.h"
#include "scene/mesh_io.h"
#include "scene/scene.h"
#include "test_util.h"

namespace waymark {
namespace {

// A standing T-pose walking along +z (4 cm per frame) at x.
MotionClip walk(int frames, double x) {
  MotionClip c;
  c.skeleton = default_adult_skeleton();
  c.fps = 30;
  for (int f = 0; f < frames; ++f) {
    PoseFrame p;
    for (auto& r : p.local) r.setIdentity();
    p.root = Eigen::Vector3d(x, 0.93, 0.04 * f);
    c.frames.push_back(p);
  }
  return c;
}

Scene box_scene(const test::TempDir& dir, const std::string& extra = "") {
  test::write_text(dir / "box.obj", test::box_obj(-0.5, 0.0, 1.5, 0.5, 1.0, 2.5));
  test::write_text(dir / "s.json",
                   R"({"waymark_scene": 1, "objects": [{"name": "box", "mesh": "box.obj"})" + extra + "]}");
  return load_scene(dir / "s.json");
}

TEST(Penetration, WalkingThroughABoxFlagsExactlyTheFramesInside) {
  test::TempDir dir;
  Scene scene = box_scene(dir);
  SceneIndex index = build_scene_index(scene, 0.05, 2);
  ASSERT_EQ(index.objects[0].method, InsideMethod::FirstHitRays);
  MotionClip clip = walk(100, 0.0);
  BodyProxy body = build_body_proxy(clip.skeleton);
  PenetrationReport rep = check_penetration(index, clip, body, {}, 2);
  ASSERT_EQ(rep.frames.size(), 100u);
  // Independently: transform the same surface points and test them against the box.
  std::vector<GlobalPose> poses = forward_kinematics(clip);
  std::vector<Eigen::Vector3d> pts;
  int flagged = 0, mismatched_frames = 0;
  std::size_t total_diff = 0;
  for (std::size_t t = 0; t < poses.size(); ++t) {
    body.place_points(poses[t], pts);
    std::size_t in = 0;
    double depth = 0;
    for (const auto& p : pts) {
      const bool inside = p.x() > -0.5 && p.x() < 0.5 && p.y() > 0 && p.y() < 1.0 && p.z() > 1.5 && p.z() < 2.5;
      in += inside;
      if (inside)
        depth = std::max(depth, std::min({p.x() + 0.5, 0.5 - p.x(), p.y(), 1.0 - p.y(), p.z() - 1.5, 2.5 - p.z()}));
    }
    EXPECT_NEAR(rep.frames[t].max_depth_cm, depth * 100.0, 1e-4) << "frame " << t;
    const std::size_t got = static_cast<std::size_t>(std::lround(rep.frames[t].ratio * pts.size()));
    flagged += in > 0;
    mismatched_frames += (in > 0) != (rep.frames[t].ratio > 0);
    total_diff += got > in ? got - in : in - got;
  }
  EXPECT_GT(flagged, 20);
  EXPECT_EQ(mismatched_frames, 0);
  // Point counts agree too, up to single points within float rounding of a face.
  EXPECT_LE(total_diff, 5u);
  EXPECT_GT(rep.summary.max_depth_cm, 20.0);  // the torso passes through the middle
  EXPECT_GT(rep.summary.max_volume_cm3, 10000.0);
  EXPECT_NEAR(rep.summary.pct_frames_above_0, flagged, 1e-9);  // 100 frames: % = count
}

// A proxy without volumes (generate's seated-feet judgement) has the same surface points and
// gives the same per-frame ratios; asking it for volumes is a clear error.
TEST(Penetration, AProxyWithoutVolumesGivesTheSameRatios) {
  test::TempDir dir;
  Scene scene = box_scene(dir);
  const SceneIndex index = build_scene_index(scene, 0.05, 2);
  const MotionClip clip = walk(100, 0.0);
  const BodyProxy full = build_body_proxy(clip.skeleton, {}, 1024);
  const BodyProxy light = build_body_proxy(clip.skeleton, {}, 1024, false);
  EXPECT_TRUE(light.tets.empty());
  EXPECT_EQ(light.points, full.points);
  PenetrationOptions po;
  po.depth = po.volume = po.contacts = false;
  po.threads = 2;
  const PenetrationReport a = check_penetration(index, clip, full, {}, po), b = check_penetration(index, clip, light, {}, po);
  ASSERT_EQ(a.frames.size(), b.frames.size());
  int hit = 0;
  for (std::size_t t = 0; t < a.frames.size(); ++t) {
    EXPECT_EQ(a.frames[t].ratio, b.frames[t].ratio) << t;
    hit += a.frames[t].ratio > 0;
  }
  EXPECT_GT(hit, 10);
  EXPECT_THROW(check_penetration(index, clip, light, {}, 2), Error);
}

// The task's target is not an obstacle: its frames count as target penetration, beyond
// contact only deeper than 3 cm; without a target the same frames are obstacle frames.
TEST(Penetration, TheTargetIsNoObstacleAndCountsBeyondContactOnly) {
  test::TempDir dir;
  Scene scene = box_scene(dir);
  const SceneIndex index = build_scene_index(scene, 0.05, 2);
  const MotionClip clip = walk(100, 0.0);
  const BodyProxy body = build_body_proxy(clip.skeleton, {}, 1024);
  const PenetrationReport none = check_penetration(index, clip, body, {}, 2);
  const PenetrationReport target = check_penetration(index, clip, body, {}, 2, 0);
  ASSERT_GT(none.summary.pct_frames_above_0, 10.0);
  EXPECT_EQ(none.summary.pct_frames_obstacle, none.summary.pct_frames_above_0);
  EXPECT_EQ(none.summary.pct_frames_target_beyond_contact, 0.0);
  EXPECT_EQ(target.summary.pct_frames_obstacle, 0.0);
  EXPECT_EQ(target.summary.pct_frames_above_0, none.summary.pct_frames_above_0);
  // One object: the depth into the target is the frame's depth.
  int beyond = 0, touching = 0;
  for (const auto& f : target.frames) {
    EXPECT_NEAR(f.target_depth_cm, f.max_depth_cm, 1e-9);
    beyond += f.target_depth_cm > kTargetContactCm;
    touching += f.ratio > 0 && f.target_depth_cm <= kTargetContactCm;
  }
  EXPECT_GT(touching, 0);  // entering and leaving: inside, but not deeper than contact
  EXPECT_NEAR(target.summary.pct_frames_target_beyond_contact, beyond, 1e-9);  // 100 frames
  EXPECT_LT(target.summary.pct_frames_target_beyond_contact, target.summary.pct_frames_above_0);
}

TEST(Penetration, WalkingBesideABoxFlagsNone) {
  test::TempDir dir;
  Scene scene = box_scene(dir);
  SceneIndex index = build_scene_index(scene, 0.05, 2);
  MotionClip clip = walk(100, 1.5);  // arms reach 0.79 m: 0.21 m of clearance
  PenetrationReport rep = check_penetration(index, clip, build_body_proxy(clip.skeleton), {}, 1);
  EXPECT_EQ(rep.summary.pct_frames_above_0, 0.0);
  EXPECT_EQ(rep.summary.max_depth_cm, 0.0);
  EXPECT_EQ(rep.summary.max_volume_cm3, 0.0);
}

// A room's floor slab (its top 1 cm above the floor) is the floor, not an obstacle: feet
// whose lowest joint dips 3 cm below the floor height sit inside the slab, yet no frame
// penetrates; they are reported as below the floor instead. A crate on the same floor still
// counts.
TEST(Penetration, TheFloorIsNotAnObstacleAndFeetBelowItAreReportedApart) {
  test::TempDir dir;
  test::write_text(dir / "slab.obj", test::box_obj(-3.0, -0.1, -3.0, 3.0, 0.01, 6.0));
  test::write_text(dir / "crate.obj", test::box_obj(-0.4, 0.0, 2.0, 0.4, 0.5, 2.4));
  test::write_text(dir / "s.json", R"({"waymark_scene": 1, "objects": [{"name": "room", "mesh": "slab.obj"}]})");
  test::write_text(dir / "c.json", R"({"waymark_scene": 1, "objects": [{"name": "room", "mesh": "slab.obj"},
      {"name": "crate", "mesh": "crate.obj"}]})");
  MotionClip clip = walk(60, 0.0);
  const BodyProxy body = build_body_proxy(clip.skeleton);
  // The lowest joint at frame 0 (every frame is the same pose) put 3 cm below y = 0: the
  // capsules around it reach deeper still, into the slab.
  const GlobalPose p0 = forward_kinematics(clip.skeleton, clip.frames[0]);
  double lowest = 1e9;
  for (const Eigen::Vector3d& p : p0.position) lowest = std::min(lowest, p.y());
  for (auto& f : clip.frames) f.root.y() -= lowest + 0.03;
  const SceneIndex room = build_scene_index(load_scene(dir / "s.json"), 0.05, 2);
  const PenetrationReport rep = check_penetration(room, clip, body, {}, 2);
  EXPECT_EQ(rep.summary.pct_frames_above_0, 0.0);
  EXPECT_EQ(rep.summary.max_depth_cm, 0.0);
  EXPECT_NEAR(rep.summary.pct_frames_below_floor, 100.0, 1e-9);
  EXPECT_NEAR(rep.summary.max_below_floor_cm, 3.0, 1e-6);
  EXPECT_NEAR(rep.frames[7].below_floor_cm, 3.0, 1e-6);
  // The crate (bottom on the floor) is an obstacle down to the floor: the frames whose feet
  // walk through it penetrate, the slab still not.
  const SceneIndex with_crate = build_scene_index(load_scene(dir / "c.json"), 0.05, 2);
  const PenetrationReport rc = check_penetration(with_crate, clip, body, {}, 2);
  EXPECT_GT(rc.summary.pct_frames_above_0, 10.0);
  EXPECT_EQ(rc.summary.object_pct_frames[0], 0.0);
  EXPECT_GT(rc.summary.object_pct_frames[1], 10.0);
}

// One voxelization per `generate`: the collision index takes its grid from the planning
// map's voxels and answers exactly as an index that voxelized the scene itself.
TEST(Penetration, IndexFromThePlanningVoxelsAnswersAsItsOwn) {
  const Scene scene = load_scene(test::source_dir() / "examples/cluttered_room/scene.json");
  PlanOptions po;
  po.threads = 2;
  const PlanningMap map = build_planning_map(scene, po, nullptr);
  const SceneIndex own = build_scene_index(scene, po.voxel, 2);
  const SceneIndex shared = build_scene_index(scene, po.voxel, 2, &map.occupancy);
  // The same grid, cropped from the planning voxels instead of voxelized again.
  EXPECT_TRUE(shared.reused_scene_voxels);
  EXPECT_FALSE(own.reused_scene_voxels);
  EXPECT_EQ(shared.grid.origin, own.grid.origin);
  EXPECT_EQ(shared.grid.size(), own.grid.size());
  // Cells may differ on faces lying exactly on a voxel plane (the two grids' corners are
  // rounded differently); both are conservative, so the verdicts agree.
  std::size_t differ = 0;
  for (std::size_t i = 0; i < own.voxel.size(); ++i) differ += own.voxel[i] != shared.voxel[i];
  EXPECT_LT(differ, own.voxel.size() / 100);
  EXPECT_LT(shared.grid.size(), map.occupancy.geom.size());
  Aabb3 box = scene.box();
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  int inside = 0;
  for (int i = 0; i < 40000; ++i) {
    const Eigen::Array3d lo = box.min.array() - 0.1, size = (box.max - box.min).array() + 0.2;
    const Eigen::Vector3d p = lo + size * Eigen::Array3d(u(rng), u(rng), u(rng));
    const int a = own.inside(p);
    ASSERT_EQ(a, shared.inside(p)) << p.transpose();
    inside += a >= 0;
  }
  EXPECT_GT(inside, 1000);  // the sample reaches into the furniture
  // The whole check gives the same report.
  MotionClip clip = walk(120, 0.3);
  for (auto& f : clip.frames) f.root += Eigen::Vector3d(0.0, 0.0, box.min.z());  // across the room
  const BodyProxy body = build_body_proxy(clip.skeleton, {}, 1024);
  const PenetrationReport ra = check_penetration(own, clip, body, {}, 2);
  const PenetrationReport rb = check_penetration(shared, clip, body, {}, 2);
  int touching = 0;
  for (std::size_t t = 0; t < ra.frames.size(); ++t) {
    EXPECT_EQ(ra.frames[t].ratio, rb.frames[t].ratio) << t;
    EXPECT_EQ(ra.frames[t].max_depth_cm, rb.frames[t].max_depth_cm) << t;
    touching += ra.frames[t].ratio > 0;
  }
  EXPECT_GT(touching, 0);
}

TEST(Penetration, IndexVoxelizesItselfWhenAnObjectReachesBelowTheFloor) {
  test::TempDir dir;
  test::write_text(dir / "slab.obj", test::box_obj(-2.0, -0.2, -2.0, 2.0, 0.0, 2.0));
  test::write_text(dir / "box.obj", test::box_obj(-0.5, 0.0, 1.5, 0.5, 0.45, 2.5));
  test::write_text(dir / "s.json", R"({"waymark_scene": 1, "start": {"position": [0, -1.5]}, "objects": [
      {"name": "slab", "mesh": "slab.obj"}, {"name": "box", "mesh": "box.obj", "target": true}]})");
  const Scene scene = load_scene(dir / "s.json");
  PlanOptions po;
  const PlanningMap map = build_planning_map(scene, po, nullptr);
  const SceneIndex shared = build_scene_index(scene, po.voxel, 2, &map.occupancy);
  EXPECT_FALSE(shared.reused_scene_voxels);  // the planning voxels start on the floor
  EXPECT_LT(shared.grid.origin.y(), -0.2);   // its own grid, under the slab
  EXPECT_EQ(shared.inside(Eigen::Vector3d(1.0, -0.1, 0.0)), 0);
}

TEST(InsideTests, EmbreeAndPseudoNormalAgreeWithCgalSideOfOnClosedMeshes) {
  test::TempDir dir;
  test::write_text(dir / "chair.obj", test::read_text(test::source_dir() / "examples/meshes/armchair.obj"));
  test::write_text(dir / "s.json", R"({"waymark_scene": 1, "objects": [
      {"name": "chair", "mesh": "chair.obj", "rotation_deg": [10, 33, 5]},
      {"name": "box", "mesh": "chair.obj", "position": [2, 0, 0], "rotation_deg": [0, -71, 0], "scale": [1, 0.7, 1.3]}]})");
  Scene scene = load_scene(dir / "s.json");
  SceneIndex index = build_scene_index(scene, 0.05, 2);
  for (const auto& o : index.objects) ASSERT_EQ(o.method, InsideMethod::FirstHitRays) << o.why;
  std::mt19937 rng(9);
  std::uniform_real_distribution<double> u(0, 1);
  std::normal_distribution<double> n(0, 0.002);
  std::size_t tested = 0, embree_ok = 0, pseudo_ok = 0, grid_ok = 0;
  for (std::size_t o = 0; o < scene.objects.size(); ++o) {
    const auto& obj = scene.objects[o];
    std::vector<Eigen::Vector3d> pts;
    for (int i = 0; i < 20000; ++i)
      pts.push_back(obj.box.min + (obj.box.max - obj.box.min).cwiseProduct(Eigen::Vector3d(u(rng), u(rng), u(rng))));
    // Near vertices and edge midpoints: the hard cases for rays and normals.
    for (const auto& f : obj.world.faces)
      for (int k = 0; k < 3; ++k) {
        const auto& a = obj.world.vertices[static_cast<std::size_t>(f[static_cast<std::size_t>(k)])];
        const auto& b = obj.world.vertices[static_cast<std::size_t>(f[static_cast<std::size_t>((k + 1) % 3)])];
        for (int r = 0; r < 20; ++r) {
          pts.push_back(a + Eigen::Vector3d(n(rng), n(rng), n(rng)));
          pts.push_back(0.5 * (a + b) + Eigen::Vector3d(n(rng), n(rng), n(rng)));
        }
      }
    for (const auto& p : pts) {
      const bool ref = index.cgal->inside_exact(static_cast<int>(o), p);
      ++tested;
      embree_ok += (index.embree->inside_object(p) == static_cast<int>(o)) == ref;
      pseudo_ok += index.cgal->inside_pseudo_normal(static_cast<int>(o), p) == ref;
      grid_ok += (index.inside(p) == static_cast<int>(o)) == ref;
    }
  }
  const double e = static_cast<double>(embree_ok) / tested, ps = static_cast<double>(pseudo_ok) / tested,
               g = static_cast<double>(grid_ok) / tested;
  std::printf("  %zu points: Embree 3-ray vote %.5f, pseudo-normal %.5f, grid + exact %.5f agreement\n", tested, e, ps,
              g);
  EXPECT_GE(e, 0.999);
  EXPECT_GE(ps, 0.999);
  EXPECT_GE(g, 0.999);
}

TEST(BodyProxy, HasTheRequestedPointsOnTheSurfaceAndAPlausibleVolume) {
  MotionClip clip = walk(1, 0.0);
  BodyProxy body = build_body_proxy(clip.skeleton, {}, 2048);
  EXPECT_EQ(body.points.size(), 2048u);
  EXPECT_EQ(body.capsules.size(), 26u);
  // An adult of 1.75 m is about 0.07 m³; capsules overlap at the joints.
  EXPECT_GT(body.volume_m3, 0.04);
  EXPECT_LT(body.volume_m3, 0.12);
  // Every point lies on its capsule's surface.
  for (std::size_t i = 0; i < body.points.size(); ++i) {
    const Capsule& c = body.capsules[static_cast<std::size_t>(body.point_capsule[i])];
    const Eigen::Vector3d ab = c.b - c.a;
    const double t = std::clamp((body.points[i] - c.a).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
    EXPECT_NEAR((body.points[i] - (c.a + t * ab)).norm(), c.radius, 1e-9);
  }
  BodyProxy again = build_body_proxy(clip.skeleton, {}, 2048);
  EXPECT_EQ(again.points, body.points);
  BodyShape tall;
  tall.height = 2.0;
  EXPECT_GT(build_body_proxy(clip.skeleton, tall, 100).volume_m3, body.volume_m3);
}

TEST(Penetration, SampSittingTakesTouchTheirObjectsALittle) {
  if (!test::have_shared()) GTEST_SKIP() << "../shared/data is absent";
  const auto samp = test::shared_dir() / "data/samp";
  for (const char* name : {"chair_mo001", "sofa002", "table001"}) {
    SCOPED_TRACE(name);
    Take take = read_take(samp / "motions" / (std::string(name) + ".bvh"));
    ASSERT_TRUE(take.object.has_value());
    test::TempDir dir;
    nlohmann::json scene = {
        {"waymark_scene", 1},
        {"objects",
         {{{"name", take.object->name},
           {"mesh", take.object->mesh.string()},
           {"position", {take.object->position.x(), take.object->position.y(), take.object->position.z()}},
           {"rotation_wxyz",
            {take.object->rotation.w(), take.object->rotation.x(), take.object->rotation.y(),
             take.object->rotation.z()}}}}}};
    test::write_text(dir / "s.json", scene.dump());
    Scene s = load_scene(dir / "s.json");
    SceneIndex index = build_scene_index(s, 0.05, 2);
    PenetrationReport rep = check_penetration(index, take.clip, build_body_proxy(take.clip.skeleton), take.actions, 2);
    double sit_sum = 0, walk_sum = 0;
    std::size_t sit_n = 0, walk_n = 0;
    for (std::size_t t = 0; t < rep.frames.size(); ++t) {
      if (take.actions[t][kSit] > 0.9) {
        sit_sum += rep.frames[t].ratio;
        ++sit_n;
      } else if (take.actions[t][kWalk] > 0.9) {
        walk_sum += rep.frames[t].ratio;
        ++walk_n;
      }
    }
    const double sit = sit_sum / std::max<std::size_t>(1, sit_n), walking = walk_sum / std::max<std::size_t>(1, walk_n);
    std::printf(
        "  %-12s sitting mean ratio %.4f (%zu frames), walking %.4f (%zu), penetrating frames %.1f %%, max depth %.1f "
        "cm\n",
        name, sit, sit_n, walking, walk_n, rep.summary.pct_frames_above_0, rep.summary.max_depth_cm);
    EXPECT_GT(sit, 0.0005);  // the seated body touches the seat
    EXPECT_LT(sit, 0.15);    // but only a small part of it is inside
    EXPECT_LT(walking, sit);
  }
}

}  // namespace
}  // namespace waymark

#include "collision/pseudo_normal.h"

namespace waymark {
namespace {

TEST(PseudoNormal, ClosestPointFeaturesOnAHandComputedTriangle) {
  const Eigen::Vector3d a(0, 0, 0), b(1, 0, 0), c(0, 1, 0);
  TriangleFeature f;
  EXPECT_LT((closest_point_on_triangle({0.2, 0.2, 1}, a, b, c, &f) - Eigen::Vector3d(0.2, 0.2, 0)).norm(), 1e-12);
  EXPECT_EQ(f, TriangleFeature::Face);
  EXPECT_LT((closest_point_on_triangle({-1, -1, 0}, a, b, c, &f) - a).norm(), 1e-12);
  EXPECT_EQ(f, TriangleFeature::Vertex0);
  EXPECT_LT((closest_point_on_triangle({2, -0.5, 0}, a, b, c, &f) - b).norm(), 1e-12);
  EXPECT_EQ(f, TriangleFeature::Vertex1);
  EXPECT_LT((closest_point_on_triangle({0.5, -1, 0}, a, b, c, &f) - Eigen::Vector3d(0.5, 0, 0)).norm(), 1e-12);
  EXPECT_EQ(f, TriangleFeature::Edge01);
  EXPECT_LT((closest_point_on_triangle({1, 1, 0}, a, b, c, &f) - Eigen::Vector3d(0.5, 0.5, 0)).norm(), 1e-12);
  EXPECT_EQ(f, TriangleFeature::Edge12);
  EXPECT_LT((closest_point_on_triangle({-1, 0.5, 0.3}, a, b, c, &f) - Eigen::Vector3d(0, 0.5, 0)).norm(), 1e-12);
  EXPECT_EQ(f, TriangleFeature::Edge20);
  // On a unit cube, the pseudo-normal of a corner points diagonally outwards.
  test::TempDir dir;
  test::write_text(dir / "c.obj", test::box_obj(0, 0, 0, 1, 1, 1));
  TriangleMesh cube = load_mesh(dir / "c.obj");
  PseudoNormals pn(cube);
  for (std::size_t face = 0; face < cube.faces.size(); ++face)
    for (auto feat : {TriangleFeature::Vertex0, TriangleFeature::Edge01, TriangleFeature::Face}) {
      const Eigen::Vector3d n = pn.at(face, feat);
      const Eigen::Vector3d centre_to =
          cube.vertices[static_cast<std::size_t>(cube.faces[face][0])] - Eigen::Vector3d(0.5, 0.5, 0.5);
      if (feat == TriangleFeature::Vertex0) {
        EXPECT_GT(n.normalized().dot(centre_to.normalized()), 0.99);
      }
      EXPECT_GT(n.dot(centre_to), 0);
    }
}

}  // namespace
}  // namespace waymark
