#include "scene/mesh.h"

#include <Eigen/Geometry>
#include <cstring>
#include <unordered_map>

namespace waymark {

Aabb3 bounds(const TriangleMesh& mesh) {
  Aabb3 box;
  for (const auto& f : mesh.faces)
    for (int i : f) box.extend(mesh.vertices[static_cast<std::size_t>(i)]);
  return box;
}

namespace {
struct BitsKey {
  std::uint64_t x, y, z;
  bool operator==(const BitsKey& o) const { return x == o.x && y == o.y && z == o.z; }
};
struct BitsHash {
  std::size_t operator()(const BitsKey& k) const {
    std::uint64_t h = k.x * 0x9E3779B97F4A7C15ull;
    h ^= k.y + 0x7F4A7C159E3779B9ull + (h << 6) + (h >> 2);
    h ^= k.z + 0x94D049BB133111EBull + (h << 6) + (h >> 2);
    return static_cast<std::size_t>(h);
  }
};
BitsKey key_of(const Eigen::Vector3d& p) {
  BitsKey k{};
  // +0.0 and -0.0 are the same point.
  double x = p.x() + 0.0, y = p.y() + 0.0, z = p.z() + 0.0;
  std::memcpy(&k.x, &x, 8);
  std::memcpy(&k.y, &y, 8);
  std::memcpy(&k.z, &z, 8);
  return k;
}
}  // namespace

TriangleMesh weld_identical_vertices(const TriangleMesh& mesh) {
  TriangleMesh out;
  std::unordered_map<BitsKey, int, BitsHash> index;
  index.reserve(mesh.vertices.size());
  std::vector<int> remap(mesh.vertices.size(), -1);
  auto map_vertex = [&](int v) {
    int& r = remap[static_cast<std::size_t>(v)];
    if (r >= 0) return r;
    const Eigen::Vector3d& p = mesh.vertices[static_cast<std::size_t>(v)];
    auto [it, inserted] = index.emplace(key_of(p), static_cast<int>(out.vertices.size()));
    if (inserted) out.vertices.push_back(p);
    r = it->second;
    return r;
  };
  out.faces.reserve(mesh.faces.size());
  for (const auto& f : mesh.faces) {
    std::array<int, 3> g{map_vertex(f[0]), map_vertex(f[1]), map_vertex(f[2])};
    if (g[0] == g[1] || g[1] == g[2] || g[0] == g[2]) continue;
    out.faces.push_back(g);
  }
  return out;
}

TriangleMesh transformed(const TriangleMesh& mesh, const Eigen::Matrix3d& rotation, const Eigen::Vector3d& scale,
                         const Eigen::Vector3d& translation) {
  TriangleMesh out;
  out.vertices.reserve(mesh.vertices.size());
  for (const auto& p : mesh.vertices) out.vertices.push_back(rotation * scale.cwiseProduct(p) + translation);
  out.faces = mesh.faces;
  if (scale.prod() < 0)
    for (auto& f : out.faces) std::swap(f[1], f[2]);
  return out;
}

double surface_area(const TriangleMesh& mesh) {
  double a = 0;
  for (const auto& f : mesh.faces) {
    const auto& p0 = mesh.vertices[static_cast<std::size_t>(f[0])];
    const auto& p1 = mesh.vertices[static_cast<std::size_t>(f[1])];
    const auto& p2 = mesh.vertices[static_cast<std::size_t>(f[2])];
    a += 0.5 * (p1 - p0).cross(p2 - p0).norm();
  }
  return a;
}

}  // namespace waymark
