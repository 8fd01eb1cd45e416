#include "motion/bvh.h"

#include <Eigen/Geometry>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <map>
#include <sstream>

#include "core/error.h"
#include "motion/rotation.h"
#include "motion/skeleton_mapping.h"
#include "motion/tree_motion.h"

namespace waymark {
namespace fs = std::filesystem;

namespace {

// Tokenizer with line numbers.
class Tokens {
 public:
  Tokens(const std::string& text, std::string source) : text_(text), source_(std::move(source)) {}

  bool next(std::string* tok) {
    while (pos_ < text_.size() && std::isspace(static_cast<unsigned char>(text_[pos_]))) {
      if (text_[pos_] == '\n') ++line_;
      ++pos_;
    }
    if (pos_ >= text_.size()) return false;
    std::size_t b = pos_;
    while (pos_ < text_.size() && !std::isspace(static_cast<unsigned char>(text_[pos_]))) ++pos_;
    tok->assign(text_, b, pos_ - b);
    tok_line_ = line_;
    return true;
  }
  std::string expect_any(const char* what) {
    std::string t;
    if (!next(&t)) fail(std::string("unexpected end of file, expected ") + what);
    return t;
  }
  void expect(const char* word) {
    std::string t = expect_any(word);
    if (t != word) fail(std::string("expected '") + word + "', got '" + t + "'");
  }
  double number(const char* what) {
    std::string t = expect_any(what);
    char* end = nullptr;
    double v = std::strtod(t.c_str(), &end);
    if (end == t.c_str() || *end != '\0' || !std::isfinite(v))
      fail(std::string("expected a number (") + what + "), got '" + t + "'");
    return v;
  }
  int integer(const char* what) {
    std::string t = expect_any(what);
    char* end = nullptr;
    long v = std::strtol(t.c_str(), &end, 10);
    if (end == t.c_str() || *end != '\0' || v < 0 || v > 100000000)
      fail(std::string("expected a count (") + what + "), got '" + t + "'");
    return static_cast<int>(v);
  }
  // Reads the rest of the current line (for "Frame Time:" and joint names with spaces).
  std::string rest_of_line() {
    std::size_t b = pos_;
    while (pos_ < text_.size() && text_[pos_] != '\n') ++pos_;
    std::string s = text_.substr(b, pos_ - b);
    while (!s.empty() && std::isspace(static_cast<unsigned char>(s.back()))) s.pop_back();
    while (!s.empty() && std::isspace(static_cast<unsigned char>(s.front()))) s.erase(s.begin());
    return s;
  }
  [[noreturn]] void fail(const std::string& msg) const {
    throw Error(source_ + ":" + std::to_string(tok_line_) + ": " + msg);
  }
  int line() const { return line_; }

