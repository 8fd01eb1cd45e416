#include "collision/penetration.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>

#include "collision/cgal_index.h"
#include "collision/embree_index.h"
#include "core/error.h"
#include "core/parallel.h"
#include "motion/metrics.h"

namespace waymark {

SceneIndex::SceneIndex() = default;
SceneIndex::~SceneIndex() = default;
SceneIndex::SceneIndex(SceneIndex&&) noexcept = default;
SceneIndex& SceneIndex::operator=(SceneIndex&&) noexcept = default;

namespace {
bool in_box(const Aabb3& b, const Eigen::Vector3d& p) {
  return (p.array() >= b.min.array()).all() && (p.array() <= b.max.array()).all();
}
}  // namespace

int SceneIndex::inside_open_objects(const Eigen::Vector3d& p, bool* needs_rays) const {
  *needs_rays = false;
  for (std::size_t o = 0; o < objects.size(); ++o) {
    if (!in_box(objects[o].box, p)) continue;
    if (objects[o].method == InsideMethod::FirstHitRays) {
      *needs_rays = true;
    } else if (cgal->inside_pseudo_normal(static_cast<int>(o), p)) {
      return static_cast<int>(o);
    }
  }
  return -1;
}

int SceneIndex::inside_exact_tests(const Eigen::Vector3d& p) const {
  bool rays = false;
  const int open = inside_open_objects(p, &rays);
  if (open >= 0 || !rays) return open;
  // Closed objects: the Embree vote over all of them at once.
  const int hit = embree->inside_object(p);
  return hit >= 0 && objects[static_cast<std::size_t>(hit)].method == InsideMethod::FirstHitRays ? hit : -1;
}

int SceneIndex::voxel_at(const Eigen::Vector3d& p) const {
  const Eigen::Vector3d q = (p - grid.origin) / grid.voxel;
  const int x = static_cast<int>(std::floor(q.x())), y = static_cast<int>(std::floor(q.y())),
            z = static_cast<int>(std::floor(q.z()));
  if (x < 0 || y < 0 || z < 0 || x >= grid.nx || y >= grid.ny || z >= grid.nz) return -1;
  return voxel[grid.index(x, y, z)];
}

int SceneIndex::inside(const Eigen::Vector3d& p) const {
  const int v = voxel_at(p);
  return v != -2 ? v : inside_exact_tests(p);
}

double SceneIndex::surface_distance(const Eigen::Vector3d& p, double within) const {
  double d = std::numeric_limits<double>::infinity();
  for (std::size_t o = 0; o < objects.size(); ++o) {
    const Aabb3& b = objects[o].box;
    const Eigen::Vector3d gap = (b.min - p).cwiseMax(p - b.max).cwiseMax(0.0);
    if (gap.norm() > within) continue;
    d = std::min(d, cgal->distance(static_cast<int>(o), p));
  }
  return d;
}

InsideMethod inside_method(const MeshChecks& checks) {
  return checks.solid() && checks.outward_oriented ? InsideMethod::FirstHitRays : InsideMethod::PseudoNormal;
}

const char* inside_method_id(InsideMethod m) {
  return m == InsideMethod::FirstHitRays ? "embree_first_hit_3_rays" : "nearest_face_pseudo_normal";
}

const char* inside_method_words(InsideMethod m) {
  return m == InsideMethod::FirstHitRays ? "Embree first-hit rays (closed, outward oriented, no self-intersections)"
                                         : "nearest-face normal sign (the mesh is open, inverted or broken)";
}

namespace {

// The index's grid: whole voxels of the planning lattice (scene_grid_geometry: corner at the
// planning bounds' minimum, on the floor) over the objects' box, one voxel of margin on
// each side in x and z. Vertically it starts on the floor when nothing lies more than
// kFloorBand below it (a point under the grid is then under every object, or below the floor
// where nothing counts) and one voxel under the lowest object otherwise, and ends with the
// layer holding the highest object. So the planning voxels,
// cropped, are exactly the grid the index would voxelize itself.
VoxelGridGeometry index_grid(const Scene& scene, const Aabb3& all, double voxel) {
  const Bounds2 pb = scene.planning_bounds();
  const Eigen::Vector3d lattice(pb.min.x(), scene.file.floor, pb.min.y());
  Aabb3 need = all;
  need.min -= Eigen::Vector3d(voxel, 0.0, voxel);
  need.max += Eigen::Vector3d(voxel, 0.0, voxel);
  if (need.min.y() < scene.file.floor - kFloorBand) need.min.y() -= voxel;
  const Eigen::Vector3d lo = (need.min - lattice) / voxel, hi = (need.max - lattice) / voxel;
  Eigen::Vector3i a, b;
  for (int k = 0; k < 3; ++k) {
    a[k] = static_cast<int>(std::floor(lo[k]));
    b[k] = static_cast<int>(std::ceil(hi[k]));
    if (b[k] <= a[k]) b[k] = a[k] + 1;
  }
  // Meshes often dip a hair under the floor (Poly Haven's stool: 1 mm); body points below the
  // floor never count as penetration, so such a sliver needs no cells.
  if (all.min.y() >= scene.file.floor - kFloorBand) a.y() = std::max(a.y(), 0);
  VoxelGridGeometry g;
  g.voxel = voxel;
  g.origin = lattice + voxel * a.cast<double>();
  g.nx = b.x() - a.x();
  g.ny = b.y() - a.y();
  g.nz = b.z() - a.z();
  return g;
}

// The part of `voxels` that is the grid `g` (same lattice), or an empty grid when `voxels`
// is on another lattice or does not hold all of `g`.
OccupancyGrid crop(const OccupancyGrid& voxels, const VoxelGridGeometry& g) {
  const VoxelGridGeometry& s = voxels.geom;
  if (s.voxel != g.voxel || s.size() == 0) return {};
  const Eigen::Vector3d off = (g.origin - s.origin) / g.voxel;
  const Eigen::Vector3d rounded = off.array().round();
  if ((off - rounded).cwiseAbs().maxCoeff() > 1e-6) return {};
  const Eigen::Vector3i a = rounded.cast<int>();
  if (a.minCoeff() < 0 || a.x() + g.nx > s.nx || a.y() + g.ny > s.ny || a.z() + g.nz > s.nz) return {};
  OccupancyGrid out;
  out.geom = g;
  out.cells.resize(g.size());
  for (int z = 0; z < g.nz; ++z)
    for (int y = 0; y < g.ny; ++y)
      for (int x = 0; x < g.nx; ++x) out.cells[g.index(x, y, z)] = voxels.cells[s.index(x + a.x(), y + a.y(), z + a.z())];
  return out;
}

}  // namespace

SceneIndex build_scene_index(const Scene& scene, double voxel, int threads, const OccupancyGrid* scene_voxels) {
  if (scene.objects.empty()) throw Error(scene.file.path.string() + ": the scene has no objects to check against");
  SceneIndex idx;
  std::vector<const TriangleMesh*> meshes;
  std::vector<bool> closed;
  std::vector<VoxelizeInput> vin;
  Aabb3 all;
  for (const auto& o : scene.objects) {
    SceneIndex::Object ob;
    ob.name = o.spec.name;
    ob.mesh = &o.world;
    ob.box = o.box;
    ob.method = inside_method(o.checks);
    const bool solid = ob.method == InsideMethod::FirstHitRays;
    ob.why = o.checks.summary();
    idx.objects.push_back(ob);
    meshes.push_back(&o.world);
    closed.push_back(solid);
    vin.push_back({&o.world, o.checks.solid()});  // filled as the planner fills them
    all.extend(o.box);
  }
  idx.embree = std::make_unique<EmbreeIndex>(meshes);
  idx.cgal = std::make_unique<CgalIndex>(meshes, closed);
  // The scene's planning voxels serve when they hold the index's grid (same lattice).
  const VoxelGridGeometry g = index_grid(scene, all, voxel);
  OccupancyGrid occ;
  if (scene_voxels) occ = crop(*scene_voxels, g);
  idx.reused_scene_voxels = !occ.cells.empty();
  if (!idx.reused_scene_voxels) occ = voxelize(vin, g, threads);
  idx.grid = g;
  idx.floor = scene.file.floor;
  // Surface voxels are "near" (exact test per point). Every other voxel lies wholly on one
  // side of every surface (the voxelization is conservative): solid objects' interiors come
  // from the voxelizer's parity fill, and voxels in the box of an open object are decided by
  // the pseudo-normal test at their centre.
  idx.voxel.assign(g.size(), -1);
  parallel_chunks(static_cast<std::size_t>(g.nz), threads, [&](std::size_t zb, std::size_t ze, int) {
    for (int z = static_cast<int>(zb); z < static_cast<int>(ze); ++z)
      for (int y = 0; y < g.ny; ++y)
        for (int x = 0; x < g.nx; ++x) {
          const std::size_t i = g.index(x, y, z);
          const Voxel v = occ.at(x, y, z);
          if (v == Voxel::Surface) {
            idx.voxel[i] = -2;
            continue;
          }
          const Eigen::Vector3d c = g.centre(x, y, z);
          for (std::size_t o = 0; o < idx.objects.size(); ++o) {
            const auto& ob = idx.objects[o];
            if (!in_box(ob.box, c)) continue;
            const bool in = ob.method == InsideMethod::FirstHitRays
                                ? (v == Voxel::Inside && idx.embree->inside_object(c) == static_cast<int>(o))
                                : idx.cgal->inside_pseudo_normal(static_cast<int>(o), c);
            if (in) {
              idx.voxel[i] = static_cast<std::int16_t>(o);
              break;
            }
          }
        }
  });
  OccupancyGrid touched;
  touched.geom = g;
  touched.cells.resize(g.size());
  for (std::size_t i = 0; i < g.size(); ++i) touched.cells[i] = idx.voxel[i] != -1 ? 1 : 0;
  idx.clearance = distance_field(touched, threads);
  idx.centre_distance.assign(g.size(), -1.0f);
  parallel_chunks(static_cast<std::size_t>(g.nz), threads, [&](std::size_t zb, std::size_t ze, int) {
    for (int z = static_cast<int>(zb); z < static_cast<int>(ze); ++z)
      for (int y = 0; y < g.ny; ++y)
        for (int x = 0; x < g.nx; ++x) {
          const std::size_t i = g.index(x, y, z);
          if (idx.voxel[i] == -1) continue;
          idx.centre_distance[i] = static_cast<float>(idx.surface_distance(g.centre(x, y, z)));
        }
  });
  return idx;
}

PenetrationReport check_penetration(const SceneIndex& index, const MotionClip& clip, const BodyProxy& body,
                                    const std::vector<ActionWeights>& actions, const PenetrationOptions& opt) {
  const int threads = opt.threads;
  if (clip.frames.empty()) throw Error("the motion has no frames");
  if (opt.volume && body.tets.size() != body.capsules.size())
    throw Error("check_penetration: volumes asked of a body proxy built without them");
  if (!opt.frame_target.empty() && opt.frame_target.size() != clip.frames.size())
    throw Error("check_penetration: " + std::to_string(opt.frame_target.size()) + " frame targets for " +
                std::to_string(clip.frames.size()) + " frames");
  std::vector<GlobalPose> poses(clip.frames.size());
  parallel_chunks(poses.size(), opt.threads, [&](std::size_t b, std::size_t e, int) {
    for (std::size_t t = b; t < e; ++t) poses[t] = forward_kinematics(clip.skeleton, clip.frames[t]);
  });
  PenetrationReport rep;
  rep.frames.resize(poses.size());
  const std::size_t nobj = index.objects.size();
  // Frames interleaved over the threads: penetrating frames (the expensive ones) come in runs.
  std::atomic<std::size_t> done{0};
  std::size_t next_report = 0;  // touched by worker 0 only
  parallel_interleaved(poses.size(), threads, [&](std::size_t t, int worker) {
    thread_local std::vector<Eigen::Vector3d> pts;
    if (worker == 0 && opt.progress) {
      const std::size_t d = done.load(std::memory_order_relaxed);
      if (d >= next_report) {
        opt.progress(d, poses.size());
        next_report = d + 1000;
      }
    }
    done.fetch_add(1, std::memory_order_relaxed);
    {
      FramePenetration& fp = rep.frames[t];
      fp.object_ratio.assign(nobj, 0.0);
      // Chunks of surface points farther from every object than their bounding sphere
      // cannot touch anything: skipped with one lookup.
      const double slack = index.grid.voxel * std::sqrt(3.0);
      std::size_t inside = 0;
      std::vector<char> capsule_hit(body.capsules.size(), 0);
      std::vector<std::pair<std::size_t, int>> inside_points;
      pts.resize(body.points.size());
      std::vector<Eigen::Vector3d> ray_points;
      std::vector<std::size_t> ray_index;
      std::vector<int> ray_result;
      // Inside geometry that ends within kFloorBand above the floor over the point: the floor.
      auto in_floor_geometry = [&](const Eigen::Vector3d& p, int o) {
        if (p.y() >= index.floor + kFloorBand) return false;
        if (p.y() < index.floor) return true;
        const EmbreeIndex::Hit up = index.embree->first_hit(p, Eigen::Vector3d::UnitY());
        return up.object == o && p.y() + up.t <= index.floor + kFloorBand;
      };
      auto count_inside = [&](std::size_t i, int o) {
        if (in_floor_geometry(pts[i], o)) return;
        ++inside;
        fp.object_ratio[static_cast<std::size_t>(o)] += 1;
        capsule_hit[static_cast<std::size_t>(body.point_capsule[i])] = 1;
        if (opt.depth) inside_points.emplace_back(i, o);
      };
      // A sphere misses every non-outside voxel when the clearance at the voxel holding its
      // centre, less the centre's offset from that voxel's centre and half a voxel diagonal,
      // exceeds its radius. Tested per capsule first, then per chunk.
      auto sphere_clear = [&](const Eigen::Vector3d& cw, double radius) {
        const Eigen::Vector3d cq = (cw - index.grid.origin) / index.grid.voxel;
        const Eigen::Vector3d vc = index.grid.origin + index.grid.voxel * (cq.array().floor() + 0.5).matrix();
        return index.clearance.at(cw) - (cw - vc).norm() - 0.5 * slack > radius;
      };
      std::vector<char> capsule_clear(body.capsules.size());
      for (std::size_t ci = 0; ci < body.capsules.size(); ++ci) {
        const Capsule& c = body.capsules[ci];
        const std::size_t j = static_cast<std::size_t>(c.joint);
        capsule_clear[ci] = sphere_clear(poses[t].position[j] + poses[t].rotation[j] * (0.5 * (c.a + c.b)),
                                         0.5 * (c.b - c.a).norm() + c.radius);
      }
      for (const auto& ch : body.chunks) {
        if (capsule_clear[static_cast<std::size_t>(ch.capsule)]) continue;
        const std::size_t j = static_cast<std::size_t>(body.capsules[static_cast<std::size_t>(ch.capsule)].joint);
        const Eigen::Matrix3d& R = poses[t].rotation[j];
        const Eigen::Vector3d& P = poses[t].position[j];
        if (sphere_clear(P + R * ch.centre, ch.radius)) continue;
        for (std::size_t i = ch.begin; i < ch.end; ++i) {
          pts[i] = P + R * body.points[i];
          int o = index.voxel_at(pts[i]);
          if (o == -2) {
            bool rays = false;
            o = index.inside_open_objects(pts[i], &rays);
            if (o < 0 && rays) {
              ray_points.push_back(pts[i]);
              ray_index.push_back(i);
              continue;
            }
          }
          if (o < 0) continue;
          count_inside(i, o);
        }
      }
      // Points near closed surfaces: the Embree vote, as one ray stream per frame.
      if (!ray_points.empty()) {
        index.embree->inside_objects(ray_points, ray_result);
        for (std::size_t k = 0; k < ray_points.size(); ++k) {
          const int o = ray_result[k];
          if (o >= 0 && index.objects[static_cast<std::size_t>(o)].method == InsideMethod::FirstHitRays)
            count_inside(ray_index[k], o);
        }
      }
      // Max depth: bounds from the exact distance at the voxel centre (|d(p) − d(c)| ≤
      // |p − c|), then exact queries in order of the upper bound until no remaining point can
      // be deeper than the deepest found.
      if (!inside_points.empty()) {
        std::vector<std::pair<double, std::size_t>> order;  // (−upper bound, point)
        order.reserve(inside_points.size());
        double best_lower = 0;
        for (std::size_t k = 0; k < inside_points.size(); ++k) {
          const Eigen::Vector3d& p = pts[inside_points[k].first];
          // Bounds from the (up to) 8 voxel centres around p that carry a distance.
          const Eigen::Vector3d q = (p - index.grid.origin) / index.grid.voxel - Eigen::Vector3d::Constant(0.5);
          const int x0 = static_cast<int>(std::floor(q.x())), y0 = static_cast<int>(std::floor(q.y())),
                    z0 = static_cast<int>(std::floor(q.z()));
          double upper = std::numeric_limits<double>::infinity(), lower = 0;
          for (int c = 0; c < 8; ++c) {
            const int x = x0 + (c & 1), y = y0 + ((c >> 1) & 1), z = z0 + ((c >> 2) & 1);
            if (x < 0 || y < 0 || z < 0 || x >= index.grid.nx || y >= index.grid.ny || z >= index.grid.nz) continue;
            const float dc = index.centre_distance[index.grid.index(x, y, z)];
            if (dc < 0) continue;
            const double gap = (p - index.grid.centre(x, y, z)).norm();
            upper = std::min(upper, static_cast<double>(dc) + gap);
            lower = std::max(lower, static_cast<double>(dc) - gap);
          }
          best_lower = std::max(best_lower, lower);
          order.emplace_back(-upper, inside_points[k].first);
        }
        std::sort(order.begin(), order.end());
        double deepest = 0.0;
        for (const auto& [neg_upper, i] : order) {
          if (-neg_upper < deepest || -neg_upper < best_lower) break;
          deepest = std::max(deepest, index.surface_distance(pts[i], -neg_upper));
        }
        fp.max_depth_cm = deepest * 100.0;
      }
      const int target = opt.frame_target.empty() ? opt.target : opt.frame_target[t];
      if (target >= 0) {
        // Depth into the target itself (the nearest surface above may be another object's).
        double deepest = 0.0;
        for (const auto& [i, o] : inside_points)
          if (o == target) deepest = std::max(deepest, index.cgal->distance(target, pts[i]));
        fp.target_depth_cm = deepest * 100.0;
      }
      fp.ratio = static_cast<double>(inside) / static_cast<double>(body.points.size());
      for (std::size_t o = 0; o < nobj; ++o) {
        fp.object_ratio[o] /= static_cast<double>(body.points.size());
        if (static_cast<int>(o) != target) fp.obstacle_ratio += fp.object_ratio[o];
      }
      // Volume: only capsules with a penetrating surface point can hold inside tetrahedra
      // (a capsule wholly inside an object has all its points inside too).
      if (inside && opt.volume) {
        std::vector<Eigen::Vector3d> w;
        std::vector<char> in;
        std::vector<double> clear;
        for (std::size_t ci = 0; ci < body.capsules.size(); ++ci) {
          if (!capsule_hit[ci]) continue;
          const std::size_t j = static_cast<std::size_t>(body.capsules[ci].joint);
          const auto& lp = body.tet_points[ci];
          w.resize(lp.size());
          in.resize(lp.size());
          clear.resize(lp.size());
          for (std::size_t v = 0; v < lp.size(); ++v) {
            w[v] = poses[t].position[j] + poses[t].rotation[j] * lp[v];
            clear[v] = index.clearance.at(w[v]);
            in[v] = clear[v] > 0 ? 0 : index.inside(w[v]) >= 0;
          }
          for (const auto& q : body.tets[ci]) {
            const auto W = [&](int k) -> const Eigen::Vector3d& {
              return w[static_cast<std::size_t>(q[static_cast<std::size_t>(k)])];
            };
            int count = 0;
            double min_clear = std::numeric_limits<double>::infinity();
            for (int k = 0; k < 4; ++k) {
              count += in[static_cast<std::size_t>(q[static_cast<std::size_t>(k)])];
              min_clear = std::min(min_clear, clear[static_cast<std::size_t>(q[static_cast<std::size_t>(k)])]);
            }
            // The centroid is within the longest edge of every corner: when the corners are
            // all farther than that from anything, it is outside too.
            double edge = 0;
            for (int a = 0; a < 4; ++a)
              for (int b2 = a + 1; b2 < 4; ++b2) edge = std::max(edge, (W(a) - W(b2)).norm());
            if (min_clear > edge + slack) continue;
            count += index.inside(0.25 * (W(0) + W(1) + W(2) + W(3))) >= 0;
            if (!count) continue;
            const double vol = std::abs((W(1) - W(0)).dot((W(2) - W(0)).cross(W(3) - W(0)))) / 6.0;
            fp.volume_cm3 += vol * 1e6 * count / 5.0;
          }
        }
      }
      // Contacts against the objects and the floor; the exact distance only near objects.
      // The exact distance only where the clearance field says an object may be within the
      // largest contact threshold.
      auto distance = [&](const Eigen::Vector3d& p) {
        double d = p.y() - index.floor;
        if (index.clearance.at(p) <= 0.25 + slack) d = std::min(d, index.surface_distance(p, 0.25));
        return d;
      };
      if (opt.contacts) fp.contacts = contacts_at(poses, t, clip.fps, distance);
      fp.foot_slide_cm = foot_slide_cm(poses, t);
      // The skeleton's lowest joint: the proxy's capsules reach a few cm past the foot joints
      // (their radii), below the floor even for real people standing on it (SAMP: 99 % of
      // frames), so the joints themselves say whether a foot went through the floor.
      double lowest = std::numeric_limits<double>::infinity();
      for (const Eigen::Vector3d& p : poses[t].position) lowest = std::min(lowest, p.y());
      if (lowest < index.floor) fp.below_floor_cm = (index.floor - lowest) * 100.0;
      if (t < actions.size()) fp.action = dominant_action(actions[t]);
    }
  });
  const std::vector<char> walking = walking_frames(poses, clip.fps);
  for (std::size_t t = 0; t < poses.size(); ++t) rep.frames[t].walking = walking[t] != 0;
  PenetrationSummary& s = rep.summary;
  s.frames = rep.frames.size();
  s.foot_sliding_cm = foot_sliding_cm(poses, clip.fps, &s.walking_frames);
  s.object_pct_frames.assign(nobj, 0.0);
  for (const auto& f : rep.frames) {
    s.pct_frames_above_0 += f.ratio > 0;
    s.pct_frames_above_1 += f.ratio > 0.01;
    s.pct_frames_above_2 += f.ratio > 0.02;
    s.pct_frames_above_5 += f.ratio > 0.05;
    s.mean_ratio += f.ratio;
    s.max_ratio = std::max(s.max_ratio, f.ratio);
    s.max_depth_cm = std::max(s.max_depth_cm, f.max_depth_cm);
    s.max_volume_cm3 = std::max(s.max_volume_cm3, f.volume_cm3);
    for (std::size_t o = 0; o < nobj; ++o) s.object_pct_frames[o] += f.object_ratio[o] > 0;
    s.pct_frames_below_floor += f.below_floor_cm > kFloorBand * 100.0;
    s.pct_frames_obstacle += f.obstacle_ratio > 0;
    s.pct_frames_target_beyond_contact += f.target_depth_cm > kTargetContactCm;
    s.max_target_depth_cm = std::max(s.max_target_depth_cm, f.target_depth_cm);
    s.max_below_floor_cm = std::max(s.max_below_floor_cm, f.below_floor_cm);
  }
  const double n = static_cast<double>(s.frames);
  for (double* v : {&s.pct_frames_above_0, &s.pct_frames_above_1, &s.pct_frames_above_2, &s.pct_frames_above_5,
                    &s.pct_frames_below_floor, &s.pct_frames_obstacle, &s.pct_frames_target_beyond_contact})
    *v *= 100.0 / n;
  for (double& v : s.object_pct_frames) v *= 100.0 / n;
  s.mean_ratio /= n;
  return rep;
}

}  // namespace waymark
