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
  const GridGeometry2& g = plan.map->walkable.geom;
  json j;
  j["waymark_plan"] = 1;
  j["scene"] = scene.file.path.filename().string();
  j["grid"] = {{"origin", point2(g.origin)},
               {"cell", opt.voxel},
               {"width", g.width},
               {"height", g.height},
               {"voxels", {plan.map->occupancy.geom.nx, plan.map->occupancy.geom.ny, plan.map->occupancy.geom.nz}},
               {"blocked_cells", plan.map->walkable.blocked_count()},
               {"inflated_cells", plan.map->inflated.map.blocked_count()},
               {"walkable_band", {opt.min_height, opt.max_height}},
               {"body_radius", opt.body_radius}};
  // Every interaction in order (a seated start first); "target", "anchor", "approach" and
  // "anchor_candidates" repeat the first one's (the one-target form's task).
  json tasks = json::array();
  for (std::size_t i = 0; i < plan.tasks.size(); ++i) {
    const PlannedTask& t = plan.tasks[i];
    json cands = json::array();
    for (const auto& a : plan.map->anchors[i]) cands.push_back(anchor_json(a));
    tasks.push_back({{"task", t.task < 0 ? json("start") : json(t.task)},
                     {"object", scene.objects[static_cast<std::size_t>(t.object)].spec.name},
                     {"action", action_name(t.action)},
                     {"hold_s", round_to(t.hold_s, 3)},
                     {"anchor", anchor_json(t.anchor)},
                     {"anchor_index", t.anchor_index},
                     {"anchor_candidates", cands},
                     {"approach", point2(t.approach)}});
  }
  const PlannedTask& first = plan.first_task();
  j["target"] = {{"name", scene.objects[static_cast<std::size_t>(first.object)].spec.name},
                 {"action", action_name(first.action)}};
  j["anchor"] = tasks[0]["anchor"];
  j["anchor_index"] = first.anchor_index;
  j["anchor_candidates"] = tasks[0]["anchor_candidates"];
  j["approach"] = point2(first.approach);
  j["tasks"] = tasks;
  j["start"] = {{"position", point2(plan.start)},
                {"facing_deg", round_to(plan.start_facing_deg, 2)},
                {"seated", plan.seated_start}};
  if (plan.has_end) j["end"] = {{"position", point2(plan.end)}};
  json legs = json::array();
  for (const auto& leg : plan.legs) {
    json ms = json::array();
    for (const auto& m : leg.milestones)
      ms.push_back({{"position", point2(m.position)}, {"facing_deg", round_to(m.facing_deg, 2)}});
    legs.push_back({{"name", leg.name},
                    {"task", leg.task},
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

namespace {
// Text for SVG content and attributes: names come from users' scene files.
std::string xml_escape(const std::string& in) {
  std::string out;
  for (char c : in) {
    switch (c) {
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '&':
        out += "&amp;";
        break;
      case '"':
        out += "&quot;";
        break;
      default:
        out += c;
    }
  }
  return out;
}
const char* const kSamplePalette[] = {"#e377c2", "#8c564b", "#17becf", "#bcbd22", "#7f7f7f", "#ff7f0e"};
}  // namespace

std::string plan_to_svg(const Scene& scene, const ScenePlan& plan, const SvgSamples* samples) {
  const GridGeometry2& g = plan.map->walkable.geom;
  const double W = g.width * g.cell, H = g.height * g.cell;
  const double px = 100.0;  // pixels per metre
  const double top = 30;    // title band
  const std::size_t n_samples = samples ? samples->trajectories.size() : 0;
  const double width = std::max(W * px, 560.0);
  // Top-down: x to the right, z downwards in the picture (y_svg = z - origin.z), so the
  // picture matches a plan seen from above with +y towards the viewer.
  auto X = [&](double x) { return fmt((x - g.origin.x()) * px); };
  auto Z = [&](double z) { return fmt((z - g.origin.y()) * px); };
  std::ostringstream s;
  const std::string scene_name = xml_escape(scene.file.path.filename().string());
  s << "<title>Waymark plan: " << scene_name << "</title>\n";
  s << "<rect width=\"100%\" height=\"100%\" fill=\"#ffffff\"/>\n";
  s << "<text x=\"10\" y=\"20\" font-size=\"14\" font-weight=\"bold\">" << scene_name << "</text><text x=\""
    << fmt(width - 10) << "\" y=\"20\" font-size=\"12\" text-anchor=\"end\" fill=\"#555\">"
    << "top view: x → right, z ↓ down; grid " << fmt(g.cell) << " m"
    << (n_samples ? ", " + std::to_string(n_samples) + (n_samples == 1 ? " sample" : " samples") : std::string())
    << "</text>\n";
  s << "<g transform=\"translate(0," << fmt(top) << ")\">\n";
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
  runs(plan.map->inflated.map, "#f3d9b1");
  runs(plan.map->walkable, "#6b6b6b");
  for (std::size_t li = 0; li < plan.legs.size(); ++li) {
    const auto& leg = plan.legs[li];
    const char* col = leg.name == "approach" ? "#1f77b4" : "#2ca02c";
    s << "<g><title>" << xml_escape(leg.name) << " path, " << fmt(leg.length) << " m</title>"
      << "<polyline fill=\"none\" stroke=\"" << col << "\" stroke-opacity=\"0.35\" stroke-width=\"2\" points=\"";
    for (const auto& p : leg.grid_path) s << X(p.x()) << "," << Z(p.y()) << " ";
    s << "\"/>\n<polyline fill=\"none\" stroke=\"" << col << "\" stroke-width=\"3\" points=\"";
    for (const auto& p : leg.path) s << X(p.x()) << "," << Z(p.y()) << " ";
    s << "\"/></g>\n";
    for (const auto& m : leg.milestones) {
      const Eigen::Vector2d f = facing_vector(m.facing_deg) * 0.25;
      s << "<circle cx=\"" << X(m.position.x()) << "\" cy=\"" << Z(m.position.y()) << "\" r=\"5\" fill=\"" << col
        << "\"/><line x1=\"" << X(m.position.x()) << "\" y1=\"" << Z(m.position.y()) << "\" x2=\""
        << X(m.position.x() + f.x()) << "\" y2=\"" << Z(m.position.y() + f.y()) << "\" stroke=\"" << col
        << "\" stroke-width=\"2\"/>\n";
    }
  }
  for (std::size_t i = 0; i < n_samples; ++i) {
    const char* col = kSamplePalette[i % 6];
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
  // Object names at their box centres, white with a dark outline so they read on any fill.
  s << "<g font-size=\"12\" font-weight=\"bold\" fill=\"#ffffff\" stroke=\"#202020\" stroke-width=\"3\" "
       "paint-order=\"stroke\" text-anchor=\"middle\">\n";
  for (const auto& o : scene.objects) {
    const double cx = 0.5 * (o.box.min.x() + o.box.max.x()), cz = 0.5 * (o.box.min.z() + o.box.max.z());
    s << "<text x=\"" << X(cx) << "\" y=\"" << fmt((cz - g.origin.y()) * px + 4) << "\">" << xml_escape(o.spec.name)
      << "</text>\n";
  }
  s << "</g>\n";
  auto marker = [&](const Eigen::Vector2d& p, const char* colour, const char* label, double dy) {
    s << "<circle cx=\"" << X(p.x()) << "\" cy=\"" << Z(p.y()) << "\" r=\"7\" fill=\"" << colour
      << "\" stroke=\"#000\"/><text x=\"" << fmt((p.x() - g.origin.x()) * px + 10) << "\" y=\""
      << fmt((p.y() - g.origin.y()) * px + dy)
      << "\" font-size=\"12\" fill=\"#000\" stroke=\"#fff\" stroke-width=\"3\" paint-order=\"stroke\">" << label
      << "</text>\n";
  };
  // One interaction: "target". A chain: its interactions numbered in order (a seated start
  // is "start").
  const bool chain = plan.tasks.size() > 1 || plan.seated_start;
  if (!plan.seated_start) marker(plan.start, "#ffffff", "start", 4);
  int number = 0;
  for (const PlannedTask& t : plan.tasks) {
    const std::string name = xml_escape(scene.objects[static_cast<std::size_t>(t.object)].spec.name);
    const std::string label = !chain ? std::string("target")
                              : t.task < 0 ? "start: " + std::string(action_name(t.action)) + " on " + name
                                           : std::to_string(++number) + ": " + action_name(t.action) + " on " + name;
    marker({t.anchor.position.x(), t.anchor.position.z()}, "#d62728", label.c_str(), -6);
    marker(t.approach, "#ff9896", "approach", 14);
  }
  if (plan.has_end) marker(plan.end, "#9467bd", "end", 4);
  s << "</g>\n";

  // Legend under the map: entries flow left to right and wrap before the right edge (the
  // page is at least 560 px wide, narrow rooms included), then the sample colours, then the
  // 1 m scale bar on its own row. Text width is estimated at 7 px per character (12 px
  // sans-serif).
  constexpr double kCharPx = 7.0, kRowPx = 20.0, kMarginPx = 10.0;
  double ly = top + H * px + kRowPx;
  double lx = kMarginPx;
  std::ostringstream lg;
  lg << "<g font-size=\"12\">\n";
  // Moves to the next row when an entry `w` pixels wide would cross the right margin.
  auto place = [&](double w) {
    if (lx > kMarginPx && lx + w > width - kMarginPx) {
      ly += kRowPx;
      lx = kMarginPx;
    }
  };
  auto text_px = [&](const std::string& label) { return kCharPx * static_cast<double>(label.size()); };
  auto swatch = [&](const char* colour, const std::string& label) {
    place(16 + text_px(label));
    lg << "<rect x=\"" << fmt(lx) << "\" y=\"" << fmt(ly - 10) << "\" width=\"12\" height=\"12\" fill=\"" << colour
       << "\"/><text x=\"" << fmt(lx + 16) << "\" y=\"" << fmt(ly) << "\">" << label << "</text>\n";
    lx += 26 + text_px(label);
  };
  auto line = [&](const char* colour, double w, const std::string& label) {
    place(28 + text_px(label));
    lg << "<line x1=\"" << fmt(lx) << "\" y1=\"" << fmt(ly - 4) << "\" x2=\"" << fmt(lx + 24) << "\" y2=\""
       << fmt(ly - 4) << "\" stroke=\"" << colour << "\" stroke-width=\"" << fmt(w) << "\"/><text x=\"" << fmt(lx + 28)
       << "\" y=\"" << fmt(ly) << "\">" << label << "</text>\n";
    lx += 38 + text_px(label);
  };
  auto dot = [&](const char* colour, const std::string& label) {
    place(16 + text_px(label));
    lg << "<circle cx=\"" << fmt(lx + 6) << "\" cy=\"" << fmt(ly - 4) << "\" r=\"6\" fill=\"" << colour
       << "\" stroke=\"#000\"/><text x=\"" << fmt(lx + 16) << "\" y=\"" << fmt(ly) << "\">" << label << "</text>\n";
    lx += 26 + text_px(label);
  };
  swatch("#6b6b6b", "blocked");
  swatch("#f3d9b1", "body radius");
  line("#1f77b4", 3, "approach path");
  line("#2ca02c", 3, "leaving path");
  {
    const std::string label = "guide milestone (tick: facing)";
    place(14 + text_px(label));
    lg << "<circle cx=\"" << fmt(lx + 5) << "\" cy=\"" << fmt(ly - 4) << "\" r=\"5\" fill=\"#1f77b4\"/><text x=\""
       << fmt(lx + 14) << "\" y=\"" << fmt(ly) << "\">" << label << "</text>\n";
    lx += 24 + text_px(label);
  }
  if (!plan.seated_start) dot("#ffffff", "start");
  dot("#d62728", chain ? "interaction (anchor), in order" : "target (anchor)");
  dot("#ff9896", "approach");
  if (plan.has_end) dot("#9467bd", "end");
  for (std::size_t i = 0; i < n_samples; ++i) {
    const std::string label = "sample " + std::to_string(i);
    if (i == 0) {
      ly += kRowPx;
      lx = kMarginPx;
    }
    place(28 + text_px(label));
    const char* col = kSamplePalette[i % 6];
    lg << "<line x1=\"" << fmt(lx) << "\" y1=\"" << fmt(ly - 4) << "\" x2=\"" << fmt(lx + 24) << "\" y2=\""
       << fmt(ly - 4) << "\" stroke=\"" << col << "\" stroke-width=\"2\"/><rect x=\"" << fmt(lx + 9) << "\" y=\""
       << fmt(ly - 7) << "\" width=\"6\" height=\"6\" fill=\"" << col << "\"/><text x=\"" << fmt(lx + 28) << "\" y=\""
       << fmt(ly) << "\">" << label << "</text>\n";
    lx += 38 + text_px(label);
  }
  ly += kRowPx;
  lg << "<line x1=\"" << fmt(width - kMarginPx - px) << "\" y1=\"" << fmt(ly - 4) << "\" x2=\"" << fmt(width - kMarginPx)
     << "\" y2=\"" << fmt(ly - 4) << "\" stroke=\"#000\" stroke-width=\"3\"/><text x=\"" << fmt(width - 16 - px)
     << "\" y=\"" << fmt(ly) << "\" text-anchor=\"end\">scale 1 m</text>\n";
  lg << "</g>\n";
  const double height = ly + kMarginPx;
  std::ostringstream svg;
  svg << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << fmt(width) << "\" height=\"" << fmt(height)
      << "\" viewBox=\"0 0 " << fmt(width) << " " << fmt(height) << "\" font-family=\"sans-serif\">\n";
  svg << s.str() << lg.str() << "</svg>\n";
  return svg.str();

}

}  // namespace waymark
