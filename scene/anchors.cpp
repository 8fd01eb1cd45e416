#include "scene/anchors.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>

#include "core/error.h"
#include "scene/scene.h"
#include "scene/walkable_map.h"

namespace waymark {

namespace {

struct HeightField {
  Eigen::Vector2d origin;
  double cell = 0.02;
  int w = 0, h = 0;
  std::vector<double> top;       // -inf where no geometry
  std::vector<double> normal_y;  // |n.y| of the triangle giving the top
  std::size_t idx(int c, int r) const { return static_cast<std::size_t>(r) * w + c; }
  Eigen::Vector2d centre(int c, int r) const { return origin + cell * Eigen::Vector2d(c + 0.5, r + 0.5); }
};

// `margin` empty cells surround the mesh so that region closing and erosion see the
// object's outer edge as an edge.
HeightField top_height_field(const TriangleMesh& mesh, double cell, int margin) {
  Aabb3 b = bounds(mesh);
  HeightField hf;
  hf.cell = cell;
  hf.origin = Eigen::Vector2d(b.min.x() - margin * cell, b.min.z() - margin * cell);
  hf.w = static_cast<int>(std::ceil((b.max.x() - b.min.x()) / cell)) + 2 * margin;
  hf.h = static_cast<int>(std::ceil((b.max.z() - b.min.z()) / cell)) + 2 * margin;
  hf.top.assign(static_cast<std::size_t>(hf.w) * hf.h, -std::numeric_limits<double>::infinity());
  hf.normal_y.assign(hf.top.size(), 0.0);
  for (const auto& f : mesh.faces) {
    const Eigen::Vector3d& a = mesh.vertices[static_cast<std::size_t>(f[0])];
    const Eigen::Vector3d& bb = mesh.vertices[static_cast<std::size_t>(f[1])];
    const Eigen::Vector3d& c = mesh.vertices[static_cast<std::size_t>(f[2])];
    Eigen::Vector3d n = (bb - a).cross(c - a);
    double nn = n.norm();
    if (nn == 0 || n.y() == 0) continue;
    const double ny = std::abs(n.y()) / nn;
    Eigen::Vector2d p0(a.x(), a.z()), p1(bb.x(), bb.z()), p2(c.x(), c.z());
    double area2 = (p1 - p0).x() * (p2 - p0).y() - (p1 - p0).y() * (p2 - p0).x();
    int c0 = std::max(0, static_cast<int>(std::floor((std::min({p0.x(), p1.x(), p2.x()}) - hf.origin.x()) / cell)));
    int c1 =
        std::min(hf.w - 1, static_cast<int>(std::floor((std::max({p0.x(), p1.x(), p2.x()}) - hf.origin.x()) / cell)));
    int r0 = std::max(0, static_cast<int>(std::floor((std::min({p0.y(), p1.y(), p2.y()}) - hf.origin.y()) / cell)));
    int r1 =
        std::min(hf.h - 1, static_cast<int>(std::floor((std::max({p0.y(), p1.y(), p2.y()}) - hf.origin.y()) / cell)));
    for (int r = r0; r <= r1; ++r)
      for (int col = c0; col <= c1; ++col) {
        Eigen::Vector2d q = hf.centre(col, r);
        auto ef = [](const Eigen::Vector2d& u, const Eigen::Vector2d& v, const Eigen::Vector2d& p) {
          return (v.x() - u.x()) * (p.y() - u.y()) - (v.y() - u.y()) * (p.x() - u.x());
        };
        double e0 = ef(p0, p1, q), e1 = ef(p1, p2, q), e2 = ef(p2, p0, q);
        bool in = area2 > 0 ? (e0 >= 0 && e1 >= 0 && e2 >= 0) : (e0 <= 0 && e1 <= 0 && e2 <= 0);
        if (!in) continue;
        double y = a.y() - (n.x() * (q.x() - a.x()) + n.z() * (q.y() - a.z())) / n.y();
        std::size_t i = hf.idx(col, r);
        if (y > hf.top[i]) {
          hf.top[i] = y;
          hf.normal_y[i] = ny;
        }
      }
  }
  return hf;
}

struct Region {
  std::vector<int> cells;    // indices into the height field
  std::vector<int> fitting;  // cells where the footprint fits
  double height = 0;         // mean surface height (world y)
};

}  // namespace

std::vector<Anchor> find_anchors(const TriangleMesh& mesh, Action action, double floor,
                                 const std::optional<Eigen::Vector2d>& approach_hint, const AnchorFinderOptions& opt,
                                 std::string* why) {
  const bool lie = action == Action::Lie;
  const double hmin = lie ? 0.25 : 0.20, hmax = lie ? 0.90 : 0.80;
  const double footprint = lie ? 0.20 : 0.12;
  std::vector<Anchor> out;
  if (mesh.empty()) {
    if (why) *why = "the mesh is empty";
    return out;
  }
  const int kBridge = 3;
  HeightField hf = top_height_field(mesh, opt.cell, kBridge + static_cast<int>(std::ceil(footprint / opt.cell)) + 2);
  const std::size_t n = hf.top.size();

  // 1. Seat-like cells and their regions (heights within 5 cm, gaps up to kBridge cells).
  std::vector<int> label(n, -1);
  std::vector<Region> regions;
  // Upholstered surfaces bulge: a lying surface is made of cushions whose tops tilt up to 36°
  // toward their seams (Poly Haven's sofa_03: at 0.9 its seat is three 0.54 m pieces, at 0.8
  // one 1.78 m seat). A seat keeps the stricter test (SAMP's seats are tuned on it).
  const double min_normal_y = lie ? 0.8 : 0.9;
  auto seat_like = [&](std::size_t i) {
    double hgt = hf.top[i] - floor;
    return std::isfinite(hf.top[i]) && hgt >= hmin && hgt <= hmax && hf.normal_y[i] >= min_normal_y;
  };
  for (int r = 0; r < hf.h; ++r)
    for (int c = 0; c < hf.w; ++c) {
      std::size_t s = hf.idx(c, r);
      if (label[s] >= 0 || !seat_like(s)) continue;
      Region reg;
      std::vector<int> stack{static_cast<int>(s)};
      label[s] = static_cast<int>(regions.size());
      while (!stack.empty()) {
        int i = stack.back();
        stack.pop_back();
        reg.cells.push_back(i);
        int ci = i % hf.w, ri = i / hf.w;
        // Neighbours up to kBridge cells away, so seams between cushions (a few cm of
        // lower or steep surface) do not split a seat.
        for (int dr = -kBridge; dr <= kBridge; ++dr)
          for (int dc = -kBridge; dc <= kBridge; ++dc) {
            int cc = ci + dc, rr = ri + dr;
            if (cc < 0 || rr < 0 || cc >= hf.w || rr >= hf.h) continue;
            std::size_t j = hf.idx(cc, rr);
            if (label[j] >= 0 || !seat_like(j)) continue;
            if (std::abs(hf.top[j] - hf.top[static_cast<std::size_t>(i)]) > 0.05) continue;
            label[j] = label[s];
            stack.push_back(static_cast<int>(j));
          }
      }
      std::sort(reg.cells.begin(), reg.cells.end());
      regions.push_back(std::move(reg));
    }
  if (regions.empty()) {
    if (why)
      *why = "no near-horizontal surface between " + std::to_string(hmin).substr(0, 4) + " and " +
             std::to_string(hmax).substr(0, 4) + " m above the floor";
    return out;
  }

  // 2. Erode each region by the footprint: cells at least `footprint` from any cell outside.
  struct Scored {
    std::size_t region;
    double score;
    Eigen::Vector2d centroid, back;
    bool has_back;
  };
  // The back: cells within 0.6 m of the seat that rise 0.15 m above it, weighted by how
  // much; it counts when it is one-sided (armrests on both sides cancel out).
  auto find_back = [&](const Region& reg, const Eigen::Vector2d& centroid, Eigen::Vector2d* back) {
    *back = Eigen::Vector2d::Zero();
    double weight = 0;
    for (std::size_t i = 0; i < n; ++i) {
      if (!std::isfinite(hf.top[i]) || hf.top[i] < reg.height + 0.15) continue;
      Eigen::Vector2d d = hf.centre(static_cast<int>(i) % hf.w, static_cast<int>(i) / hf.w) - centroid;
      double dist = d.norm();
      if (dist > 0.6 || dist < 1e-6) continue;
      *back += (hf.top[i] - reg.height) * d / dist;
      weight += hf.top[i] - reg.height;
    }
    return weight > 0 && back->norm() > 0.3 * weight;
  };
  std::vector<Scored> usable;
  for (std::size_t ri = 0; ri < regions.size(); ++ri) {
    Region& reg = regions[ri];
    std::vector<std::uint8_t> member(n, 0);
    double hsum = 0;
    for (int i : reg.cells) {
      member[static_cast<std::size_t>(i)] = 1;
      hsum += hf.top[static_cast<std::size_t>(i)];
    }
    reg.height = hsum / static_cast<double>(reg.cells.size());
    // Close the region (dilate, then erode, by kBridge cells) so the seams it bridged do
    // not count as edges, then keep the cells at least `footprint` inside it.
    const double b2 = static_cast<double>(kBridge) * kBridge;
    std::vector<double> to_member = squared_distance_transform(member, hf.w, hf.h, 1);
    std::vector<std::uint8_t> outside(n, 0);
    for (std::size_t i = 0; i < n; ++i) outside[i] = to_member[i] > b2 ? 1 : 0;
    std::vector<double> d2 = squared_distance_transform(outside, hf.w, hf.h, 1);
    const double need = footprint / opt.cell + kBridge;
    for (int i : reg.cells)
      if (d2[static_cast<std::size_t>(i)] >= need * need) reg.fitting.push_back(i);
    if (reg.fitting.empty()) continue;
    const double area = static_cast<double>(reg.cells.size()) * opt.cell * opt.cell;
    const double hgt = reg.height - floor;
    double score = std::min(area, lie ? 4.0 : 0.6);
    if (!lie && (hgt < 0.35 || hgt > 0.75)) score *= 0.5;
    if (lie) {
      // Long extent along the principal axis.
      Eigen::Vector2d mean = Eigen::Vector2d::Zero();
      for (int i : reg.cells) mean += hf.centre(i % hf.w, i / hf.w);
      mean /= static_cast<double>(reg.cells.size());
      double lo = 1e9, hi = -1e9;
      Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
      for (int i : reg.cells) {
        Eigen::Vector2d d = hf.centre(i % hf.w, i / hf.w) - mean;
        cov += d * d.transpose();
      }
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(cov);
      Eigen::Vector2d axis = es.eigenvectors().col(1);
      for (int i : reg.cells) {
        double t = (hf.centre(i % hf.w, i / hf.w) - mean).dot(axis);
        lo = std::min(lo, t);
        hi = std::max(hi, t);
      }
      if (hi - lo < 1.4) continue;
    }
    Eigen::Vector2d centroid = Eigen::Vector2d::Zero();
    for (int i : reg.fitting) centroid += hf.centre(i % hf.w, i / hf.w);
    centroid /= static_cast<double>(reg.fitting.size());
    Eigen::Vector2d back;
    const bool has_back = find_back(reg, centroid, &back);
    // A seat with a back beats a backless ledge (e.g. the top of a low sofa back).
    if (!lie && has_back) score *= 2.0;
    usable.push_back({ri, score, centroid, back, has_back});
  }
  if (usable.empty()) {
    if (why)
      *why = lie ? "no surface at lying height is large enough to lie on (at least 1.4 m long and 0.4 m wide)"
                 : "no surface at sitting height is wide enough to sit on (a 0.24 m wide seat)";
    return out;
  }
  std::stable_sort(usable.begin(), usable.end(), [](const Scored& a, const Scored& b) { return a.score > b.score; });

  for (const Scored& sc : usable) {
    const Region& reg = regions[sc.region];
    const Eigen::Vector2d centroid = sc.centroid;
    const Eigen::Vector2d back = sc.back;
    const bool has_back = sc.has_back;
    Eigen::Vector2d facing;
    if (has_back) {
      facing = -back.normalized();
    } else {
      // No back: face towards the approach; on an elongated seat (a bench, a step) sit
      // across it, on the side of the approach.
      Eigen::Vector2d towards = approach_hint && (*approach_hint - centroid).norm() > 1e-6
                                    ? Eigen::Vector2d((*approach_hint - centroid).normalized())
                                    : Eigen::Vector2d(0, 1);
      Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
      for (int i : reg.fitting) {
        Eigen::Vector2d d = hf.centre(i % hf.w, i / hf.w) - centroid;
        cov += d * d.transpose();
      }
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(cov);
      if (es.eigenvalues()(1) > 2.25 * es.eigenvalues()(0) + 1e-12) {
        Eigen::Vector2d minor = es.eigenvectors().col(0).normalized();
        facing = minor.dot(towards) >= 0 ? minor : Eigen::Vector2d(-minor);
      } else {
        facing = towards;
      }
    }
    const double surface = reg.height;

    // Positions along an axis: the middle first, then every `candidate_spacing` outwards
    // while inside [lo, hi].
    auto spread = [&](double lo, double hi) {
      std::vector<double> t{0.5 * (lo + hi)};
      for (int k = 1; k < 20; ++k) {
        bool any = false;
        for (int sgn : {-1, 1}) {
          double v = 0.5 * (lo + hi) + sgn * k * opt.candidate_spacing;
          if (v >= lo - 1e-9 && v <= hi + 1e-9) {
            t.push_back(v);
            any = true;
          }
        }
        if (!any) break;
      }
      return t;
    };

    if (lie) {
      Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
      for (int i : reg.fitting) {
        Eigen::Vector2d d = hf.centre(i % hf.w, i / hf.w) - centroid;
        cov += d * d.transpose();
      }
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(cov);
      Eigen::Vector2d axis = es.eigenvectors().col(1).normalized();
      double lo = 1e9, hi = -1e9;
      for (int i : reg.fitting) {
        double t = (hf.centre(i % hf.w, i / hf.w) - centroid).dot(axis);
        lo = std::min(lo, t);
        hi = std::max(hi, t);
      }
      // On long surfaces the pelvis may be anywhere that leaves room for the legs and the
      // upper body (the head may rest on an armrest): 0.3 m inside the fitting cells,
      // which already keep 0.2 m from the edge.
      for (double t : spread(std::min(lo + 0.3, 0.5 * (lo + hi)), std::max(hi - 0.3, 0.5 * (lo + hi)))) {
        for (int sgn : {1, -1}) {
          Anchor a;
          Eigen::Vector2d p = centroid + t * axis;
          a.position = Eigen::Vector3d(p.x(), surface + opt.pelvis_offset_lie, p.y());
          a.facing_deg = facing_deg_of(sgn * axis);
          a.surface_height = surface - floor;
          a.score = sc.score;
          a.source = "finder";
          out.push_back(a);
        }
      }
      continue;
    }

    // 4. Sitting positions spread along the seat (perpendicular to the facing).
    Eigen::Vector2d side(facing.y(), -facing.x());
    double lo = 1e9, hi = -1e9;
    for (int i : reg.fitting) {
      double t = (hf.centre(i % hf.w, i / hf.w) - centroid).dot(side);
      lo = std::min(lo, t);
      hi = std::max(hi, t);
    }
    const std::vector<double> offsets = spread(lo, hi);
    for (double t : offsets) {
      // Depth centre of the fitting cells at this position along the seat.
      double dsum = 0;
      int dn = 0;
      for (int i : reg.fitting) {
        Eigen::Vector2d d = hf.centre(i % hf.w, i / hf.w) - centroid;
        if (std::abs(d.dot(side) - t) <= opt.cell) {
          dsum += d.dot(facing);
          ++dn;
        }
      }
      double depth = dn ? dsum / dn : 0.0;
      Eigen::Vector2d p = centroid + t * side + depth * facing;
      Anchor a;
      a.position = Eigen::Vector3d(p.x(), surface + opt.pelvis_offset_sit, p.y());
      a.facing_deg = facing_deg_of(facing);
      a.surface_height = surface - floor;
      a.score = sc.score;
      a.source = "finder";
      out.push_back(a);
    }
  }
  return out;
}

std::vector<Anchor> task_anchors(const Scene& scene, const TaskSpec& task, const std::string& what,
                                 const std::optional<Eigen::Vector2d>& approach_hint,
                                 const AnchorFinderOptions& options) {
  if (task.object < 0 || task.object >= static_cast<int>(scene.objects.size()))
    throw Error(scene.file.path.string() + ": " + what + ": no such object", ErrorKind::Plan);
  const SceneObject& t = scene.objects[static_cast<std::size_t>(task.object)];
  if (task.anchor) {
    Anchor a;
    a.position = task.anchor->position;
    a.facing_deg = task.anchor->facing_deg;
    a.surface_height = a.position.y() - scene.file.floor;
    a.score = 1;
    a.source = "scene file";
    return {a};
  }
  std::string why;
  std::vector<Anchor> found = find_anchors(t.world, task.action, scene.file.floor, approach_hint, options, &why);
  if (found.empty())
    throw Error(scene.file.path.string() + ": " + what + "object \"" + t.spec.name + "\" has no usable anchor to " +
                    action_name(task.action) + " on: " + why + " (give one with \"anchor\" in the scene file)",
                ErrorKind::Plan);
  return found;
}

std::vector<Anchor> target_anchors(const Scene& scene, const AnchorFinderOptions& options) {
  if (scene.file.tasks.empty())
    throw Error(scene.file.path.string() + ": no object has \"target\": true", ErrorKind::Plan);
  std::optional<Eigen::Vector2d> hint;
  if (scene.file.start) hint = scene.file.start->position;
  return task_anchors(scene, scene.file.tasks.front(), scene.file.task_list ? "tasks[0]: " : "target ", hint,
                      options);
}

}  // namespace waymark