 private:
  const std::string& text_;
  std::string source_;
  std::size_t pos_ = 0;
  int line_ = 1, tok_line_ = 1;
};

BvhChannel channel_of(const std::string& s, const Tokens& t) {
  std::string l = s;
  for (auto& c : l) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (l == "xposition") return BvhChannel::Xposition;
  if (l == "yposition") return BvhChannel::Yposition;
  if (l == "zposition") return BvhChannel::Zposition;
  if (l == "xrotation") return BvhChannel::Xrotation;
  if (l == "yrotation") return BvhChannel::Yrotation;
  if (l == "zrotation") return BvhChannel::Zrotation;
  t.fail("unknown channel '" + s + "'");
}

void parse_joint(Tokens& t, BvhFile& f, int parent, int depth) {
  if (depth > 256) t.fail("hierarchy is nested too deeply");
  BvhJoint j;
  j.name = t.rest_of_line();
  if (j.name.empty()) t.fail("joint without a name");
  j.parent = parent;
  t.expect("{");
  const int self = static_cast<int>(f.joints.size());
  f.joints.push_back(j);
  std::string tok;
  for (;;) {
    tok = t.expect_any("OFFSET, CHANNELS, JOINT, End Site or }");
    if (tok == "OFFSET") {
      for (int i = 0; i < 3; ++i) f.joints[static_cast<std::size_t>(self)].offset[i] = t.number("offset");
    } else if (tok == "CHANNELS") {
      const int n = t.integer("channel count");
      if (n > 6) t.fail("a joint has at most 6 channels, got " + std::to_string(n));
      auto& jj = f.joints[static_cast<std::size_t>(self)];
      jj.first_channel = f.channel_count;
      for (int i = 0; i < n; ++i) jj.channels.push_back(channel_of(t.expect_any("channel name"), t));
      f.channel_count += n;
    } else if (tok == "JOINT") {
      parse_joint(t, f, self, depth + 1);
    } else if (tok == "End") {
      t.expect("Site");
      t.expect("{");
      t.expect("OFFSET");
      auto& jj = f.joints[static_cast<std::size_t>(self)];
      for (int i = 0; i < 3; ++i) jj.end_site[i] = t.number("End Site offset");
      jj.has_end_site = true;
      t.expect("}");
    } else if (tok == "}") {
      return;
    } else {
      t.fail("unexpected '" + tok + "' in joint " + f.joints[static_cast<std::size_t>(self)].name);
    }
  }
}

}  // namespace

BvhFile parse_bvh_text(const std::string& text, const std::string& source) {
  Tokens t(text, source);
  BvhFile f;
  t.expect("HIERARCHY");
  std::string word = t.expect_any("ROOT");
  if (word == "MOTION") t.fail("the hierarchy is empty (no ROOT joint)");
  if (word != "ROOT") t.fail("expected 'ROOT', got '" + word + "'");
  parse_joint(t, f, -1, 0);
  word = t.expect_any("MOTION");
  if (word == "ROOT") t.fail("a second ROOT: a BVH file holds one hierarchy with one root");
  if (word != "MOTION") t.fail("expected 'MOTION', got '" + word + "'");
  t.expect("Frames:");
  const int frames = t.integer("frame count");
  t.expect("Frame");
  t.expect("Time:");
  f.frame_time = t.number("frame time");
  if (!(f.frame_time > 0)) t.fail("frame time must be positive");
  if (f.channel_count == 0) t.fail("the hierarchy has no channels");
  f.frames.reserve(static_cast<std::size_t>(frames));
  for (int i = 0; i < frames; ++i) {
    std::vector<double> row(static_cast<std::size_t>(f.channel_count));
    for (int c = 0; c < f.channel_count; ++c) {
      std::string tok;
      if (!t.next(&tok))
        throw Error(source + ":" + std::to_string(t.line()) + ": file ends in frame " + std::to_string(i + 1) + " of " +
                    std::to_string(frames) + " (truncated?)");
      char* end = nullptr;
      double v = std::strtod(tok.c_str(), &end);
      if (end == tok.c_str() || *end != '\0' || !std::isfinite(v))
        t.fail("expected a number in frame " + std::to_string(i + 1) + ", got '" + tok + "'");
      row[static_cast<std::size_t>(c)] = v;
    }
    f.frames.push_back(std::move(row));
  }
  std::string extra;
  if (t.next(&extra))
    t.fail("more values than " + std::to_string(frames) + " frames × " + std::to_string(f.channel_count) + " channels");
  return f;
}

BvhFile read_bvh_file(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path.string() + ": cannot open BVH file");
  std::stringstream ss;
  ss << in.rdbuf();
  return parse_bvh_text(ss.str(), path.string());
}

LengthUnit parse_length_unit(const std::string& s) {
  if (s == "auto") return LengthUnit::Auto;
  if (s == "m") return LengthUnit::Metres;
  if (s == "cm") return LengthUnit::Centimetres;
  if (s == "mm") return LengthUnit::Millimetres;
  if (s == "in" || s == "inch") return LengthUnit::Inches;
  throw Error("unknown length unit \"" + s + "\" (expected auto, m, cm, mm or in)");
}

namespace {

double unit_scale(LengthUnit u) {
  switch (u) {
    case LengthUnit::Metres: return 1.0;
    case LengthUnit::Centimetres: return 0.01;
    case LengthUnit::Millimetres: return 0.001;
    case LengthUnit::Inches: return 0.0254;
    case LengthUnit::Auto: break;
  }
  return 1.0;
}

}  // namespace

