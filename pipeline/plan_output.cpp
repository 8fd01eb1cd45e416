#include "pipeline/plan_output.h"

#include <cmath>
#include <iomanip>
#include <sstream>

namespace waymark {
using nlohmann::json;

double round_to(double v, int digits) {
  const double k = std::pow(10.0, digits);
  double r = std::round(v * k) / k;
  return r == 0 ? 0.0 : r;  // no "-0"
}

namespace {
json point2(const Eigen::Vector2d& p) { return json::array({round_to(p.x(), 4), round_to(p.y(), 4)}); }
json points2(const std::vector<Eigen::Vector2d>& ps) {
  json a = json::array();
  for (const auto& p : ps) a.push_back(point2(p));
  return a;
}
json anchor_json(const Anchor& a) {
  return {{"position", {round_to(a.position.x(), 4), round_to(a.position.y(), 4), round_to(a.position.z(), 4)}},
          {"facing_deg", round_to(a.facing_deg, 2)},
          {"surface_height", round_to(a.surface_height, 4)},
          {"score", round_to(a.score, 4)},
          {"source", a.source}};
}
}  // namespace

json plan_to_json(const Scene& scene, const ScenePlan& plan, const PlanOptions& opt, const TimingContext* timing) {
  const GridGeometry2& g = plan.walkable.geom;
  json j;
  j["waymark_plan"] = 1;
  j["scene"] = scene.file.path.filename().string();
  j["grid"] = {{"origin", point2(g.origin)},
               {"cell", opt.voxel},
               {"width", g.width},
               {"height", g.height},
               {"voxels", {plan.occupancy.geom.nx, plan.occupancy.geom.ny, plan.occupancy.geom.nz}},
               {"blocked_cells", plan.walkable.blocked_count()},
               {"inflated_cells", plan.inflated.map.blocked_count()},
               {"walkable_band", {opt.min_height, opt.max_height}},
               {"body_radius", opt.body_radius}};
  j["target"] = {{"name", scene.target()->spec.name}, {"action", action_name(scene.target()->spec.action)}};
  json cands = json::array();
  for (const auto& a : plan.anchors) cands.push_back(anchor_json(a));
  j["anchor"] = anchor_json(plan.anchor);
  j["anchor_index"] = opt.anchor_index;
  j["anchor_candidates"] = cands;
  j["approach"] = point2(plan.approach);
  j["start"] = {{"position", point2(plan.start)}, {"facing_deg", round_to(plan.start_facing_deg, 2)}};
  if (plan.has_end) j["end"] = {{"position", point2(plan.end)}};
  json legs = json::array();
  for (const auto& leg : plan.legs) {
    json ms = json::array();
    for (const auto& m : leg.milestones)
      ms.push_back({{"position", point2(m.position)}, {"facing_deg", round_to(m.facing_deg, 2)}});
    legs.push_back({{"name", leg.name},
                    {"length_m", round_to(leg.length, 4)},
                    {"expanded", leg.expanded},
                    {"path", points2(leg.path)},
                    {"grid_path_cells", leg.grid_path.size()},
                    {"milestones", ms},
                    {"milestone_count", ms.size()}});
  }
  j["legs"] = legs;
  j["milestone_spacing_m"] = opt.milestones.spacing;
  j["warnings"] = plan.warnings;
  if (timing) {
    json t = json::object();
    for (const auto& [name, secs] : timing->stages()) t[name + "_ms"] = round_to(secs * 1000.0, 3);
    j["timings"] = t;
  }
  return j;
}

namespace {

std::string fmt(double v) {
  std::ostringstream s;
  s << std::fixed << std::setprecision(3) << round_to(v, 3);
  return s.str();
}

}  // namespace

std::string plan_to_svg(const Scene& scene, const ScenePlan& plan, const SvgSamples* samples) {
  const GridGeometry2& g = plan.walkable.geom;
  const double W = g.width * g.cell, H = g.height * g.cell;
  const double px = 100.0;  // pixels per metre
  // Top-down: x to the right, z downwards in the picture (y_svg = z - origin.z), so the
  // picture matches a plan seen from above with +y towards the viewer.
  auto X = [&](double x) { return fmt((x - g.origin.x()) * px); };
  auto Z = [&](double z) { return fmt((z - g.origin.y()) * px); };
  std::ostringstream s;
  s << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << fmt(W * px) << "\" height=\"" << fmt(H * px + 40)
    << "\" viewBox=\"0 0 " << fmt(W * px) << " " << fmt(H * px + 40) << "\">\n";
  s << "<title>Waymark plan: " << scene.file.path.filename().string() << "</title>\n";
  s << "<rect width=\"100%\" height=\"100%\" fill=\"#ffffff\"/>\n";
  // Cells as horizontal runs: inflation first, then blocked on top.
  auto runs = [&](const WalkableMap& m, const char* colour) {
    s << "<g fill=\"" << colour << "\" shape-rendering=\"crispEdges\">\n";
    for (int r = 0; r < g.height; ++r) {
      int c = 0;
      while (c < g.width) {
        if (!m.is_blocked(c, r)) {
          ++c;
          continue;
        }
        int e = c;
        while (e < g.width && m.is_blocked(e, r)) ++e;
        s << "<rect x=\"" << fmt(c * g.cell * px) << "\" y=\"" << fmt(r * g.cell * px) << "\" width=\""
          << fmt((e - c) * g.cell * px) << "\" height=\"" << fmt(g.cell * px) << "\"/>\n";
        c = e;
      }
    }
    s << "</g>\n";
  };
  runs(plan.inflated.map, "#f3d9b1");
  runs(plan.walkable, "#6b6b6b");
  // Object names at their box centres.
  s << "<g font-family=\"sans-serif\" font-size=\"12\" fill=\"#202020\" text-anchor=\"middle\">\n";
  for (const auto& o : scene.objects) {
    const double cx = 0.5 * (o.box.min.x() + o.box.max.x()), cz = 0.5 * (o.box.min.z() + o.box.max.z());
    s << "<text x=\"" << X(cx) << "\" y=\"" << Z(cz) << "\">" << o.spec.name << "</text>\n";
  }
  s << "</g>\n";
  const char* colours[] = {"#1f77b4", "#2ca02c"};
  for (std::size_t li = 0; li < plan.legs.size(); ++li) {
    const auto& leg = plan.legs[li];
    const char* col = colours[li % 2];
    s << "<polyline fill=\"none\" stroke=\"" << col << "\" stroke-opacity=\"0.35\" stroke-width=\"2\" points=\"";
    for (const auto& p : leg.grid_path) s << X(p.x()) << "," << Z(p.y()) << " ";
    s << "\"/>\n<polyline fill=\"none\" stroke=\"" << col << "\" stroke-width=\"3\" points=\"";
    for (const auto& p : leg.path) s << X(p.x()) << "," << Z(p.y()) << " ";
    s << "\"/>\n";
    for (const auto& m : leg.milestones) {
      const Eigen::Vector2d f = facing_vector(m.facing_deg) * 0.25;
      s << "<circle cx=\"" << X(m.position.x()) << "\" cy=\"" << Z(m.position.y()) << "\" r=\"5\" fill=\"" << col
        << "\"/><line x1=\"" << X(m.position.x()) << "\" y1=\"" << Z(m.position.y()) << "\" x2=\""
        << X(m.position.x() + f.x()) << "\" y2=\"" << Z(m.position.y() + f.y()) << "\" stroke=\"" << col
        << "\" stroke-width=\"2\"/>\n";
    }
  }
  if (samples) {
    const char* palette[] = {"#e377c2", "#8c564b", "#17becf", "#bcbd22", "#7f7f7f", "#ff7f0e"};
    for (std::size_t i = 0; i < samples->trajectories.size(); ++i) {
      const char* col = palette[i % 6];
      s << "<g><title>sample " << i << "</title><polyline fill=\"none\" stroke=\"" << col
        << "\" stroke-width=\"1.5\" points=\"";
      for (const auto& p : samples->trajectories[i]) s << X(p.x()) << "," << Z(p.y()) << " ";
      s << "\"/>\n";
      if (i < samples->milestones.size())
        for (const auto& m : samples->milestones[i])
          s << "<rect x=\"" << fmt((m.x() - g.origin.x()) * px - 3) << "\" y=\"" << fmt((m.y() - g.origin.y()) * px - 3)
            << "\" width=\"6\" height=\"6\" fill=\"" << col << "\"/>";
      s << "</g>\n";
    }
  }
  auto marker = [&](const Eigen::Vector2d& p, const char* colour, const char* label) {
    s << "<circle cx=\"" << X(p.x()) << "\" cy=\"" << Z(p.y()) << "\" r=\"8\" fill=\"" << colour
      << "\" stroke=\"#000\"/><text x=\"" << X(p.x()) << "\" y=\"" << fmt((p.y() - g.origin.y()) * px - 12)
      << "\" font-family=\"sans-serif\" font-size=\"13\" text-anchor=\"middle\">" << label << "</text>\n";
  };
  marker(plan.start, "#2ca02c", "start");
  marker({plan.anchor.position.x(), plan.anchor.position.z()}, "#d62728", "target");
  marker(plan.approach, "#ff9896", "approach");
  if (plan.has_end) marker(plan.end, "#9467bd", "end");
  // Legend and a 1 m scale bar under the map.
  const double ly = H * px + 24;
  s << "<g font-family=\"sans-serif\" font-size=\"12\">\n"
    << "<rect x=\"10\" y=\"" << fmt(ly - 10) << "\" width=\"12\" height=\"12\" fill=\"#6b6b6b\"/><text x=\"26\" y=\""
    << fmt(ly) << "\">blocked</text>\n"
    << "<rect x=\"90\" y=\"" << fmt(ly - 10) << "\" width=\"12\" height=\"12\" fill=\"#f3d9b1\"/><text x=\"106\" y=\""
    << fmt(ly) << "\">body radius</text>\n"
    << "<line x1=\"200\" y1=\"" << fmt(ly - 4) << "\" x2=\"230\" y2=\"" << fmt(ly - 4)
    << "\" stroke=\"#1f77b4\" stroke-width=\"3\"/><text x=\"236\" y=\"" << fmt(ly) << "\">approach path</text>\n"
    << "<line x1=\"330\" y1=\"" << fmt(ly - 4) << "\" x2=\"360\" y2=\"" << fmt(ly - 4)
    << "\" stroke=\"#2ca02c\" stroke-width=\"3\"/><text x=\"366\" y=\"" << fmt(ly) << "\">leaving path</text>\n"
    << "<line x1=\"" << fmt(W * px - 10 - px) << "\" y1=\"" << fmt(ly - 4) << "\" x2=\"" << fmt(W * px - 10)
    << "\" y2=\"" << fmt(ly - 4) << "\" stroke=\"#000\" stroke-width=\"3\"/><text x=\"" << fmt(W * px - 10 - px / 2)
    << "\" y=\"" << fmt(ly + 12) << "\" text-anchor=\"middle\">1 m</text>\n</g>\n";
  s << "</svg>\n";
  return s.str();
}

}  // namespace waymark
