#include "motion/fbx.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>

#include "core/error.h"
#include "motion/tree_motion.h"

namespace waymark {

namespace {

// ---- The binary FBX container (7.4: 32-bit record offsets) --------------------------------

void put_u8(std::string& s, std::uint8_t v) { s.push_back(static_cast<char>(v)); }
void put_u32(std::string& s, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) s.push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}
void put_u64(std::string& s, std::uint64_t v) {
  for (int i = 0; i < 8; ++i) s.push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}
void put_f64(std::string& s, double v) {
  std::uint64_t b;
  std::memcpy(&b, &v, 8);
  put_u64(s, b);
}
void put_f32(std::string& s, float v) {
  std::uint32_t b;
  std::memcpy(&b, &v, 4);
  put_u32(s, b);
}

// One property: its type code and its encoded payload.
struct Prop {
  char type;
  std::string data;
};
Prop I(std::int32_t v) {
  Prop p{'I', {}};
  put_u32(p.data, static_cast<std::uint32_t>(v));
  return p;
}
Prop L(std::int64_t v) {
  Prop p{'L', {}};
  put_u64(p.data, static_cast<std::uint64_t>(v));
  return p;
}
Prop D(double v) {
  Prop p{'D', {}};
  put_f64(p.data, v);
  return p;
}
Prop C(bool v) {
  Prop p{'C', {}};
  put_u8(p.data, v ? 1 : 0);
  return p;
}
Prop S(const std::string& v) {
  Prop p{'S', {}};
  put_u32(p.data, static_cast<std::uint32_t>(v.size()));
  p.data += v;
  return p;
}
Prop R(const std::string& v) {
  Prop p{'R', {}};
  put_u32(p.data, static_cast<std::uint32_t>(v.size()));
  p.data += v;
  return p;
}
// Arrays, uncompressed (encoding 0).
template <typename T, typename Put>
Prop array(char type, const std::vector<T>& v, std::uint32_t item_bytes, Put put) {
  Prop p{type, {}};
  put_u32(p.data, static_cast<std::uint32_t>(v.size()));
  put_u32(p.data, 0);
  put_u32(p.data, static_cast<std::uint32_t>(v.size() * item_bytes));
  for (const T& x : v) put(p.data, x);
  return p;
}
Prop Ad(const std::vector<double>& v) { return array('d', v, 8, put_f64); }
Prop Af(const std::vector<float>& v) { return array('f', v, 4, put_f32); }
Prop Al(const std::vector<std::int64_t>& v) {
  return array('l', v, 8, [](std::string& s, std::int64_t x) { put_u64(s, static_cast<std::uint64_t>(x)); });
}
Prop Ai(const std::vector<std::int32_t>& v) {
  return array('i', v, 4, [](std::string& s, std::int32_t x) { put_u32(s, static_cast<std::uint32_t>(x)); });
}

struct Node {
  std::string name;
  std::vector<Prop> props;
  std::vector<Node> children;
};
Node node(const std::string& name, std::vector<Prop> props = {}, std::vector<Node> children = {}) {
  return Node{name, std::move(props), std::move(children)};
}

void write_node(std::string& out, const Node& n) {
  const std::size_t start = out.size();
  put_u32(out, 0);  // end offset, patched below
  put_u32(out, static_cast<std::uint32_t>(n.props.size()));
  std::string props;
  for (const Prop& p : n.props) {
    props.push_back(p.type);
    props += p.data;
  }
  put_u32(out, static_cast<std::uint32_t>(props.size()));
  put_u8(out, static_cast<std::uint8_t>(n.name.size()));
  out += n.name;
  out += props;
  for (const Node& c : n.children) write_node(out, c);
  // A nested list (or a record without properties) ends with a null record.
  if (!n.children.empty() || n.props.empty()) out.append(13, '\0');
  const auto end = static_cast<std::uint32_t>(out.size());
  if (out.size() > 0xffffffffu) throw Error("FBX export: the file would exceed 4 GB");
  for (int i = 0; i < 4; ++i) out[start + static_cast<std::size_t>(i)] = static_cast<char>((end >> (8 * i)) & 0xff);
}

// ---- FBX content --------------------------------------------------------------------------

constexpr std::int64_t kTicksPerSecond = 46186158000;  // FBX time (KTime) ticks

// Properties70's entries: name, type, label, flags, then the values.
Node P(const std::string& name, const std::string& type, const std::string& label, const std::string& flags,
       std::vector<Prop> values) {
  std::vector<Prop> props = {S(name), S(type), S(label), S(flags)};
  for (auto& v : values) props.push_back(std::move(v));
  return node("P", std::move(props));
}
Node P_int(const std::string& n, int v) { return P(n, "int", "Integer", "", {I(v)}); }
Node P_enum(const std::string& n, int v) { return P(n, "enum", "", "", {I(v)}); }
Node P_double(const std::string& n, double v) { return P(n, "double", "Number", "", {D(v)}); }
Node P_time(const std::string& n, std::int64_t v) { return P(n, "KTime", "Time", "", {L(v)}); }
Node P_vec(const std::string& n, const Eigen::Vector3d& v) {
  return P(n, n, "", "A", {D(v.x()), D(v.y()), D(v.z())});
}
// "Name\0\1Class": how binary FBX writes "Class::Name".
std::string object_name(const std::string& name, const std::string& cls) {
  return name + std::string("\0\1", 2) + cls;
}

// R = Rz(z) Ry(y) Rx(x) (FBX's XYZ order: about X first), in degrees.
Eigen::Vector3d euler_xyz(const Eigen::Matrix3d& r) {
  const double sy = std::clamp(-r(2, 0), -1.0, 1.0);
  double x, y = std::asin(sy), z;
  if (std::abs(sy) < 1.0 - 1e-12) {
    x = std::atan2(r(2, 1), r(2, 2));
    z = std::atan2(r(1, 0), r(0, 0));
  } else {
    // Gimbal lock: only x ∓ z is determined; put it all in x.
    z = 0;
    x = std::atan2(-r(1, 2), r(1, 1));
  }
  const double k = 180.0 / M_PI;
  return {x * k, y * k, z * k};
}

// The angle nearest to `prev` among a ± 360°·n (curves interpolate between keys).
double unwrap(double a, double prev) {
  while (a - prev > 180.0) a -= 360.0;
  while (a - prev < -180.0) a += 360.0;
  return a;
}

}  // namespace

