// The project's own OBJ / OFF / PLY / STL readers: binary variants, index forms, and the
// malformed files that must end in a clear Error (several of them found by fuzz/fuzz_mesh).
#include <gtest/gtest.h>

#include <cstring>

#include "core/error.h"
#include "scene/mesh_checks.h"
#include "scene/mesh_io.h"
#include "test_util.h"

namespace waymark {
namespace {
using test::TempDir;

const double kV[4][3] = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
const int kF[4][3] = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};

template <typename T>
void put(std::string& s, T v, bool big_endian) {
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  if (big_endian) std::reverse(b, b + sizeof(T));
  s.append(b, sizeof(T));
}

std::string binary_ply(bool big_endian) {
  std::string s = std::string("ply\nformat ") + (big_endian ? "binary_big_endian" : "binary_little_endian") +
                  " 1.0\ncomment made by a test\nelement vertex 4\nproperty double x\nproperty double y\n"
                  "property double z\nproperty uchar red\nelement face 4\nproperty list uchar uint vertex_indices\n"
                  "element extra 2\nproperty list uchar float weights\nend_header\n";
  for (const auto& v : kV) {
    for (double c : v) put(s, c, big_endian);
    put<std::uint8_t>(s, 200, big_endian);
  }
  for (const auto& f : kF) {
    put<std::uint8_t>(s, 3, big_endian);
    for (int i : f) put<std::uint32_t>(s, static_cast<std::uint32_t>(i), big_endian);
  }
  for (int e = 0; e < 2; ++e) {
    put<std::uint8_t>(s, 1, big_endian);
    put<float>(s, 0.5f, big_endian);
  }
  return s;
}

std::string binary_stl() {
  std::string s(80, ' ');
  put<std::uint32_t>(s, 4, false);
  for (const auto& f : kF) {
    for (int k = 0; k < 3; ++k) put<float>(s, 0.f, false);
    for (int i : f)
      for (double c : kV[i]) put<float>(s, static_cast<float>(c), false);
    put<std::uint16_t>(s, 0, false);
  }
  return s;
}

void expect_tetrahedron(const TriangleMesh& m, const std::string& what) {
  EXPECT_EQ(m.vertices.size(), 4u) << what;
  EXPECT_EQ(m.faces.size(), 4u) << what;
}

TEST(MeshReaders, BinaryPlyBothEndiannessesAndBinaryStl) {
  TempDir dir;
  test::write_text(dir / "le.ply", binary_ply(false));
  test::write_text(dir / "be.ply", binary_ply(true));
  test::write_text(dir / "t.stl", binary_stl());
  for (const char* f : {"le.ply", "be.ply", "t.stl"}) {
    const TriangleMesh m = load_mesh(dir / f);
    expect_tetrahedron(m, f);
    Eigen::Vector3d hi = Eigen::Vector3d::Zero();
    for (const auto& v : m.vertices) hi = hi.cwiseMax(v);
    EXPECT_EQ(hi, Eigen::Vector3d(1, 1, 1)) << f;
  }
}

TEST(MeshReaders, ObjIndexFormsNegativeIndicesAndPolygons) {
  TempDir dir;
  // A unit square as one quad with v/vt/vn indices, and a triangle with negative indices.
  test::write_text(dir / "q.obj",
                   "# comment\nv 0 0 0\nv 1 0 0\nv 1 0 1\nv 0 0 1\nvt 0 0\nvn 0 1 0\n"
                   "f 1/1/1 2/1/1 3//1 4\nv 0 1 0\nf -1 -4 -5\ng group\nusemtl x\n");
  const TriangleMesh m = load_mesh(dir / "q.obj");
  ASSERT_EQ(m.faces.size(), 3u);  // quad -> 2 triangles, + 1
  EXPECT_EQ(m.vertices.size(), 5u);
  // The negative-index face: the last vertex, then the first two.
  EXPECT_EQ(m.vertices[static_cast<std::size_t>(m.faces[2][0])], Eigen::Vector3d(0, 1, 0));
}

TEST(MeshReaders, OffWithCountsOnTheHeaderLineAndExtraColumns) {
  TempDir dir;
  test::write_text(dir / "c.off",
                   "COFF 4 4 6\n0 0 0 255 0 0 255\n1 0 0 255 0 0 255\n0 1 0 9 9 9 9\n0 0 1 1 1 1 1\n"
                   "3 0 2 1\n3 0 1 3 200 0 0\n3 0 3 2\n3 1 2 3\n");
  expect_tetrahedron(load_mesh(dir / "c.off"), "c.off");
}

struct BadMesh {
  const char* file;
  std::string text;
  const char* message;
};

TEST(MeshReaders, MalformedFilesAreErrorsNamingFileAndProblem) {
  TempDir dir;
  std::string truncated_stl = binary_stl();
  truncated_stl.resize(truncated_stl.size() - 7);
  std::string truncated_ply = binary_ply(false);
  truncated_ply.resize(truncated_ply.size() - 30);
  const std::vector<BadMesh> cases = {
      // OpenMesh's reader looped forever on this header (fuzz/fuzz_mesh, first minute).
      {"noend.ply", "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nend_0 0 1\nf 1 3\n",
       "unexpected header line"},
      {"nofmt.ply", "ply\nelement vertex 0\nend_header\n", "no format line"},
      {"huge.ply",
       "ply\nformat binary_little_endian 1.0\nelement vertex 4000000000\nproperty float x\nproperty float y\n"
       "property float z\nend_header\n",
       "truncated"},
      {"trunc.ply", truncated_ply, "ends before the counts"},
      {"faceidx.ply",
       "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
       "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n",
       "not a vertex"},
      {"trunc.stl", truncated_stl, "truncated"},
      {"loop.stl", "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nendloop\nendfacet\n",
       "2 vertices, not 3"},
      {"range.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n", "refers to a vertex not defined"},
      {"zero.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n", "malformed face index"},
      {"num.obj", "v 0 0 zero\n", "malformed vertex coordinate"},
      {"counts.off", "OFF\n100000 1 0\n0 0 0\n", "exceed the file"},
      {"short.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n", "ends after 2 of the vertices"},
      {"magic.off", "OF\n3 1 0\n", "not an OFF file"},
  };
  for (const auto& c : cases) {
    test::write_text(dir / c.file, c.text);
    try {
      (void)load_mesh(dir / c.file);
      ADD_FAILURE() << c.file << " loaded";
    } catch (const Error& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find(c.file), std::string::npos) << what;
      EXPECT_NE(what.find(c.message), std::string::npos) << c.file << ": " << what;
    }
  }
}

}  // namespace
}  // namespace waymark

namespace waymark {
namespace {
// Fuzzer findings in the mesh checks (with CGAL's assertions on, as in the sanitizer build):
// a face naming a vertex twice, and a closed mesh of two faces back to back (zero volume).
TEST(MeshChecks, RepeatedIndicesAndFlatClosedMeshesAreDegenerateNotCrashes) {
  TriangleMesh repeated;
  repeated.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  repeated.faces = {{0, 2, 2}};
  MeshChecks c = check_mesh(repeated);
  EXPECT_EQ(c.degenerate_faces, 1u);
  EXPECT_FALSE(c.closed);

  TriangleMesh flat;
  flat.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  flat.faces = {{0, 2, 1}, {1, 2, 0}};
  c = check_mesh(flat);
  EXPECT_TRUE(c.closed);
  EXPECT_FALSE(c.outward_oriented);
  EXPECT_FALSE(c.solid());
  EXPECT_EQ(c.volume_m3, 0.0);
}
}  // namespace
}  // namespace waymark
