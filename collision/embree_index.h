#pragma once
// Embree scene of the scene's objects (one geometry per object), built once, queried many
// times. The only translation unit that includes Embree.
#include <Eigen/Core>
#include <memory>
#include <vector>

#include "scene/mesh.h"

namespace waymark {

class EmbreeIndex {
 public:
  explicit EmbreeIndex(const std::vector<const TriangleMesh*>& meshes);
  ~EmbreeIndex();
  EmbreeIndex(const EmbreeIndex&) = delete;
  EmbreeIndex& operator=(const EmbreeIndex&) = delete;

  struct Hit {
    int object = -1;        // -1: no hit
    bool backface = false;  // the ray leaves the object there (direction · outward normal > 0)
    double t = 0;
  };
  Hit first_hit(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir) const;
  // First-hit facing with three fixed rays and a majority vote: the object the point is
  // inside, or -1. Exact for closed, consistently outward-oriented meshes (up to rays
  // grazing edges, which the vote absorbs).
  int inside_object(const Eigen::Vector3d& p) const;
  // The same vote for many points at once, through Embree's ray streams.
  void inside_objects(const std::vector<Eigen::Vector3d>& points, std::vector<int>& out) const;
  // One ray only (the baseline of the benchmark).
  int inside_object_one_ray(const Eigen::Vector3d& p) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace waymark
