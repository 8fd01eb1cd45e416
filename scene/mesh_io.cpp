#include "scene/mesh_io.h"

#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <algorithm>
#include <assimp/Importer.hpp>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstring>

#include "core/contained.h"
#include "core/error.h"
#include "scene/mesh_layer.h"
#include "scene/mesh_readers.h"

namespace waymark {
namespace fs = std::filesystem;

namespace {

std::string lower_extension(const fs::path& path) {
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext;
}

void append_node(const aiScene* scene, const aiNode* node, const aiMatrix4x4& parent, TriangleMesh& mesh) {
  aiMatrix4x4 m = parent * node->mTransformation;
  for (unsigned i = 0; i < node->mNumMeshes; ++i) {
    const aiMesh* am = scene->mMeshes[node->mMeshes[i]];
    if (!(am->mPrimitiveTypes & aiPrimitiveType_TRIANGLE)) continue;
    int base = static_cast<int>(mesh.vertices.size());
    for (unsigned v = 0; v < am->mNumVertices; ++v) {
      aiVector3D p = m * am->mVertices[v];
      mesh.vertices.emplace_back(p.x, p.y, p.z);
    }
    for (unsigned f = 0; f < am->mNumFaces; ++f) {
      const aiFace& face = am->mFaces[f];
      if (face.mNumIndices != 3) continue;
      mesh.faces.push_back({base + static_cast<int>(face.mIndices[0]), base + static_cast<int>(face.mIndices[1]),
                            base + static_cast<int>(face.mIndices[2])});
    }
  }
  for (unsigned c = 0; c < node->mNumChildren; ++c) append_node(scene, node->mChildren[c], m, mesh);
}

// assimp parses in a child process (core/contained.h): a crash or a hang of its parsers on a
// hostile file is an error naming the file, not the end of Waymark. The triangles come back
// as raw arrays.

TriangleMesh load_with_assimp(const fs::path& path) {
  std::error_code ec;
  if (fs::file_size(path, ec) > kMaxContainedFileBytes)
    throw Error(path.string() + ": mesh file larger than 512 MB (refused)");
  const std::string bytes = run_contained(
      [&] {
        Assimp::Importer importer;
        // Drop points and lines; keep triangles. Textures are not needed and may be absent.
        importer.SetPropertyInteger(AI_CONFIG_PP_SBP_REMOVE, aiPrimitiveType_POINT | aiPrimitiveType_LINE);
        const aiScene* scene =
            importer.ReadFile(path.string(), aiProcess_Triangulate | aiProcess_SortByPType | aiProcess_ValidateDataStructure);
        if (!scene || !scene->mRootNode)
          throw Error(path.string() + ": cannot parse mesh file (" + importer.GetErrorString() + ")");
        TriangleMesh mesh;
        append_node(scene, scene->mRootNode, aiMatrix4x4(), mesh);
        std::string out;
        const std::uint64_t nv = mesh.vertices.size(), nf = mesh.faces.size();
        out.append(reinterpret_cast<const char*>(&nv), 8);
        out.append(reinterpret_cast<const char*>(&nf), 8);
        for (const auto& v : mesh.vertices) out.append(reinterpret_cast<const char*>(v.data()), 3 * sizeof(double));
        for (const auto& f : mesh.faces) out.append(reinterpret_cast<const char*>(f.data()), 3 * sizeof(int));
        return out;
      },
      path.string());
  TriangleMesh mesh;
  std::uint64_t nv = 0, nf = 0;
  if (bytes.size() < 16) throw Error(path.string() + ": the mesh parser returned nothing");
  std::memcpy(&nv, bytes.data(), 8);
  std::memcpy(&nf, bytes.data() + 8, 8);
  if (bytes.size() != 16 + nv * 3 * sizeof(double) + nf * 3 * sizeof(int))
    throw Error(path.string() + ": the mesh parser returned a malformed result");
  mesh.vertices.resize(nv);
  mesh.faces.resize(nf);
  const char* p = bytes.data() + 16;
  for (auto& v : mesh.vertices) {
    std::memcpy(v.data(), p, 3 * sizeof(double));
    p += 3 * sizeof(double);
  }
  for (auto& f : mesh.faces) {
    std::memcpy(f.data(), p, 3 * sizeof(int));
    p += 3 * sizeof(int);
  }
  return mesh;
}

}  // namespace

bool is_supported_mesh_extension(const std::string& ext) {
  static const char* kExt[] = {".obj", ".off", ".ply", ".stl", ".gltf", ".glb", ".fbx"};
  return std::any_of(std::begin(kExt), std::end(kExt), [&](const char* e) { return ext == e; });
}

TriangleMesh load_mesh(const fs::path& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw Error(path.string() + ": mesh file not found");
  if (!fs::is_regular_file(path, ec)) throw Error(path.string() + ": mesh path is not a regular file");
  if (fs::file_size(path, ec) == 0) throw Error(path.string() + ": mesh file is empty");
  std::string ext = lower_extension(path);
  TriangleMesh raw;
  if (ext == ".obj" || ext == ".off" || ext == ".ply" || ext == ".stl") {
    raw = read_mesh_file(path, ext);
  } else if (ext == ".gltf" || ext == ".glb" || ext == ".fbx") {
    raw = load_with_assimp(path);
  } else {
    throw Error(path.string() + ": unsupported mesh format '" + ext +
                "' (expected .obj, .off, .ply, .stl, .gltf, .glb or .fbx)");
  }
  for (std::size_t i = 0; i < raw.vertices.size(); ++i)
    if (!raw.vertices[i].allFinite())
      throw Error(path.string() + ": vertex " + std::to_string(i + 1) + " has a non-finite coordinate");
  // The soup becomes an OpenMesh mesh (welded, degenerate faces dropped); the checks and
  // the collision index use its indexed triangles.
  TriangleMesh mesh = HalfedgeMesh::from_soup(raw).triangles();
  if (mesh.empty()) throw Error(path.string() + ": mesh has no triangles");
  return mesh;
}

}  // namespace waymark
