#include "motion/character.h"

#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <assimp/Importer.hpp>
#include <cctype>
#include <cmath>
#include <functional>
#include <set>
#include <sstream>

#include "core/contained.h"
#include "core/error.h"

namespace waymark {

namespace {

// The joint of the 22 each joint's bone points to (its rotation is aligned along it), or -1
// where the bone of the joint before is used (head, feet, wrists) or none (the pelvis).
constexpr std::array<int, kJoints> kBoneChild = {
    -1,           kLeftKnee,     kRightKnee,  kSpine2,     kLeftAnkle,    kRightAnkle,    kSpine3,    kLeftFoot,
    kRightFoot,   kNeck,         -1,          -1,          kHead,         kLeftShoulder,  kRightShoulder, -1,
    kLeftElbow,   kRightElbow,   kLeftWrist,  kRightWrist, -1,            -1};

double leg_length(const std::array<Eigen::Vector3d, kJoints>& p) {
  return (p[kLeftKnee] - p[kLeftHip]).norm() + (p[kLeftAnkle] - p[kLeftKnee]).norm();
}

}  // namespace

namespace {

// A glTF / GLB / FBX character's skeleton as BVH text (one frame at rest), read by assimp in a
// child process (core/contained.h). The skeleton is the lowest common ancestor of the skin's
// bones and everything below it (without skins: the whole node tree); assimp's pivot
// helper nodes ($AssimpFbx$) and mesh-only leaves are left out; each joint's offset is the
// difference of the rest positions, so the rest pose turns no joint, as in a BVH file.
std::string skeleton_bvh_with_assimp(const std::filesystem::path& path) {
  std::error_code ec;
  if (std::filesystem::file_size(path, ec) > kMaxContainedFileBytes)
    throw Error(path.string() + ": character file larger than 512 MB (refused)");
  return run_contained(
      [&] {
        Assimp::Importer importer;
        const aiScene* scene = importer.ReadFile(path.string(), aiProcess_ValidateDataStructure);
        if (!scene || !scene->mRootNode)
          throw Error(path.string() + ": cannot parse the character (" + importer.GetErrorString() + ")");
        std::set<std::string> bones;
        for (unsigned mi = 0; mi < scene->mNumMeshes; ++mi)
          for (unsigned b = 0; b < scene->mMeshes[mi]->mNumBones; ++b) bones.insert(scene->mMeshes[mi]->mBones[b]->mName.C_Str());
        // Every node with its parent and rest global transform; a node met twice is a cycle.
        struct N {
          const aiNode* node;
          int parent;
          aiMatrix4x4 global;
        };
        std::vector<N> nodes;
        std::set<const aiNode*> seen;
        std::function<void(const aiNode*, int, const aiMatrix4x4&, int)> walk = [&](const aiNode* n, int parent,
                                                                                     const aiMatrix4x4& g, int depth) {
          if (!seen.insert(n).second) throw Error(path.string() + ": the node hierarchy is cyclic");
          if (depth > 1000 || nodes.size() > 100000) throw Error(path.string() + ": the node hierarchy is too large");
          const aiMatrix4x4 global = g * n->mTransformation;
          nodes.push_back({n, parent, global});
          const int self = static_cast<int>(nodes.size()) - 1;
          for (unsigned c = 0; c < n->mNumChildren; ++c) walk(n->mChildren[c], self, global, depth + 1);
        };
        walk(scene->mRootNode, -1, aiMatrix4x4(), 0);
        if (nodes.size() < 2) throw Error(path.string() + ": the file holds no skeleton (no nodes below its root)");
        std::vector<int> size(nodes.size(), 1);
        for (std::size_t i = nodes.size(); i-- > 1;) size[static_cast<std::size_t>(nodes[i].parent)] += size[i];
        auto ancestors = [&](int i) {
          std::vector<int> a;
          for (; i >= 0; i = nodes[static_cast<std::size_t>(i)].parent) a.push_back(i);
          std::reverse(a.begin(), a.end());
          return a;
        };
        int root = -1;
        if (!bones.empty()) {
          std::vector<int> common;
          for (std::size_t i = 0; i < nodes.size(); ++i) {
            if (!bones.count(nodes[i].node->mName.C_Str())) continue;
            const std::vector<int> a = ancestors(static_cast<int>(i));
            if (common.empty()) {
              common = a;
            } else {
              std::size_t k = 0;
              while (k < common.size() && k < a.size() && common[k] == a[k]) ++k;
              common.resize(k);
            }
          }
          if (!common.empty()) root = common.back();
        }
        if (root < 0) root = 0;  // no skin: the whole node tree (its root an extra root at most)
        // The joints: root's subtree, without helpers and mesh-only leaves.
        std::vector<int> joint_of(nodes.size(), -1);
        struct J {
          std::string name;
          int parent;
          aiVector3D at;
          bool leaf = true;
        };
        std::vector<J> joints;
        std::set<std::string> names;
        // Nodes are in depth-first order: the root's subtree is the `size` nodes from it.
        const std::size_t end = static_cast<std::size_t>(root) + static_cast<std::size_t>(size[static_cast<std::size_t>(root)]);
        for (std::size_t i = static_cast<std::size_t>(root); i < end; ++i) {
          int p = nodes[i].parent;
          const aiNode* n = nodes[i].node;
          std::string name = n->mName.C_Str();
          const bool helper = name.find("$AssimpFbx$") != std::string::npos;
          const bool mesh_leaf = n->mNumMeshes > 0 && n->mNumChildren == 0 && !bones.count(name);
          while (p >= 0 && joint_of[static_cast<std::size_t>(p)] < 0 && p != root) p = nodes[static_cast<std::size_t>(p)].parent;
          if ((helper || mesh_leaf) && static_cast<int>(i) != root) continue;
          for (char& ch : name)
            if (std::isspace(static_cast<unsigned char>(ch)) || ch == '{' || ch == '}') ch = '_';
          if (name.empty() || names.count(name)) name = "joint_" + std::to_string(joints.size());
          names.insert(name);
          const int parent = static_cast<int>(i) == root ? -1 : joint_of[static_cast<std::size_t>(p)];
          if (static_cast<int>(i) != root && parent < 0) continue;
          if (parent >= 0) joints[static_cast<std::size_t>(parent)].leaf = false;
          joint_of[i] = static_cast<int>(joints.size());
          const aiMatrix4x4& g = nodes[i].global;
          joints.push_back({name, parent, aiVector3D(g.a4, g.b4, g.c4)});
        }
        std::ostringstream out;
        out.precision(9);
        std::vector<std::vector<int>> children(joints.size());
        for (std::size_t j = 1; j < joints.size(); ++j) children[static_cast<std::size_t>(joints[j].parent)].push_back(static_cast<int>(j));
        int channels = 0;
        std::function<void(int, int)> emit = [&](int j, int depth) {
          const J& b = joints[static_cast<std::size_t>(j)];
          const aiVector3D off = b.parent < 0 ? aiVector3D(0, 0, 0) : b.at - joints[static_cast<std::size_t>(b.parent)].at;
          out << (depth == 0 ? "ROOT " : "JOINT ") << b.name << "\n{\nOFFSET " << off.x << " " << off.y << " " << off.z << "\n"
              << (depth == 0 ? "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
                             : "CHANNELS 3 Zrotation Xrotation Yrotation\n");
          channels += depth == 0 ? 6 : 3;
          for (int c : children[static_cast<std::size_t>(j)]) emit(c, depth + 1);
          if (children[static_cast<std::size_t>(j)].empty()) out << "End Site\n{\nOFFSET 0 0 0\n}\n";
          out << "}\n";
        };
        out << "HIERARCHY\n";
        emit(0, 0);
        out << "MOTION\nFrames: 1\nFrame Time: 0.0333333\n";
        const aiVector3D& r = joints[0].at;
        out << r.x << " " << r.y << " " << r.z;
        for (int c = 3; c < channels; ++c) out << " 0";
        out << "\n";
        return out.str();
      },
      path.string());
}

bool through_assimp(const std::filesystem::path& path) {
  std::string ext = path.extension().string();
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return ext == ".glb" || ext == ".gltf" || ext == ".fbx";
}

}  // namespace

Character read_character(const std::filesystem::path& path, const BvhImportOptions& options) {
  Character c;
  c.source = path.string();
  if (through_assimp(path)) {
    if (!std::filesystem::exists(path)) throw Error(path.string() + ": character file not found");
    c.file = parse_bvh_text(skeleton_bvh_with_assimp(path), path.string());
  } else {
    c.file = read_bvh_file(path);
  }
  if (c.file.frames.empty()) c.file.frames.push_back(std::vector<double>(static_cast<std::size_t>(c.file.channel_count), 0.0));
  const BvhImport im = bvh_to_clip(c.file, c.source, options);  // the mapping, units and axes
  c.mapping = im.mapping;
  c.unit_scale = im.unit_scale;
  c.file.frames.clear();
  return c;
}

TreeMotion retarget(const MotionClip& clip, const Character& ch, double floor) {
  if (clip.frames.empty()) throw Error(ch.source + ": no motion to retarget onto the character");
  const BvhFile& f = ch.file;
  const std::size_t nj = f.joints.size();
  const Eigen::Matrix3d& C = ch.mapping.to_waymark;
  TreeMotion m;
  m.fps = clip.fps;
  for (const BvhJoint& j : f.joints) {
    m.names.push_back(j.name);
    m.parents.push_back(j.parent);
    m.offsets.push_back(j.parent < 0 ? Eigen::Vector3d::Zero() : Eigen::Vector3d(C * j.offset * ch.unit_scale));
    m.end_sites.push_back(j.has_end_site ? Eigen::Vector3d(C * j.end_site * ch.unit_scale) : Eigen::Vector3d::Zero());
  }
  // A leaf without an End Site in the file gets none written either: BVH wants one per leaf.
  for (std::size_t j = 0; j < nj; ++j)
    if (m.end_sites[j].isZero()) {
      bool leaf = true;
      for (std::size_t k = 0; k < nj; ++k) leaf = leaf && m.parents[k] != static_cast<int>(j);
      if (leaf) m.end_sites[j] = m.offsets[j].norm() > 1e-9 ? Eigen::Vector3d(0.05 * m.offsets[j].normalized()) : Eigen::Vector3d(0, 0.05, 0);
    }
  const std::vector<Eigen::Vector3d> rest = rest_positions(m);

  // The 22's rest positions on both skeletons (a virtual joint on its bone).
  std::array<Eigen::Vector3d, kJoints> src{}, dst{};
  {
    PoseFrame r;
    for (auto& l : r.local) l.setIdentity();
    const GlobalPose g = forward_kinematics(clip.skeleton, r);
    for (int k = 0; k < kJoints; ++k) src[static_cast<std::size_t>(k)] = g.position[static_cast<std::size_t>(k)];
  }
  for (int k = 0; k < kJoints; ++k) {
    const auto ku = static_cast<std::size_t>(k);
    if (!ch.mapping.is_virtual(k)) {
      dst[ku] = rest[static_cast<std::size_t>(ch.mapping.joint[ku])];
    } else {
      const auto e = static_cast<std::size_t>(ch.mapping.bone_end[ku]);
      dst[ku] = rest[static_cast<std::size_t>(f.joints[e].parent)] + ch.mapping.fraction[ku] * m.offsets[e];
    }
  }
  // Per joint, the rest correction: the rotation taking the character's bone onto the source's.
  std::array<Eigen::Matrix3d, kJoints> align{};
  for (int k = 0; k < kJoints; ++k) {
    const auto ku = static_cast<std::size_t>(k);
    const int b = kBoneChild[ku];
    if (b < 0) {
      const int p = kJointParents[ku];
      align[ku] = p < 0 ? Eigen::Matrix3d::Identity() : align[static_cast<std::size_t>(p)];
      continue;
    }
    const Eigen::Vector3d ds = src[static_cast<std::size_t>(b)] - src[ku], dc = dst[static_cast<std::size_t>(b)] - dst[ku];
    align[ku] = ds.norm() < 1e-9 || dc.norm() < 1e-9 ? Eigen::Matrix3d::Identity()
                                                     : Eigen::Quaterniond::FromTwoVectors(dc, ds).toRotationMatrix();
  }
  const double scale = leg_length(dst) / std::max(leg_length(src), 1e-9);
  // Which of the 22 each file joint is (-1: held at rest).
  std::vector<int> part(nj, -1);
  for (int k = 0; k < kJoints; ++k)
    if (!ch.mapping.is_virtual(k)) part[static_cast<std::size_t>(ch.mapping.joint[static_cast<std::size_t>(k)])] = k;
  const int pelvis = ch.mapping.joint[kPelvis];
  int root = 0;
  for (std::size_t j = 0; j < nj; ++j)
    if (f.joints[j].parent < 0) root = static_cast<int>(j);
  const Eigen::Vector3d root_to_pelvis = rest[static_cast<std::size_t>(pelvis)] - rest[static_cast<std::size_t>(root)];

  const std::vector<GlobalPose> g = forward_kinematics(clip);
  std::vector<Eigen::Matrix3d> glob(nj);
  for (std::size_t fr = 0; fr < g.size(); ++fr) {
    std::vector<Eigen::Matrix3d> local(nj);
    for (std::size_t j = 0; j < nj; ++j) {
      const int p = f.joints[j].parent;
      const Eigen::Matrix3d parent = p < 0 ? Eigen::Matrix3d::Identity() : glob[static_cast<std::size_t>(p)];
      if (part[j] >= 0) {
        const auto k = static_cast<std::size_t>(part[j]);
        glob[j] = g[fr].rotation[k] * align[k];
        local[j] = parent.transpose() * glob[j];
      } else {
        glob[j] = parent;
        local[j].setIdentity();
      }
    }
    const Eigen::Vector3d& p = g[fr].position[kPelvis];
    const Eigen::Vector3d target(p.x(), floor + scale * (p.y() - floor), p.z());
    // Extra roots above the pelvis stay at rest: the root sits where it puts the pelvis there.
    m.root.push_back(target - root_to_pelvis);
    m.local.push_back(std::move(local));
  }
  return m;
}

std::string write_character_bvh(const TreeMotion& motion, const Character& character) {
  return write_bvh(motion, 1.0 / character.unit_scale, character.mapping.to_waymark.transpose());
}

}  // namespace waymark