std::string write_fbx(const MotionClip& clip, const std::string& name, LengthUnit units) {
  return write_fbx(tree_motion(clip, kBvhOrder), name, units);
}

std::string write_fbx(const TreeMotion& clip, const std::string& name, LengthUnit units) {
  if (units != LengthUnit::Metres && units != LengthUnit::Centimetres) throw Error("FBX output units must be m or cm");
  if (clip.frames() == 0) throw Error("FBX export: the motion has no frames");
  const double k = units == LengthUnit::Metres ? 1.0 : 100.0;
  const std::size_t n = clip.frames();
  const std::size_t joints = clip.joints();
  std::int64_t next_id = 1000000;
  auto new_id = [&] { return next_id++; };
  auto tick = [&](std::size_t f) {
    return static_cast<std::int64_t>(std::llround(static_cast<double>(f) * static_cast<double>(kTicksPerSecond) / clip.fps));
  };
  const std::int64_t stop = tick(n - 1);

  std::vector<Node> objects, connections;
  auto connect = [&](std::int64_t child, std::int64_t parent) { connections.push_back(node("C", {S("OO"), L(child), L(parent)})); };
  auto connect_prop = [&](std::int64_t child, std::int64_t parent, const std::string& prop) {
    connections.push_back(node("C", {S("OP"), L(child), L(parent), S(prop)}));
  };

  // Joints: a LimbNode model with its node attribute, in the tree's order.
  std::vector<std::int64_t> model(joints);
  std::vector<Eigen::Vector3d> rest = rest_positions(clip);
  for (auto& p : rest) p += clip.root.front();
  for (std::size_t ju = 0; ju < joints; ++ju) {
    const std::string& joint = clip.names[ju];
    const std::int64_t attr = new_id(), m = new_id();
    model[ju] = m;
    objects.push_back(node("NodeAttribute", {L(attr), S(object_name(joint, "NodeAttribute")), S("LimbNode")},
                           {node("Properties70", {}, {P_double("Size", 10.0)}), node("TypeFlags", {S("Skeleton")})}));
    const Eigen::Vector3d t = (clip.parents[ju] < 0 ? clip.root.front() : clip.offsets[ju]) * k;
    objects.push_back(node("Model", {L(m), S(object_name(joint, "Model")), S("LimbNode")},
                           {node("Version", {I(232)}),
                            node("Properties70", {},
                                 {P_enum("RotationOrder", 0), P_enum("InheritType", 1), P_int("DefaultAttributeIndex", 0),
                                  P_vec("Lcl Translation", t), P_vec("Lcl Rotation", Eigen::Vector3d::Zero()),
                                  P_vec("Lcl Scaling", Eigen::Vector3d::Ones())}),
                            node("Shading", {C(true)}), node("Culling", {S("CullingOff")})}));
    connect(attr, m);
    const int parent = clip.parents[ju];
    connect(m, parent < 0 ? 0 : model[static_cast<std::size_t>(parent)]);
  }
  // The bind pose: every joint's rest matrix in the world (column-major, as FBX stores it).
  {
    std::vector<Node> pose = {node("Type", {S("BindPose")}), node("Version", {I(100)}),
                              node("NbPoseNodes", {I(static_cast<int>(joints))})};
    for (std::size_t ju = 0; ju < joints; ++ju) {
      Eigen::Matrix4d m = Eigen::Matrix4d::Identity();  // the rest pose turns no joint
      m.block<3, 1>(0, 3) = rest[ju] * k;
      std::vector<double> cm(m.data(), m.data() + 16);  // Eigen is column-major
      pose.push_back(node("PoseNode", {}, {node("Node", {L(model[ju])}), node("Matrix", {Ad(cm)})}));
    }
    objects.push_back(node("Pose", {L(new_id()), S(object_name("BindPose", "Pose")), S("BindPose")}, std::move(pose)));
  }

  // The take: a stack, a layer, per joint a rotation curve node (and the root a translation
  // one) with one curve per axis.
  const std::int64_t stack = new_id(), layer = new_id();
  objects.push_back(node("AnimationStack", {L(stack), S(object_name(name, "AnimStack")), S("")},
                         {node("Properties70", {},
                               {P_time("LocalStart", 0), P_time("LocalStop", stop), P_time("ReferenceStart", 0),
                                P_time("ReferenceStop", stop)})}));
  // Every object is a compound scope, even one with nothing in it (assimp insists).
  objects.push_back(node("AnimationLayer", {L(layer), S(object_name("BaseLayer", "AnimLayer")), S("")},
                         {node("Properties70")}));
  connect(layer, stack);
  std::vector<std::int64_t> times(n);
  for (std::size_t f = 0; f < n; ++f) times[f] = tick(f);
  auto curves = [&](std::int64_t target, const std::string& channel, const std::string& prop,
                    const std::array<std::vector<float>, 3>& values) {
    const std::int64_t cn = new_id();
    objects.push_back(node("AnimationCurveNode", {L(cn), S(object_name(channel, "AnimCurveNode")), S("")},
                           {node("Properties70", {},
                                 {P("d|X", "Number", "", "A", {D(values[0].front())}),
                                  P("d|Y", "Number", "", "A", {D(values[1].front())}),
                                  P("d|Z", "Number", "", "A", {D(values[2].front())})})}));
    connect(cn, layer);
    connect_prop(cn, target, prop);
    const char* axes[3] = {"d|X", "d|Y", "d|Z"};
    for (int a = 0; a < 3; ++a) {
      const std::int64_t c = new_id();
      objects.push_back(node("AnimationCurve", {L(c), S(object_name("", "AnimCurve")), S("")},
                             {node("Default", {D(values[static_cast<std::size_t>(a)].front())}), node("KeyVer", {I(4008)}),
                              node("KeyTime", {Al(times)}), node("KeyValueFloat", {Af(values[static_cast<std::size_t>(a)])}),
                              node("KeyAttrFlags", {Ai({0x00000004})}),  // linear interpolation
                              node("KeyAttrDataFloat", {Af({0, 0, 0, 0})}),
                              node("KeyAttrRefCount", {Ai({static_cast<std::int32_t>(n)})})}));
      connect_prop(c, cn, axes[a]);
    }
  };
  for (std::size_t ju = 0; ju < joints; ++ju) {
    std::array<std::vector<float>, 3> rot;
    Eigen::Vector3d prev = Eigen::Vector3d::Zero();
    for (std::size_t f = 0; f < n; ++f) {
      Eigen::Vector3d e = euler_xyz(clip.local[f][ju]);
      if (f > 0)
        for (int a = 0; a < 3; ++a) e[a] = unwrap(e[a], prev[a]);
      prev = e;
      for (int a = 0; a < 3; ++a) rot[static_cast<std::size_t>(a)].push_back(static_cast<float>(e[a]));
    }
    curves(model[ju], "R", "Lcl Rotation", rot);
  }
  {
    std::array<std::vector<float>, 3> tr;
    for (std::size_t f = 0; f < n; ++f)
      for (int a = 0; a < 3; ++a) tr[static_cast<std::size_t>(a)].push_back(static_cast<float>(clip.root[f][a] * k));
    const auto root = static_cast<std::size_t>(std::find(clip.parents.begin(), clip.parents.end(), -1) - clip.parents.begin());
    curves(model[root], "T", "Lcl Translation", tr);
  }

  // Counts per object type for Definitions.
  std::vector<std::pair<std::string, int>> types;
  for (const Node& o : objects) {
    auto it = std::find_if(types.begin(), types.end(), [&](const auto& t) { return t.first == o.name; });
    if (it == types.end()) types.emplace_back(o.name, 1);
    else ++it->second;
  }
  std::vector<Node> defs = {node("Version", {I(100)}), node("Count", {I(static_cast<int>(objects.size()) + 1)}),
                            node("ObjectType", {S("GlobalSettings")}, {node("Count", {I(1)})})};
  for (const auto& [type, count] : types) defs.push_back(node("ObjectType", {S(type)}, {node("Count", {I(count)})}));

  const double fps = clip.fps;
  const bool thirty = std::abs(fps - 30.0) < 1e-9;
  std::vector<Node> top = {
      node("FBXHeaderExtension", {},
           {node("FBXHeaderVersion", {I(1003)}), node("FBXVersion", {I(7400)}), node("EncryptionType", {I(0)}),
            node("Creator", {S("Waymark")})}),
      node("FileId", {R(std::string("\x28\xb3\x2a\xeb\xb6\x24\xcc\xc2\xbf\xc8\xb0\x2a\xa9\x2b\xfc\xf1", 16))}),
      node("CreationTime", {S("1970-01-01 10:00:00:000")}),
      node("Creator", {S("Waymark")}),
      node("GlobalSettings", {},
           {node("Version", {I(1000)}),
            node("Properties70", {},
                 {P_int("UpAxis", 1), P_int("UpAxisSign", 1), P_int("FrontAxis", 2), P_int("FrontAxisSign", 1),
                  P_int("CoordAxis", 0), P_int("CoordAxisSign", 1), P_int("OriginalUpAxis", 1),
                  P_int("OriginalUpAxisSign", 1), P_double("UnitScaleFactor", units == LengthUnit::Metres ? 100.0 : 1.0),
                  P_double("OriginalUnitScaleFactor", units == LengthUnit::Metres ? 100.0 : 1.0),
                  P_enum("TimeMode", thirty ? 6 : 14), P_time("TimeSpanStart", 0), P_time("TimeSpanStop", stop),
                  P("CustomFrameRate", "double", "Number", "", {D(fps)})})}),
      node("Documents", {},
           {node("Count", {I(1)}),
            node("Document", {L(new_id()), S("Scene"), S("Scene")},
                 {node("Properties70", {}, {P("ActiveAnimStackName", "KString", "", "", {S(name)})}),
                  node("RootNode", {L(0)})})}),
      node("References"),
      node("Definitions", {}, std::move(defs)),
      node("Objects", {}, std::move(objects)),
      node("Connections", {}, std::move(connections)),
      node("Takes", {},
           {node("Current", {S(name)}),
            node("Take", {S(name)},
                 {node("FileName", {S(name + ".tak")}), node("LocalTime", {L(0), L(stop)}),
                  node("ReferenceTime", {L(0), L(stop)})})}),
  };

  std::string out("Kaydara FBX Binary  ", 20);
  out.push_back('\0');
  out.push_back('\x1a');
  out.push_back('\0');
  put_u32(out, 7400);
  for (const Node& t : top) write_node(out, t);
  out.append(13, '\0');
  // The footer as Autodesk's SDK writes it (and Blender's exporter after it).
  out += std::string("\xfa\xbc\xab\x09\xd0\xc8\xd4\x66\xb1\x76\xfb\x83\x1c\xf7\x26\x7e", 16);
  out.append(4, '\0');
  std::size_t pad = ((out.size() + 15) & ~static_cast<std::size_t>(15)) - out.size();
  if (pad == 0) pad = 16;
  out.append(pad, '\0');
  put_u32(out, 7400);
  out.append(120, '\0');
  out += std::string("\xf8\x5a\x8c\x6a\xde\xf5\xd9\x7e\xec\xe9\x0c\xe3\x75\x8f\x29\x0b", 16);
  return out;
}

}  // namespace waymark
