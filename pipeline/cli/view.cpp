// waymark view OUT_DIR: one self-contained HTML page that plays a generate folder.
#include <nlohmann/json.hpp>

#include "core/atomic_file.h"
#include "pipeline/cli/cli.h"
#include "pipeline/view.h"

namespace waymark::cli {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

struct ViewCliOptions {
  std::string out_dir, scene, page;
  std::size_t max_triangles = kViewTriangleBudget;
  bool json = false;
};

int run_view(const ViewCliOptions& o, const GlobalOptions& g, std::ostream& out) {
  ViewOptions vo;
  vo.out_dir = o.out_dir;
  vo.scene = o.scene;
  vo.max_triangles = o.max_triangles;
  const std::string html = build_view_html(vo);
  const fs::path page = o.page.empty() ? fs::path(o.out_dir) / "view.html" : fs::path(o.page);
  ensure_output_dir(fs::absolute(page).parent_path());
  write_file_atomically(page, html);
  if (o.json) {
    out << json({{"page", page.string()}, {"bytes", html.size()}}).dump() << "\n";
  } else if (!g.quiet) {
    out << "wrote " << page.string() << " (" << (html.size() + 512) / 1024
        << " KiB, self-contained: open it in a web browser)\n";
  }
  return 0;
}

}  // namespace

void add_view(CLI::App& app, const GlobalOptions& g, const Io& io, std::vector<Command>& commands) {
  auto vco = std::make_shared<ViewCliOptions>();
  CLI::App* view = app.add_subcommand("view", "Write an HTML page that plays the motions of a generate folder");
  view->add_option("OUT_DIR", vco->out_dir, "Folder written by 'waymark generate'")->required();
  view->add_option("-o,--out", vco->page, "Page to write (default OUT_DIR/view.html)");
  view->add_option("--scene", vco->scene, "Scene file (default: the one recorded in OUT_DIR/report.json)");
  view->add_option("--max-triangles", vco->max_triangles,
                   "Objects with more triangles are shown simplified to this many (display only)")
      ->capture_default_str()
      ->check(CLI::Range(std::size_t{12}, std::size_t{100000000}));
  view->add_flag("--json", vco->json, "Print the page's path and size as JSON");
  commands.push_back({view, [vco, &g, io] { return run_view(*vco, g, io.out); }});
}

}  // namespace waymark::cli
