#pragma once
// Readers of the four simple mesh formats: OBJ (v / f, any index form, negative indices),
// OFF (and COFF / NOFF), PLY (ASCII, binary little and big endian; any extra elements and
// properties), STL (ASCII and binary). Polygons are fan-triangulated; nothing is welded
// (load_mesh does that). Every count, index and length in the file is checked against the
// file before use: a malformed file is an Error naming the file and the line or element.
#include <filesystem>
#include <string>

#include "scene/mesh.h"

namespace waymark {

// `lower_extension` is ".obj", ".off", ".ply" or ".stl".
TriangleMesh read_mesh_file(const std::filesystem::path& path, const std::string& lower_extension);
// The same for a file's contents already in memory (`path` names it in errors; fuzzers).
TriangleMesh parse_mesh_text(const std::string& text, const std::string& lower_extension,
                             const std::filesystem::path& path);

}  // namespace waymark
