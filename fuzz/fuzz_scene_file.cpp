// Fuzzes the scene-file parser: any bytes as a scene file. Mesh paths resolve against a
// folder that holds one real mesh (box.obj), so the parser's checks past the path run too.
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>

#include "core/error.h"
#include "scene/scene_file.h"

namespace {
std::filesystem::path scene_path() {
  static const std::filesystem::path path = [] {
    const auto dir = std::filesystem::temp_directory_path() / "waymark-fuzz-scene";
    std::filesystem::create_directories(dir);
    std::ofstream(dir / "box.obj") << "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n";
    return dir / "scene.json";
  }();
  return path;
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const waymark::SceneFile f = waymark::parse_scene_text(text, scene_path());
    (void)f.target_index();
    for (const waymark::TaskSpec& t : f.tasks)
      if (t.object < 0 || t.object >= static_cast<int>(f.objects.size())) __builtin_trap();  // tasks name real objects
    if (f.start_on && (f.start_on->object < 0 || f.start_on->object >= static_cast<int>(f.objects.size())))
      __builtin_trap();
  } catch (const waymark::Error&) {
  }
  return 0;
}
