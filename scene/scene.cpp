#include "scene/scene.h"

#include "core/error.h"
#include "core/parallel.h"
#include "scene/mesh_io.h"

namespace waymark {

TriangleMesh to_world_units(const TriangleMesh& mesh, double unit_scale, UpAxis up) {
  TriangleMesh out = mesh;
  for (auto& v : out.vertices) {
    v *= unit_scale;
    // Z up -> Y up is a rotation of -90° about X: (x, y, z) -> (x, z, -y).
    if (up == UpAxis::Z) v = Eigen::Vector3d(v.x(), v.z(), -v.y());
  }
  return out;
}

Aabb3 Scene::box() const {
  Aabb3 b;
  for (const auto& o : objects) b.extend(o.box);
  return b;
}

int Scene::target_index() const {
  const SceneObject* t = target();
  return t ? static_cast<int>(t - objects.data()) : -1;
}

const SceneObject* Scene::target() const {
  for (const auto& o : objects)
    if (o.spec.target) return &o;
  return nullptr;
}

std::size_t Scene::triangle_count() const {
  std::size_t n = 0;
  for (const auto& o : objects) n += o.world.faces.size();
  return n;
}

Bounds2 Scene::planning_bounds() const {
  if (file.bounds) return *file.bounds;
  Bounds2 b{Eigen::Vector2d::Constant(1e300), Eigen::Vector2d::Constant(-1e300)};
  auto grow = [&](const Eigen::Vector2d& p) {
    b.min = b.min.cwiseMin(p);
    b.max = b.max.cwiseMax(p);
  };
  Aabb3 sb = box();
  if (sb.valid()) {
    grow({sb.min.x(), sb.min.z()});
    grow({sb.max.x(), sb.max.z()});
  }
  if (file.start) grow(file.start->position);
  if (file.end) grow(file.end->position);
  if (!(b.min.array() <= b.max.array()).all()) b = {Eigen::Vector2d::Zero(), Eigen::Vector2d::Zero()};
  b.min.array() -= 1.0;
  b.max.array() += 1.0;
  return b;
}

Scene load_scene(const SceneFile& file, const SceneLoadOptions& options, TimingContext* timing) {
  Scene scene;
  scene.file = file;
  scene.objects.resize(file.objects.size());
  {
    ScopedTimer t(timing, "scene_load");
    for (std::size_t i = 0; i < file.objects.size(); ++i) {
      const SceneObjectSpec& spec = file.objects[i];
      SceneObject& obj = scene.objects[i];
      obj.spec = spec;
      TriangleMesh local;
      try {
        local = to_world_units(load_mesh(spec.mesh), file.unit_scale, file.up);
      } catch (const Error& e) {
        throw Error(file.path.string() + ": objects[" + std::to_string(i) + "] (\"" + spec.name + "\"): " + e.what());
      }
      obj.world = transformed(local, spec.rotation.toRotationMatrix(), spec.scale, spec.position);
      obj.box = bounds(obj.world);
    }
  }
  if (options.run_checks) {
    ScopedTimer t(timing, "mesh_checks");
    // Objects are independent; each writes only its own checks.
    parallel_chunks(scene.objects.size(), options.threads, [&](std::size_t b, std::size_t e, int) {
      for (std::size_t i = b; i < e; ++i) scene.objects[i].checks = check_mesh(scene.objects[i].world);
    });
    // A mesh of zero-area triangles only has no surface to collide with or sit on.
    for (std::size_t i = 0; i < scene.objects.size(); ++i) {
      const MeshChecks& c = scene.objects[i].checks;
      if (c.triangles > 0 && c.degenerate_faces == c.triangles)
        throw Error(file.path.string() + ": objects[" + std::to_string(i) + "] (\"" + scene.objects[i].spec.name +
                    "\"): " + scene.objects[i].spec.mesh.string() + ": every one of its " +
                    std::to_string(c.triangles) + " triangles is degenerate (zero area)");
    }
  }
  return scene;
}

Scene load_scene(const std::filesystem::path& scene_file, const SceneLoadOptions& options, TimingContext* timing) {
  SceneFile file;
  {
    ScopedTimer t(timing, "scene_parse");
    file = parse_scene_file(scene_file);
  }
  return load_scene(file, options, timing);
}

}  // namespace waymark