BvhImport bvh_to_clip(const BvhFile& file, const std::string& source, const BvhImportOptions& options) {
  BvhImport out;
  // 1. Which file joints are the 22 (motion/skeleton_mapping.h).
  const SkeletonMapping map =
      map_skeleton(file, source, options.joint_map.joints.empty() ? nullptr : &options.joint_map);
  out.naming = map.method;
  out.mapping = map;
  for (std::size_t b = 0; b < file.joints.size(); ++b)
    if (std::find(map.joint.begin(), map.joint.end(), static_cast<int>(b)) == map.joint.end())
      out.dropped.push_back(file.joints[b].name);
  if (file.frames.empty()) throw Error(source + ": the motion has no frames");
  auto parent = [&](int b) { return file.joints[static_cast<std::size_t>(b)].parent; };

  // 2. Units.
  double scale = unit_scale(options.units);
  if (options.units == LengthUnit::Auto) {
    // Rest leg length hip -> knee -> ankle (through any dropped joints): ~0.8 m for adults.
    double leg = 0;
    for (int b = map.joint[kLeftAnkle]; b >= 0 && b != map.joint[kLeftHip]; b = parent(b))
      leg += file.joints[static_cast<std::size_t>(b)].offset.norm();
    if (leg > 0.25 && leg < 2.0) scale = 1.0;
    else if (leg > 25 && leg < 200) scale = 0.01;
    else if (leg > 250 && leg < 2000) scale = 0.001;
    else if (leg > 10 && leg <= 25) scale = 0.0254;
    else
      throw Error(source + ": cannot tell the length unit (leg length " + std::to_string(leg) +
                  " in file units); give it with --bvh-units");
  }
  out.unit_scale = scale;

  // 3. Rest positions of the 22 (a virtual joint on its bone), their offsets in Waymark's
  //    axes, then per frame every file joint's global transform and the 22's rotations: a
  //    mapped joint's global rotation is its file joint's (any dropped joints' rotations
  //    folded in), a virtual joint's is its bone's start's.
  const std::size_t nj = file.joints.size();
  std::vector<Eigen::Vector3d> rest(nj);
  for (std::size_t b = 0; b < nj; ++b)
    rest[b] = (file.joints[b].parent < 0 ? Eigen::Vector3d::Zero() : rest[static_cast<std::size_t>(file.joints[b].parent)]) +
              (file.joints[b].parent < 0 ? Eigen::Vector3d::Zero() : file.joints[b].offset);
  const Eigen::Matrix3d& C = map.to_waymark;
  const bool turned = !C.isIdentity();
  std::array<Eigen::Vector3d, kJoints> at{};
  std::array<int, kJoints> source_joint{};  // whose global rotation each of the 22 takes
  for (int k = 0; k < kJoints; ++k) {
    const auto ku = static_cast<std::size_t>(k);
    if (map.joint[ku] >= 0) {
      at[ku] = rest[static_cast<std::size_t>(map.joint[ku])];
      source_joint[ku] = map.joint[ku];
    } else {
      const int e = map.bone_end[ku];
      at[ku] = rest[static_cast<std::size_t>(parent(e))] + map.fraction[ku] * file.joints[static_cast<std::size_t>(e)].offset;
      source_joint[ku] = parent(e);
    }
  }
  MotionClip& clip = out.clip;
  clip.fps = 1.0 / file.frame_time;
  // "Frame Time: 0.03333333" means 30 fps, not 30.0000003.
  if (std::abs(clip.fps - std::round(clip.fps)) < 1e-3 * clip.fps) clip.fps = std::round(clip.fps);
  for (int k = 1; k < kJoints; ++k) {
    const auto ku = static_cast<std::size_t>(k);
    const auto pu = static_cast<std::size_t>(kJointParents[ku]);
    Eigen::Vector3d off = at[ku] - at[pu];
    if (map.joint[ku] >= 0 && map.joint[pu] >= 0) {
      // Summed along the file's chain (bit for bit what the offsets add up to).
      off.setZero();
      for (int b = map.joint[ku]; b >= 0 && b != map.joint[pu]; b = parent(b)) off += file.joints[static_cast<std::size_t>(b)].offset;
    }
    clip.skeleton.offsets[ku] = (turned ? Eigen::Vector3d(C * off) : off) * scale;
  }
  clip.frames.resize(file.frames.size());
  std::vector<Eigen::Matrix3d> grot(nj);
  std::vector<Eigen::Vector3d> gpos(nj);
  std::array<Eigen::Matrix3d, kJoints> g{};
  for (std::size_t fi = 0; fi < file.frames.size(); ++fi) {
    const std::vector<double>& row = file.frames[fi];
    for (std::size_t b = 0; b < nj; ++b) {
      const BvhJoint& j = file.joints[b];
      Eigen::Matrix3d r = Eigen::Matrix3d::Identity();
      Eigen::Vector3d t = j.offset;
      bool has_pos = false;
      Eigen::Vector3d pos = Eigen::Vector3d::Zero();
      for (std::size_t c = 0; c < j.channels.size(); ++c) {
        const double v = row[static_cast<std::size_t>(j.first_channel) + c];
        switch (j.channels[c]) {
          case BvhChannel::Xposition: pos.x() = v; has_pos = true; break;
          case BvhChannel::Yposition: pos.y() = v; has_pos = true; break;
          case BvhChannel::Zposition: pos.z() = v; has_pos = true; break;
          case BvhChannel::Xrotation: r = r * Eigen::AngleAxisd(v * M_PI / 180, Eigen::Vector3d::UnitX()).toRotationMatrix(); break;
          case BvhChannel::Yrotation: r = r * Eigen::AngleAxisd(v * M_PI / 180, Eigen::Vector3d::UnitY()).toRotationMatrix(); break;
          case BvhChannel::Zrotation: r = r * Eigen::AngleAxisd(v * M_PI / 180, Eigen::Vector3d::UnitZ()).toRotationMatrix(); break;
        }
      }
      if (has_pos) t = pos;  // position channels replace the offset (the usual convention)
      if (j.parent < 0) {
        grot[b] = r;
        gpos[b] = t * scale;
      } else {
        const std::size_t p = static_cast<std::size_t>(j.parent);
        grot[b] = grot[p] * r;
        gpos[b] = gpos[p] + grot[p] * (t * scale);
      }
    }
    PoseFrame& pf = clip.frames[fi];
    const Eigen::Vector3d& root = gpos[static_cast<std::size_t>(map.joint[kPelvis])];
    pf.root = turned ? Eigen::Vector3d(C * root) : root;
    for (int k = 0; k < kJoints; ++k) {
      const Eigen::Matrix3d& fr = grot[static_cast<std::size_t>(source_joint[static_cast<std::size_t>(k)])];
      g[static_cast<std::size_t>(k)] = turned ? Eigen::Matrix3d(C * fr * C.transpose()) : fr;
    }
    for (int k = 0; k < kJoints; ++k) {
      const int p = kJointParents[static_cast<std::size_t>(k)];
      pf.local[static_cast<std::size_t>(k)] =
          p < 0 ? g[static_cast<std::size_t>(k)]
                : Eigen::Matrix3d(g[static_cast<std::size_t>(p)].transpose() * g[static_cast<std::size_t>(k)]);
    }
  }
  return out;
}

