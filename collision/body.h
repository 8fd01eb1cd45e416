#pragma once
// The body proxy of `metrics.md`: a capsule per bone (parent joint -> joint, plus hands, feet
// and head extensions), radii from a body-shape table, the union's surface sampled
// uniformly (default 2,048 points) and each capsule's volume tetrahedralized once (TetGen).
// Points and tetrahedra are stored in their bone's frame and move rigidly with it.
#include <Eigen/Core>
#include <string>
#include <vector>

#include "motion/skeleton.h"

namespace waymark {

// Radii (m) of the default adult, 1.75 m tall; scaled by height / 1.75 for other statures.
struct BodyShape {
  double height = 1.75;
  double pelvis = 0.10, hip = 0.085, thigh = 0.075, shin = 0.052, foot = 0.045;
  double spine = 0.115, chest = 0.125, neck = 0.055, head = 0.095, collar = 0.06;
  double upper_arm = 0.045, forearm = 0.038, hand = 0.032;
  std::string name = "default adult (1.75 m)";
};

struct Capsule {
  int joint = 0;         // the bone's frame: this joint's global transform
  Eigen::Vector3d a, b;  // segment end points in that frame
  double radius = 0;
};

struct BodyProxy {
  std::vector<Capsule> capsules;
  // Surface samples: bone index (into capsules), point in the bone's frame. Points of one
  // capsule are contiguous and ordered along it, cut into chunks of nearby points with a
  // bounding sphere each, so a chunk far from every object is skipped with one lookup.
  std::vector<int> point_capsule;
  std::vector<Eigen::Vector3d> points;
  struct Chunk {
    int capsule = 0;
    std::size_t begin = 0, end = 0;                    // into points
    Eigen::Vector3d centre = Eigen::Vector3d::Zero();  // bone frame
    double radius = 0;
  };
  std::vector<Chunk> chunks;
  // Tetrahedra: per capsule its TetGen points (in the bone's frame) and tetrahedra as
  // indices into them; corners shared by tetrahedra are tested once per frame.
  std::vector<std::vector<Eigen::Vector3d>> tet_points;
  std::vector<std::vector<std::array<int, 4>>> tets;
  double volume_m3 = 0;  // sum of tetrahedra

  // World positions of the surface points / tetrahedron corners at a pose.
  void place_points(const GlobalPose& pose, std::vector<Eigen::Vector3d>& out) const;
};

// Builds the proxy for a skeleton (rest offsets give the bone lengths). Deterministic.
// `volumes` false skips the tetrahedra (TetGen: most of the build's time); such a proxy serves
// checks with PenetrationOptions::volume off only.
BodyProxy build_body_proxy(const Skeleton& skeleton, const BodyShape& shape = {}, int surface_points = 2048,
                           bool volumes = true);

bool point_in_capsule(const Capsule& c, const Eigen::Vector3d& p_local);

}  // namespace waymark
