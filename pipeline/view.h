#pragma once
// `waymark view`: one self-contained HTML page for the outputs of `waymark generate` — the
// scene meshes, the animated body of every sample (play, pause, scrub, sample switching),
// its planned path and milestones, and the frames that penetrate the scene (from
// frames.csv). three.js and the page script are embedded in the waymark binary at build
// time (viewer/, bundled from the npm registry), so the page needs no network.
#include <filesystem>
#include <string>

namespace waymark {

// A page the size of the scene's triangles: an object with more than this many triangles
// is shown simplified (OpenMesh quadric decimation, scene/mesh_layer.h) to this many.
constexpr std::size_t kViewTriangleBudget = 20000;

struct ViewOptions {
  std::filesystem::path out_dir;  // a folder written by `waymark generate`
  std::filesystem::path scene;    // empty: the scene recorded in OUT_DIR/report.json
  std::size_t max_triangles = kViewTriangleBudget;  // per object, for display only
};

// True when this binary was built with the viewer's script (CMake option WAYMARK_VIEWER).
bool viewer_available();

// The page's HTML. Errors (missing or malformed report.json, frames.csv, sample files, a
// scene that is not the one the motions were made in) are waymark::Error naming the file.
std::string build_view_html(const ViewOptions& options);

}  // namespace waymark
