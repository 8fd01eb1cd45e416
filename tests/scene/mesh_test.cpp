#include <gtest/gtest.h>

#include "core/error.h"
#include "scene/mesh_checks.h"
#include "scene/mesh_layer.h"
#include "scene/mesh_io.h"
#include "test_util.h"

namespace waymark {
namespace {
using test::TempDir;

// The unit cube in four text formats, with per-face (unwelded) vertices in STL.
void write_cube_formats(const TempDir& dir) {
  test::write_text(dir / "cube.obj", test::box_obj(0, 0, 0, 1, 1, 1));
  TriangleMesh m = load_mesh(dir / "cube.obj");
  std::ostringstream off, ply, stl;
  off << "OFF\n" << m.vertices.size() << " " << m.faces.size() << " 0\n";
  ply << "ply\nformat ascii 1.0\nelement vertex " << m.vertices.size()
      << "\nproperty float x\nproperty float y\nproperty float z\nelement face " << m.faces.size()
      << "\nproperty list uchar int vertex_indices\nend_header\n";
  stl << "solid cube\n";
  for (const auto& v : m.vertices) {
    off << v.x() << " " << v.y() << " " << v.z() << "\n";
    ply << v.x() << " " << v.y() << " " << v.z() << "\n";
  }
  for (const auto& f : m.faces) {
    off << "3 " << f[0] << " " << f[1] << " " << f[2] << "\n";
    ply << "3 " << f[0] << " " << f[1] << " " << f[2] << "\n";
    stl << "facet normal 0 0 0\nouter loop\n";
    for (int i : f)
      stl << "vertex " << m.vertices[i].x() << " " << m.vertices[i].y() << " " << m.vertices[i].z() << "\n";
    stl << "endloop\nendfacet\n";
  }
  stl << "endsolid cube\n";
  test::write_text(dir / "cube.off", off.str());
  test::write_text(dir / "cube.ply", ply.str());
  test::write_text(dir / "cube.stl", stl.str());
}

TEST(MeshIo, ObjOffPlyStlGiveTheSameClosedCube) {
  TempDir dir;
  write_cube_formats(dir);
  for (const char* name : {"cube.obj", "cube.off", "cube.ply", "cube.stl"}) {
    SCOPED_TRACE(name);
    TriangleMesh m = load_mesh(dir / name);
    EXPECT_EQ(m.faces.size(), 12u);
    EXPECT_EQ(m.vertices.size(), 8u);  // welded
    Aabb3 b = bounds(m);
    EXPECT_NEAR((b.min - Eigen::Vector3d::Zero()).norm(), 0, 1e-6);
    EXPECT_NEAR((b.max - Eigen::Vector3d::Ones()).norm(), 0, 1e-6);
    MeshChecks c = check_mesh(m);
    EXPECT_TRUE(c.closed);
    EXPECT_TRUE(c.solid());
    EXPECT_NEAR(c.volume_m3, 1.0, 1e-6);
  }
}

TEST(MeshIo, GltfLoadsThroughAssimpWithoutItsTextures) {
  TriangleMesh m = load_mesh(test::source_dir() / "examples/meshes/sofa_03_1k.gltf");
  EXPECT_EQ(m.faces.size(), 8004u);
  Aabb3 b = bounds(m);
  // Poly Haven lists sofa_03 as 2.73 × 1.12 × 0.93 m.
  EXPECT_NEAR(b.max.x() - b.min.x(), 2.73, 0.01);
  EXPECT_NEAR(b.max.y() - b.min.y(), 1.12, 0.01);
  EXPECT_NEAR(b.max.z() - b.min.z(), 0.93, 0.01);
}

TEST(MeshIo, ErrorsNameTheFileAndTheProblem) {
  TempDir dir;
  auto message = [](const std::filesystem::path& p) {
    try {
      load_mesh(p);
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(message(dir / "missing.obj").find("missing.obj: mesh file not found"), std::string::npos);
  test::write_text(dir / "empty.obj", "");
  EXPECT_NE(message(dir / "empty.obj").find("empty.obj: mesh file is empty"), std::string::npos);
  test::write_text(dir / "novert.obj", "# nothing\n");
  EXPECT_NE(message(dir / "novert.obj").find("novert.obj"), std::string::npos);
  test::write_text(dir / "nan.obj", "v 0 0 0\nv 1 0 0\nv nan 1 0\nf 1 2 3\n");
  EXPECT_NE(message(dir / "nan.obj").find("nan.obj"), std::string::npos);
  test::write_text(dir / "x.dae", "x");
  EXPECT_NE(message(dir / "x.dae").find("unsupported mesh format"), std::string::npos);
  test::write_text(dir / "garbage.glb", "not a glb at all");
  EXPECT_NE(message(dir / "garbage.glb").find("garbage.glb: cannot parse"), std::string::npos);
}

TEST(MeshChecks, OpenFlippedSelfIntersectingAndDegenerateMeshesAreReported) {
  TempDir dir;
  test::write_text(dir / "cube.obj", test::box_obj(0, 0, 0, 1, 1, 1));
  const TriangleMesh cube = load_mesh(dir / "cube.obj");

  TriangleMesh open = cube;
  open.faces.pop_back();
  MeshChecks c = check_mesh(open);
  EXPECT_FALSE(c.closed);
  EXPECT_EQ(c.boundary_edges, 3u);
  EXPECT_FALSE(c.solid());

  TriangleMesh flipped = cube;
  std::swap(flipped.faces[0][1], flipped.faces[0][2]);
  c = check_mesh(flipped);
  EXPECT_FALSE(c.consistently_oriented);
  EXPECT_FALSE(c.solid());

  TriangleMesh inward = cube;
  for (auto& f : inward.faces) std::swap(f[1], f[2]);
  c = check_mesh(inward);
  EXPECT_TRUE(c.closed);
  EXPECT_TRUE(c.consistently_oriented);
  EXPECT_FALSE(c.outward_oriented);

  // Two overlapping cubes in one mesh: closed components that intersect each other.
  TriangleMesh two = cube;
  for (const auto& v : cube.vertices) two.vertices.push_back(v + Eigen::Vector3d(0.5, 0.5, 0.5));
  for (const auto& f : cube.faces) two.faces.push_back({f[0] + 8, f[1] + 8, f[2] + 8});
  c = check_mesh(two);
  EXPECT_TRUE(c.self_intersecting);
  EXPECT_EQ(c.components, 2u);
  EXPECT_FALSE(c.solid());

  TriangleMesh degenerate = cube;
  degenerate.vertices.push_back({2, 0, 0});
  degenerate.vertices.push_back({3, 0, 0});
  degenerate.vertices.push_back({4, 0, 0});
  degenerate.faces.push_back({8, 9, 10});
  c = check_mesh(degenerate);
  EXPECT_EQ(c.degenerate_faces, 1u);

  EXPECT_TRUE(check_mesh(cube).solid());
  EXPECT_EQ(check_mesh(cube).summary(), "closed, oriented outward, no self-intersections");
}

TEST(Mesh, WeldMergesOnlyIdenticalPositions) {
  TriangleMesh m;
  m.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {0, 1, 1e-12}};
  m.faces = {{0, 1, 2}, {3, 4, 5}, {0, 1, 6}};
  TriangleMesh w = HalfedgeMesh::from_soup(m).triangles();
  EXPECT_EQ(w.vertices.size(), 5u);
  EXPECT_EQ(w.faces.size(), 3u);
  EXPECT_EQ(w.faces[1][0], 1);
  EXPECT_EQ(w.faces[1][2], 2);
}

}  // namespace
}  // namespace waymark

// GLB, glTF and (ASCII) FBX files made by assimp's own exporter from an OBJ box: the loader
// must read the same closed box back. (assimp 5.2's binary FBX exporter writes files its own
// importer rejects, so the test uses ASCII FBX.)

#include <assimp/Exporter.hpp>
#include <assimp/Importer.hpp>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

namespace waymark {
namespace {

TEST(MeshIo, GlbAndFbxLoadThroughAssimp) {
  test::TempDir dir;
  test::write_text(dir / "cube.obj", test::box_obj(0, 0, 0, 2, 1, 1));
  Assimp::Importer importer;
  const aiScene* scene = importer.ReadFile((dir / "cube.obj").string(), aiProcess_Triangulate);
  ASSERT_NE(scene, nullptr);
  Assimp::Exporter exporter;
  struct Format {
    const char* id;
    const char* file;
  };
  for (const Format& f : {Format{"glb2", "cube.glb"}, Format{"fbxa", "cube.fbx"}, Format{"gltf2", "cube.gltf"}}) {
    SCOPED_TRACE(f.file);
    ASSERT_EQ(exporter.Export(scene, f.id, (dir / f.file).string()), AI_SUCCESS) << exporter.GetErrorString();
    TriangleMesh m = load_mesh(dir / f.file);
    EXPECT_EQ(m.faces.size(), 12u);
    Aabb3 b = bounds(m);
    const Eigen::Vector3d size = b.max - b.min;
    // FBX may carry a unit scale (cm); the proportions must survive either way.
    EXPECT_NEAR(size.x() / size.y(), 2.0, 1e-5);
    EXPECT_NEAR(size.z() / size.y(), 1.0, 1e-5);
    EXPECT_TRUE(check_mesh(m).closed);
  }
}

}  // namespace
}  // namespace waymark
