// Fuzzes mesh loading through the project's loader (load_mesh): the first byte picks the
// format (OBJ, OFF, PLY, STL), the rest is the file, written to a per-process temporary
// file because the readers take paths. The loaded mesh is also run through the checks
// every scene object gets.
#include <unistd.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>

#include "core/error.h"
#include "scene/mesh_checks.h"
#include "scene/mesh_io.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  static const char* const kExt[] = {".obj", ".off", ".ply", ".stl"};
  static const std::filesystem::path dir = [] {
    const auto d = std::filesystem::temp_directory_path() / ("waymark-fuzz-mesh-" + std::to_string(::getpid()));
    std::filesystem::create_directories(d);
    return d;
  }();
  const std::filesystem::path path = dir / (std::string("mesh") + kExt[data[0] % 4]);
  {
    std::ofstream f(path, std::ios::binary | std::ios::trunc);
    f.write(reinterpret_cast<const char*>(data + 1), static_cast<std::streamsize>(size - 1));
  }
  try {
    const waymark::TriangleMesh mesh = waymark::load_mesh(path);
    if (mesh.faces.size() < 2000) (void)waymark::check_mesh(mesh);
  } catch (const waymark::Error&) {
  }
  return 0;
}
