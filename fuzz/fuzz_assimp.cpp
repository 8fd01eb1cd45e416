// Fuzzes the files that reach assimp: glTF, GLB and FBX, as scene meshes (load_mesh) and as
// characters (read_character, then the skeleton mapping). The first byte picks the format,
// the rest is the file. assimp runs in a child process (core/contained.h): its crashes and
// hangs must come back as waymark::Error, never take this process down.
#include <unistd.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>

#include "core/error.h"
#include "motion/character.h"
#include "scene/mesh_io.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  static const char* const kExt[] = {".glb", ".gltf", ".fbx"};
  static const std::filesystem::path dir = [] {
    const auto d = std::filesystem::temp_directory_path() / ("waymark-fuzz-assimp-" + std::to_string(::getpid()));
    std::filesystem::create_directories(d);
    return d;
  }();
  const std::filesystem::path path = dir / (std::string("input") + kExt[data[0] % 3]);
  std::ofstream(path, std::ios::binary | std::ios::trunc).write(reinterpret_cast<const char*>(data + 1),
                                                               static_cast<std::streamsize>(size - 1));
  try {
    (void)waymark::load_mesh(path);
  } catch (const waymark::Error&) {
  }
  try {
    (void)waymark::read_character(path);
  } catch (const waymark::Error&) {
  }
  return 0;
}
