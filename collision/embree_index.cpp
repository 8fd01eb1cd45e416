#include "collision/embree_index.h"

#include <embree3/rtcore.h>

#include <Eigen/Geometry>
#include <limits>

#include "core/error.h"

namespace waymark {

struct EmbreeIndex::Impl {
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  std::vector<std::vector<Eigen::Vector3f>> normals;  // per object, per face (our winding)
};

EmbreeIndex::EmbreeIndex(const std::vector<const TriangleMesh*>& meshes) : impl_(std::make_unique<Impl>()) {
  impl_->device = rtcNewDevice("threads=1");
  if (!impl_->device) throw Error("Embree: cannot create a device");
  impl_->scene = rtcNewScene(impl_->device);
  rtcSetSceneBuildQuality(impl_->scene, RTC_BUILD_QUALITY_HIGH);
  for (std::size_t o = 0; o < meshes.size(); ++o) {
    const TriangleMesh& m = *meshes[o];
    RTCGeometry g = rtcNewGeometry(impl_->device, RTC_GEOMETRY_TYPE_TRIANGLE);
    auto* v = static_cast<float*>(
        rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), m.vertices.size()));
    for (std::size_t i = 0; i < m.vertices.size(); ++i)
      for (int k = 0; k < 3; ++k) v[3 * i + static_cast<std::size_t>(k)] = static_cast<float>(m.vertices[i][k]);
    auto* idx = static_cast<unsigned*>(
        rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(unsigned), m.faces.size()));
    std::vector<Eigen::Vector3f> n(m.faces.size());
    for (std::size_t f = 0; f < m.faces.size(); ++f) {
      for (int k = 0; k < 3; ++k)
        idx[3 * f + static_cast<std::size_t>(k)] = static_cast<unsigned>(m.faces[f][static_cast<std::size_t>(k)]);
      const auto& a = m.vertices[static_cast<std::size_t>(m.faces[f][0])];
      const auto& b = m.vertices[static_cast<std::size_t>(m.faces[f][1])];
      const auto& c = m.vertices[static_cast<std::size_t>(m.faces[f][2])];
      n[f] = (b - a).cross(c - a).cast<float>();
    }
    impl_->normals.push_back(std::move(n));
    rtcCommitGeometry(g);
    rtcAttachGeometryByID(impl_->scene, g, static_cast<unsigned>(o));
    rtcReleaseGeometry(g);
  }
  rtcCommitScene(impl_->scene);
}

EmbreeIndex::~EmbreeIndex() {
  if (impl_->scene) rtcReleaseScene(impl_->scene);
  if (impl_->device) rtcReleaseDevice(impl_->device);
}

EmbreeIndex::Hit EmbreeIndex::first_hit(const Eigen::Vector3d& o, const Eigen::Vector3d& d) const {
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  RTCRayHit rh;
  rh.ray.org_x = static_cast<float>(o.x());
  rh.ray.org_y = static_cast<float>(o.y());
  rh.ray.org_z = static_cast<float>(o.z());
  rh.ray.dir_x = static_cast<float>(d.x());
  rh.ray.dir_y = static_cast<float>(d.y());
  rh.ray.dir_z = static_cast<float>(d.z());
  rh.ray.tnear = 0.0f;
  rh.ray.tfar = std::numeric_limits<float>::infinity();
  rh.ray.mask = 0xffffffffu;
  rh.ray.flags = 0;
  rh.ray.time = 0;
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
  rtcIntersect1(impl_->scene, &ctx, &rh);
  Hit h;
  if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return h;
  h.object = static_cast<int>(rh.hit.geomID);
  h.t = rh.ray.tfar;
  const Eigen::Vector3f& n = impl_->normals[rh.hit.geomID][rh.hit.primID];
  h.backface = n.dot(d.cast<float>()) > 0;
  return h;
}

namespace {
const Eigen::Vector3d kRays[3] = {Eigen::Vector3d(0.5773, 0.5774, 0.5775).normalized(),
                                  Eigen::Vector3d(-0.7071, 0.3, -0.6403).normalized(),
                                  Eigen::Vector3d(0.1, -0.9949, 0.02).normalized()};
}

int EmbreeIndex::inside_object(const Eigen::Vector3d& p) const {
  // Majority of three rays; when the first two agree the third cannot change the outcome.
  auto cast = [&](int k) {
    const Hit h = first_hit(p, kRays[k]);
    return h.backface ? h.object : -1;
  };
  const int a = cast(0), b = cast(1);
  if (a == b) return a;
  const int c = cast(2);
  if (c == a || c == b) return c;
  return -1;  // three different answers: no majority
}

void EmbreeIndex::inside_objects(const std::vector<Eigen::Vector3d>& points, std::vector<int>& out) const {
  out.assign(points.size(), -1);
  if (points.empty()) return;
  auto cast_all = [&](const std::vector<std::size_t>& which, int k, std::vector<int>& result) {
    std::vector<RTCRayHit> rays(which.size());
    for (std::size_t i = 0; i < which.size(); ++i) {
      RTCRayHit& rh = rays[i];
      const Eigen::Vector3d& o = points[which[i]];
      rh.ray.org_x = static_cast<float>(o.x());
      rh.ray.org_y = static_cast<float>(o.y());
      rh.ray.org_z = static_cast<float>(o.z());
      rh.ray.dir_x = static_cast<float>(kRays[k].x());
      rh.ray.dir_y = static_cast<float>(kRays[k].y());
      rh.ray.dir_z = static_cast<float>(kRays[k].z());
      rh.ray.tnear = 0.0f;
      rh.ray.tfar = std::numeric_limits<float>::infinity();
      rh.ray.mask = 0xffffffffu;
      rh.ray.flags = 0;
      rh.ray.time = 0;
      rh.ray.id = static_cast<unsigned>(i);
      rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
      rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
    }
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    rtcIntersect1M(impl_->scene, &ctx, rays.data(), static_cast<unsigned>(rays.size()), sizeof(RTCRayHit));
    result.assign(which.size(), -1);
    const Eigen::Vector3f d = kRays[k].cast<float>();
    for (std::size_t i = 0; i < which.size(); ++i) {
      const RTCRayHit& rh = rays[i];
      if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) continue;
      if (impl_->normals[rh.hit.geomID][rh.hit.primID].dot(d) > 0) result[i] = static_cast<int>(rh.hit.geomID);
    }
  };
  std::vector<std::size_t> all(points.size());
  for (std::size_t i = 0; i < all.size(); ++i) all[i] = i;
  std::vector<int> a, b, c;
  cast_all(all, 0, a);
  cast_all(all, 1, b);
  std::vector<std::size_t> undecided;
  for (std::size_t i = 0; i < all.size(); ++i) {
    if (a[i] == b[i])
      out[i] = a[i];
    else
      undecided.push_back(i);
  }
  cast_all(undecided, 2, c);
  for (std::size_t k = 0; k < undecided.size(); ++k) {
    const std::size_t i = undecided[k];
    out[i] = (c[k] == a[i] || c[k] == b[i]) ? c[k] : -1;
  }
}

int EmbreeIndex::inside_object_one_ray(const Eigen::Vector3d& p) const {
  Hit h = first_hit(p, kRays[0]);
  return h.backface ? h.object : -1;
}

}  // namespace waymark
