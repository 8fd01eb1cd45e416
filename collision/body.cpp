#include "collision/body.h"

#include <Eigen/Geometry>
#include <cmath>
#include <random>
#include <tuple>

#include "collision/tetra.h"
#include "core/error.h"

namespace waymark {

bool point_in_capsule(const Capsule& c, const Eigen::Vector3d& p) {
  const Eigen::Vector3d ab = c.b - c.a;
  const double l2 = ab.squaredNorm();
  const double t = l2 > 0 ? std::clamp((p - c.a).dot(ab) / l2, 0.0, 1.0) : 0.0;
  return (p - (c.a + t * ab)).squaredNorm() < c.radius * c.radius;
}

void BodyProxy::place_points(const GlobalPose& pose, std::vector<Eigen::Vector3d>& out) const {
  out.resize(points.size());
  for (std::size_t i = 0; i < points.size(); ++i) {
    const int j = capsules[static_cast<std::size_t>(point_capsule[i])].joint;
    out[i] = pose.position[static_cast<std::size_t>(j)] + pose.rotation[static_cast<std::size_t>(j)] * points[i];
  }
}

namespace {

// A closed, outward triangulated capsule from a to b (rings of `seg` vertices).
void capsule_surface(const Capsule& c, std::vector<Eigen::Vector3d>& v, std::vector<std::array<int, 3>>& f) {
  const int seg = 12, hemi = 3;
  Eigen::Vector3d axis = c.b - c.a;
  const double len = axis.norm();
  axis = len > 1e-9 ? Eigen::Vector3d(axis / len) : Eigen::Vector3d::UnitY();
  const Eigen::Vector3d u = axis.unitOrthogonal(), w = axis.cross(u);
  v.clear();
  f.clear();
  std::vector<std::pair<double, double>> rings;  // (axial offset, radius)
  for (int i = hemi; i >= 1; --i) {
    const double a = M_PI / 2 * i / (hemi + 1);
    rings.emplace_back(-c.radius * std::sin(a), c.radius * std::cos(a));
  }
  rings.emplace_back(0.0, c.radius);
  if (len > 1e-4) rings.emplace_back(len, c.radius);  // a zero-length bone is a sphere
  for (int i = 1; i <= hemi; ++i) {
    const double a = M_PI / 2 * i / (hemi + 1);
    rings.emplace_back(len + c.radius * std::sin(a), c.radius * std::cos(a));
  }
  v.push_back(c.a - c.radius * axis);  // bottom pole
  for (const auto& [off, r] : rings)
    for (int k = 0; k < seg; ++k) {
      const double t = 2 * M_PI * k / seg;
      v.push_back(c.a + off * axis + r * (std::cos(t) * u + std::sin(t) * w));
    }
  v.push_back(c.b + c.radius * axis);  // top pole
  const int nr = static_cast<int>(rings.size()), top = static_cast<int>(v.size()) - 1;
  auto ring = [&](int r, int k) { return 1 + r * seg + (k % seg); };
  for (int k = 0; k < seg; ++k) f.push_back({0, ring(0, k + 1), ring(0, k)});
  for (int r = 0; r + 1 < nr; ++r)
    for (int k = 0; k < seg; ++k) {
      f.push_back({ring(r, k), ring(r, k + 1), ring(r + 1, k + 1)});
      f.push_back({ring(r, k), ring(r + 1, k + 1), ring(r + 1, k)});
    }
  for (int k = 0; k < seg; ++k) f.push_back({top, ring(nr - 1, k), ring(nr - 1, k + 1)});
}

double capsule_area(const Capsule& c) {
  return 2 * M_PI * c.radius * (c.b - c.a).norm() + 4 * M_PI * c.radius * c.radius;
}

}  // namespace

BodyProxy build_body_proxy(const Skeleton& sk, const BodyShape& shape, int surface_points, bool volumes) {
  if (surface_points < 1) throw Error("the body needs at least one surface point");
  if (!(shape.height > 0)) throw Error("body height must be positive");
  BodyProxy body;
  const double s = shape.height / 1.75;
  auto off = [&](int j) { return sk.offsets[static_cast<std::size_t>(j)]; };
  // Bone capsules in the parent's frame: from the parent joint (origin) to the child offset.
  auto bone = [&](int parent, int child, double r) {
    body.capsules.push_back({parent, Eigen::Vector3d::Zero(), off(child), r * s});
  };
  bone(kPelvis, kLeftHip, shape.hip);
  bone(kPelvis, kRightHip, shape.hip);
  bone(kPelvis, kSpine1, shape.pelvis);
  bone(kLeftHip, kLeftKnee, shape.thigh);
  bone(kRightHip, kRightKnee, shape.thigh);
  bone(kLeftKnee, kLeftAnkle, shape.shin);
  bone(kRightKnee, kRightAnkle, shape.shin);
  bone(kLeftAnkle, kLeftFoot, shape.foot);
  bone(kRightAnkle, kRightFoot, shape.foot);
  bone(kSpine1, kSpine2, shape.spine);
  bone(kSpine2, kSpine3, shape.chest);
  bone(kSpine3, kNeck, shape.neck);
  bone(kSpine3, kLeftCollar, shape.collar);
  bone(kSpine3, kRightCollar, shape.collar);
  bone(kLeftCollar, kLeftShoulder, shape.collar);
  bone(kRightCollar, kRightShoulder, shape.collar);
  bone(kLeftShoulder, kLeftElbow, shape.upper_arm);
  bone(kRightShoulder, kRightElbow, shape.upper_arm);
  bone(kLeftElbow, kLeftWrist, shape.forearm);
  bone(kRightElbow, kRightWrist, shape.forearm);
  bone(kNeck, kHead, shape.neck);
  // Extensions beyond the last joints, in those joints' frames: the head (up), the hands
  // (along the forearm), the toes (along the foot).
  auto ext = [&](int joint, const Eigen::Vector3d& dir, double len, double r) {
    const Eigen::Vector3d d = dir.norm() > 1e-9 ? Eigen::Vector3d(dir.normalized()) : Eigen::Vector3d::UnitY();
    body.capsules.push_back({joint, 0.3 * len * s * d, len * s * d, r * s});
  };
  ext(kHead, Eigen::Vector3d::UnitY(), 0.16, shape.head);
  ext(kLeftWrist, off(kLeftWrist), 0.12, shape.hand);
  ext(kRightWrist, off(kRightWrist), 0.12, shape.hand);
  ext(kLeftFoot, off(kLeftFoot), 0.07, shape.foot * 0.8);
  ext(kRightFoot, off(kRightFoot), 0.07, shape.foot * 0.8);

  // Surface points: stratified samples on each capsule in proportion to its area, keeping
  // those not inside another capsule of the same rest pose (so they lie on the union's
  // surface). Rest pose: every capsule in the frame of the pelvis at the origin.
  GlobalPose rest;
  {
    PoseFrame f;
    for (auto& r : f.local) r.setIdentity();
    rest = forward_kinematics(sk, f);
  }
  std::vector<Capsule> world(body.capsules.size());
  for (std::size_t i = 0; i < world.size(); ++i) {
    const Capsule& c = body.capsules[i];
    const std::size_t j = static_cast<std::size_t>(c.joint);
    world[i] = {c.joint, rest.position[j] + rest.rotation[j] * c.a, rest.position[j] + rest.rotation[j] * c.b,
                c.radius};
  }
  double total = 0;
  for (const auto& c : body.capsules) total += capsule_area(c);
  std::mt19937_64 rng(20231010);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  // Oversample, then keep exactly `surface_points` of the visible ones in a fixed order.
  std::vector<std::pair<int, Eigen::Vector3d>> visible;
  const int candidates = surface_points * 3;
  for (std::size_t ci = 0; ci < body.capsules.size(); ++ci) {
    const Capsule& c = body.capsules[ci];
    const int n = std::max(1, static_cast<int>(std::lround(candidates * capsule_area(c) / total)));
    Eigen::Vector3d axis = c.b - c.a;
    const double len = axis.norm();
    axis = len > 1e-9 ? Eigen::Vector3d(axis / len) : Eigen::Vector3d::UnitY();
    const Eigen::Vector3d u = axis.unitOrthogonal(), w = axis.cross(u);
    const double cyl = 2 * M_PI * c.radius * len, area = capsule_area(c);
    for (int k = 0; k < n; ++k) {
      const double pick = (k + uni(rng)) / n * area;
      Eigen::Vector3d p;
      if (pick < cyl) {
        const double t = uni(rng) * len, a = uni(rng) * 2 * M_PI;
        p = c.a + t * axis + c.radius * (std::cos(a) * u + std::sin(a) * w);
      } else {
        // Uniform on a sphere, then onto the hemisphere at the nearer end.
        Eigen::Vector3d d(uni(rng) * 2 - 1, 0, 0);
        const double z = uni(rng) * 2 - 1, a = uni(rng) * 2 * M_PI, r = std::sqrt(1 - z * z);
        d = Eigen::Vector3d(r * std::cos(a), r * std::sin(a), z);
        p = (d.dot(axis) < 0 ? c.a : c.b) + c.radius * d;
      }
      const std::size_t j = static_cast<std::size_t>(c.joint);
      const Eigen::Vector3d pw = rest.position[j] + rest.rotation[j] * p;
      bool covered = false;
      for (std::size_t o = 0; o < world.size() && !covered; ++o) {
        if (o == ci) continue;
        const Capsule& oc = world[o];
        Capsule shrunk = oc;
        shrunk.radius = oc.radius * 0.98;
        covered = point_in_capsule(shrunk, pw);
      }
      if (!covered) visible.emplace_back(static_cast<int>(ci), p);
    }
  }
  if (visible.empty()) throw Error("body proxy: no visible surface points");
  std::vector<std::pair<int, Eigen::Vector3d>> chosen;
  for (int i = 0; i < surface_points; ++i)
    chosen.push_back(visible[static_cast<std::size_t>(static_cast<long long>(i) *
                                                      static_cast<long long>(visible.size()) / surface_points)]);
  // Order by capsule, then along the capsule's axis and around it, and cut into chunks.
  auto key = [&](const std::pair<int, Eigen::Vector3d>& e) {
    const Capsule& c = body.capsules[static_cast<std::size_t>(e.first)];
    Eigen::Vector3d axis = c.b - c.a;
    const double len = axis.norm();
    axis = len > 1e-9 ? Eigen::Vector3d(axis / len) : Eigen::Vector3d::UnitY();
    const Eigen::Vector3d u = axis.unitOrthogonal(), w = axis.cross(u), d = e.second - c.a;
    const double along = std::floor(d.dot(axis) / (1.5 * c.radius + 1e-9));  // slabs 1.5 radii long
    const double around = std::atan2(d.dot(w), d.dot(u));
    return std::make_tuple(e.first, along, around);
  };
  std::stable_sort(chosen.begin(), chosen.end(), [&](const auto& x, const auto& y) { return key(x) < key(y); });
  for (const auto& [ci, p] : chosen) {
    body.point_capsule.push_back(ci);
    body.points.push_back(p);
  }
  const std::size_t kChunk = 16;
  for (std::size_t b = 0; b < body.points.size();) {
    std::size_t e = b;
    while (e < body.points.size() && e - b < kChunk && body.point_capsule[e] == body.point_capsule[b]) ++e;
    BodyProxy::Chunk ch;
    ch.capsule = body.point_capsule[b];
    ch.begin = b;
    ch.end = e;
    for (std::size_t i = b; i < e; ++i) ch.centre += body.points[i];
    ch.centre /= static_cast<double>(e - b);
    for (std::size_t i = b; i < e; ++i) ch.radius = std::max(ch.radius, (body.points[i] - ch.centre).norm());
    body.chunks.push_back(ch);
    b = e;
  }
  // Volumes: each capsule tetrahedralized once.
  for (std::size_t ci = 0; volumes && ci < body.capsules.size(); ++ci) {
    std::vector<Eigen::Vector3d> v;
    std::vector<std::array<int, 3>> f;
    capsule_surface(body.capsules[ci], v, f);
    TetMesh tm = tetrahedralize_surface(v, f);
    for (const auto& t : tm.tets) {
      const auto& p = tm.points;
      const auto P = [&](int k) { return p[static_cast<std::size_t>(t[static_cast<std::size_t>(k)])]; };
      body.volume_m3 += std::abs((P(1) - P(0)).dot((P(2) - P(0)).cross(P(3) - P(0)))) / 6.0;
    }
    body.tet_points.push_back(std::move(tm.points));
    body.tets.push_back(std::move(tm.tets));
  }
  return body;
}

}  // namespace waymark
