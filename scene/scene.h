#pragma once
// A loaded scene: every object's mesh converted to metres and Y up, placed in the world,
// and checked. World = position + R · (scale ⊙ converted_vertex).
#include <filesystem>

#include "core/timing.h"
#include "scene/mesh.h"
#include "scene/mesh_checks.h"
#include "scene/scene_file.h"

namespace waymark {

struct SceneObject {
  SceneObjectSpec spec;
  TriangleMesh world;  // placed, metres, Y up
  MeshChecks checks;
  Aabb3 box;
};

struct Scene {
  SceneFile file;
  std::vector<SceneObject> objects;

  Aabb3 box() const;
  const SceneObject* target() const;
  int target_index() const;  // its index in `objects`, or -1
  std::size_t triangle_count() const;
  // Planning area (x, z): the file's bounds, or the objects' box grown by 1 m (and grown to
  // hold start and end).
  Bounds2 planning_bounds() const;
};

struct SceneLoadOptions {
  bool run_checks = true;  // CGAL checks cost ~0.1 s per 100k triangles
  int threads = 0;
};

Scene load_scene(const std::filesystem::path& scene_file, const SceneLoadOptions& options = {},
                 TimingContext* timing = nullptr);
// Loads the meshes of an already parsed scene file.
Scene load_scene(const SceneFile& file, const SceneLoadOptions& options = {}, TimingContext* timing = nullptr);

// Mesh units and up axis of the scene file -> metres, Y up.
TriangleMesh to_world_units(const TriangleMesh& mesh, double unit_scale, UpAxis up);

}  // namespace waymark
