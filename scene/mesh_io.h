#pragma once
// Mesh loading: OBJ, OFF, PLY, STL through Waymark's own readers (mesh_readers.h); glTF,
// GLB, FBX through assimp. The result is in the file's own frame and units, polygons
// triangulated, identical vertices welded. Errors (missing file, unknown extension, parse failure, no triangles,
// non-finite coordinates) are waymark::Error naming the file.
#include <filesystem>

#include "scene/mesh.h"

namespace waymark {

TriangleMesh load_mesh(const std::filesystem::path& path);

// Lower-case extensions load_mesh accepts, e.g. ".obj".
bool is_supported_mesh_extension(const std::string& extension);

}  // namespace waymark