BvhImportOptions bvh_import_options(const std::string& units, const std::string& joint_map_path) {
  BvhImportOptions o;
  o.units = parse_length_unit(units);
  if (!joint_map_path.empty()) o.joint_map = read_joint_map(joint_map_path);
  return o;
}

BvhImport read_bvh(const fs::path& path, const BvhImportOptions& options) {
  return bvh_to_clip(read_bvh_file(path), path.string(), options);
}

std::string write_bvh(const TreeMotion& m, double per_metre, const Eigen::Matrix3d& to_file) {
  const bool turned = !to_file.isIdentity();
  std::ostringstream s;
  char buf[128];
  auto v3 = [&](const Eigen::Vector3d& v) {
    const Eigen::Vector3d w = (turned ? Eigen::Vector3d(to_file * v) : v) * per_metre;
    std::snprintf(buf, sizeof buf, "%.6f %.6f %.6f", w.x(), w.y(), w.z());
    return std::string(buf);
  };
  std::vector<std::vector<int>> children(m.joints());
  int root = -1;
  for (std::size_t j = 0; j < m.joints(); ++j) {
    if (m.parents[j] < 0) root = static_cast<int>(j);
    else children[static_cast<std::size_t>(m.parents[j])].push_back(static_cast<int>(j));
  }
  if (root < 0) throw Error("BVH writer: the hierarchy has no root");
  std::vector<int> order;  // depth first: the channel order of every frame line
  std::function<void(int, int)> emit = [&](int j, int depth) {
    const std::string ind(static_cast<std::size_t>(depth) * 2, ' ');
    const auto ju = static_cast<std::size_t>(j);
    order.push_back(j);
    s << ind << (depth == 0 ? "ROOT " : "JOINT ") << m.names[ju] << "\n" << ind << "{\n";
    s << ind << "  OFFSET " << v3(depth == 0 ? Eigen::Vector3d::Zero() : m.offsets[ju]) << "\n";
    if (depth == 0)
      s << ind << "  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n";
    else
      s << ind << "  CHANNELS 3 Zrotation Xrotation Yrotation\n";
    for (int c : children[ju]) emit(c, depth + 1);
    if (children[ju].empty())
      s << ind << "  End Site\n" << ind << "  {\n" << ind << "    OFFSET " << v3(m.end_sites[ju]) << "\n" << ind << "  }\n";
    s << ind << "}\n";
  };
  s << "HIERARCHY\n";
  emit(root, 0);
  s << "MOTION\nFrames: " << m.frames() << "\n";
  std::snprintf(buf, sizeof buf, "Frame Time: %.8f\n", 1.0 / m.fps);
  s << buf;
  for (std::size_t f = 0; f < m.frames(); ++f) {
    s << v3(m.root[f]);
    for (int j : order) {
      const Eigen::Matrix3d& r = m.local[f][static_cast<std::size_t>(j)];
      const Eigen::Vector3d e = matrix_to_euler_zxy(turned ? Eigen::Matrix3d(to_file * r * to_file.transpose()) : r);
      std::snprintf(buf, sizeof buf, " %.6f %.6f %.6f", e.x() + 0.0, e.y() + 0.0, e.z() + 0.0);
      s << buf;
    }
    s << "\n";
  }
  return s.str();
}

std::string write_bvh(const MotionClip& clip, LengthUnit units) {
  if (units != LengthUnit::Metres && units != LengthUnit::Centimetres)
    throw Error("BVH output units must be m or cm");
  return write_bvh(tree_motion(clip, kBvhOrder), units == LengthUnit::Metres ? 1.0 : 100.0);
}

}  // namespace waymark
