#include "motion/gltf.h"

#include <tiny_gltf.h>

#include <Eigen/Geometry>
#include <cstring>
#include <sstream>

#include "core/error.h"
#include "motion/tree_motion.h"

namespace waymark {
namespace {

// Appends floats to the buffer as one bufferView + accessor; returns the accessor.
int add_accessor(tinygltf::Model& m, const std::vector<float>& values, int components, int type, bool with_bounds) {
  tinygltf::Buffer& buf = m.buffers[0];
  while (buf.data.size() % 4) buf.data.push_back(0);
  tinygltf::BufferView view;
  view.buffer = 0;
  view.byteOffset = buf.data.size();
  view.byteLength = values.size() * sizeof(float);
  const auto* bytes = reinterpret_cast<const unsigned char*>(values.data());
  buf.data.insert(buf.data.end(), bytes, bytes + view.byteLength);
  m.bufferViews.push_back(view);
  tinygltf::Accessor acc;
  acc.bufferView = static_cast<int>(m.bufferViews.size()) - 1;
  acc.componentType = TINYGLTF_COMPONENT_TYPE_FLOAT;
  acc.count = values.size() / static_cast<std::size_t>(components);
  acc.type = type;
  if (with_bounds) {  // required for animation inputs (and positions)
    acc.minValues.assign(static_cast<std::size_t>(components), std::numeric_limits<double>::infinity());
    acc.maxValues.assign(static_cast<std::size_t>(components), -std::numeric_limits<double>::infinity());
    for (std::size_t i = 0; i < values.size(); ++i) {
      const std::size_t c = i % static_cast<std::size_t>(components);
      acc.minValues[c] = std::min(acc.minValues[c], static_cast<double>(values[i]));
      acc.maxValues[c] = std::max(acc.maxValues[c], static_cast<double>(values[i]));
    }
  }
  m.accessors.push_back(acc);
  return static_cast<int>(m.accessors.size()) - 1;
}

}  // namespace

std::string write_glb(const MotionClip& clip, const std::string& name) {
  std::array<int, kJoints> order{};
  for (int j = 0; j < kJoints; ++j) order[static_cast<std::size_t>(j)] = j;  // the representation's
  return write_glb(tree_motion(clip, order), name);
}

std::string write_glb(const TreeMotion& clip, const std::string& name) {
  if (clip.frames() == 0) throw Error(name + ": a motion without frames cannot be written as glTF");
  tinygltf::Model m;
  m.asset.version = "2.0";
  m.asset.generator = "waymark";
  m.buffers.resize(1);
  const int joints = static_cast<int>(clip.joints());
  int root_joint = 0;

  // Nodes: one per joint, in the tree's order; children from the parent table.
  for (int j = 0; j < joints; ++j) {
    tinygltf::Node n;
    n.name = clip.names[static_cast<std::size_t>(j)];
    const bool root = clip.parents[static_cast<std::size_t>(j)] < 0;
    if (root) root_joint = j;
    const Eigen::Vector3d t = root ? clip.root.front() : clip.offsets[static_cast<std::size_t>(j)];
    n.translation = {t.x(), t.y(), t.z()};
    m.nodes.push_back(n);
  }
  for (int j = 0; j < joints; ++j)
    if (clip.parents[static_cast<std::size_t>(j)] >= 0)
      m.nodes[static_cast<std::size_t>(clip.parents[static_cast<std::size_t>(j)])].children.push_back(j);

  // Skin: inverse bind matrices of the rest pose (identity rotations: a translation by
  // minus the joint's rest position, column-major).
  const std::vector<Eigen::Vector3d> rest = rest_positions(clip);
  std::vector<float> ibm;
  for (int j = 0; j < joints; ++j) {
    Eigen::Matrix4f inv = Eigen::Matrix4f::Identity();
    inv.block<3, 1>(0, 3) = -rest[static_cast<std::size_t>(j)].cast<float>();
    ibm.insert(ibm.end(), inv.data(), inv.data() + 16);
  }
  tinygltf::Skin skin;
  skin.name = "waymark_skeleton";
  skin.skeleton = root_joint;
  skin.inverseBindMatrices = add_accessor(m, ibm, 16, TINYGLTF_TYPE_MAT4, false);
  for (int j = 0; j < joints; ++j) skin.joints.push_back(j);
  m.skins.push_back(skin);

  // Animation: times, the root translation, every joint's local rotation (xyzw, sign kept
  // continuous so linear interpolation takes the short way).
  const std::size_t n = clip.frames();
  std::vector<float> times(n), root(3 * n);
  for (std::size_t f = 0; f < n; ++f) {
    times[f] = static_cast<float>(static_cast<double>(f) / clip.fps);
    for (int k = 0; k < 3; ++k) root[3 * f + static_cast<std::size_t>(k)] = static_cast<float>(clip.root[f][k]);
  }
  tinygltf::Animation anim;
  anim.name = name;
  const int input = add_accessor(m, times, 1, TINYGLTF_TYPE_SCALAR, true);
  auto channel = [&](int node, const char* path, const std::vector<float>& values, int comps, int type) {
    tinygltf::AnimationSampler s;
    s.input = input;
    s.output = add_accessor(m, values, comps, type, false);
    s.interpolation = "LINEAR";
    anim.samplers.push_back(s);
    tinygltf::AnimationChannel c;
    c.sampler = static_cast<int>(anim.samplers.size()) - 1;
    c.target_node = node;
    c.target_path = path;
    anim.channels.push_back(c);
  };
  channel(root_joint, "translation", root, 3, TINYGLTF_TYPE_VEC3);
  for (int j = 0; j < joints; ++j) {
    std::vector<float> q(4 * n);
    Eigen::Quaterniond prev = Eigen::Quaterniond::Identity();
    for (std::size_t f = 0; f < n; ++f) {
      Eigen::Quaterniond r(clip.local[f][static_cast<std::size_t>(j)]);
      r.normalize();
      if (f > 0 && r.dot(prev) < 0) r.coeffs() *= -1;
      prev = r;
      q[4 * f] = static_cast<float>(r.x());
      q[4 * f + 1] = static_cast<float>(r.y());
      q[4 * f + 2] = static_cast<float>(r.z());
      q[4 * f + 3] = static_cast<float>(r.w());
    }
    channel(j, "rotation", q, 4, TINYGLTF_TYPE_VEC4);
  }
  m.animations.push_back(anim);

  tinygltf::Scene scene;
  scene.name = name;
  scene.nodes = {root_joint};
  m.scenes.push_back(scene);
  m.defaultScene = 0;

  std::ostringstream out;
  tinygltf::TinyGLTF gltf;
  if (!gltf.WriteGltfSceneToStream(&m, out, false, true)) throw Error(name + ": glTF writer failed");
  return out.str();
}

}  // namespace waymark
