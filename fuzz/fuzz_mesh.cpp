// Fuzzes mesh loading through the project's loader: the first byte picks the format (OBJ,
// OFF, PLY, STL), the rest is the file's contents, parsed in memory by the readers that
// load_mesh uses, then welded and run through the checks every scene object gets (for
// meshes small enough to keep the run fast). Every 64th input also goes through load_mesh
// itself, via a per-process temporary file.
#include <unistd.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>

#include "core/error.h"
#include "scene/mesh_checks.h"
#include "scene/mesh_io.h"
#include "scene/mesh_layer.h"
#include "scene/mesh_readers.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  static const char* const kExt[] = {".obj", ".off", ".ply", ".stl"};
  static const std::filesystem::path dir = [] {
    const auto d = std::filesystem::temp_directory_path() / ("waymark-fuzz-mesh-" + std::to_string(::getpid()));
    std::filesystem::create_directories(d);
    return d;
  }();
  static unsigned calls = 0;
  const std::string ext = kExt[data[0] % 4];
  const std::string text(reinterpret_cast<const char*>(data + 1), size - 1);
  try {
    waymark::TriangleMesh mesh;
    if (++calls % 64 == 0) {
      const std::filesystem::path path = dir / ("mesh" + ext);
      std::ofstream(path, std::ios::binary | std::ios::trunc) << text;
      mesh = waymark::load_mesh(path);
    } else {
      mesh = waymark::HalfedgeMesh::from_soup(waymark::parse_mesh_text(text, ext, "fuzz" + ext)).triangles();
    }
    if (mesh.faces.size() < 2000) (void)waymark::check_mesh(mesh);
  } catch (const waymark::Error&) {
  }
  return 0;
}
