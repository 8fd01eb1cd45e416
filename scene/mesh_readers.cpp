// Waymark's own readers for OBJ, OFF, PLY (ASCII and binary) and STL (ASCII and binary).
// Every count and index in a file is checked against what the file holds before it is
// used, so a malformed or hostile file ends in an Error naming the file and the line or
// element, never in a hang or an allocation the file's size does not justify. (OpenMesh's
// readers were replaced after fuzzing found its PLY header check looping forever on a
// header without end_header: docs/design-notes.md.)
#include "scene/mesh_readers.h"

#include <algorithm>
#include <charconv>
#include <cstring>
#include <fstream>
#include <sstream>

#include "core/error.h"

namespace waymark {
namespace {

std::string read_all(const std::filesystem::path& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw Error(path.string() + ": cannot open mesh file");
  std::ostringstream s;
  s << f.rdbuf();
  return s.str();
}

bool is_space(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v'; }

// Whitespace-separated tokens of one line.
std::vector<std::string_view> split(std::string_view line) {
  std::vector<std::string_view> out;
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && is_space(line[i])) ++i;
    std::size_t j = i;
    while (j < line.size() && !is_space(line[j])) ++j;
    if (j > i) out.push_back(line.substr(i, j - i));
    i = j;
  }
  return out;
}

bool to_double(std::string_view s, double& v) {
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  return r.ec == std::errc() && r.ptr == s.data() + s.size();
}

bool to_long(std::string_view s, long long& v) {
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  return r.ec == std::errc() && r.ptr == s.data() + s.size();
}

// Lines of a text file with their 1-based numbers; `#` starts a comment.
struct Lines {
  explicit Lines(const std::string& text) : text_(text) {}
  bool next(std::string_view& line, bool strip_comments = true) {
    while (pos_ < text_.size()) {
      std::size_t end = text_.find('\n', pos_);
      if (end == std::string::npos) end = text_.size();
      std::string_view l(text_.data() + pos_, end - pos_);
      pos_ = end + 1;
      ++number;
      if (strip_comments) {
        const auto hash = l.find('#');
        if (hash != std::string_view::npos) l = l.substr(0, hash);
      }
      if (l.find_first_not_of(" \t\r\f\v") != std::string_view::npos) {  // callers split it
        line = l;
        return true;
      }
    }
    return false;
  }
  std::size_t number = 0;

 private:
  const std::string& text_;
  std::size_t pos_ = 0;
};

[[noreturn]] void fail(const std::filesystem::path& path, std::size_t line, const std::string& what) {
  throw Error(path.string() + ":" + std::to_string(line) + ": " + what);
}

// Fan triangulation of a polygon of vertex indices.
void add_polygon(TriangleMesh& mesh, const std::vector<int>& poly) {
  for (std::size_t k = 1; k + 1 < poly.size(); ++k) mesh.faces.push_back({poly[0], poly[k], poly[k + 1]});
}

TriangleMesh read_obj(const std::filesystem::path& path, const std::string& text) {
  TriangleMesh mesh;
  Lines lines(text);
  std::string_view line;
  std::vector<int> poly;
  while (lines.next(line)) {
    const auto t = split(line);
    if (t[0] == "v") {
      if (t.size() < 4) fail(path, lines.number, "vertex needs 3 coordinates");
      Eigen::Vector3d v;
      for (int k = 0; k < 3; ++k)
        if (!to_double(t[static_cast<std::size_t>(k + 1)], v[k]))
          fail(path, lines.number,
               "malformed vertex coordinate '" + std::string(t[static_cast<std::size_t>(k + 1)]) + "'");
      mesh.vertices.push_back(v);
    } else if (t[0] == "f") {
      if (t.size() < 4) fail(path, lines.number, "face needs at least 3 vertices");
      poly.clear();
      for (std::size_t k = 1; k < t.size(); ++k) {
        // "i", "i/j", "i//n", "i/j/n": the vertex index is the part before the first slash.
        const std::string_view idx = t[k].substr(0, t[k].find('/'));
        long long i = 0;
        if (!to_long(idx, i) || i == 0) fail(path, lines.number, "malformed face index '" + std::string(t[k]) + "'");
        const long long n = static_cast<long long>(mesh.vertices.size());
        const long long at = i > 0 ? i - 1 : n + i;  // negative: relative to the last vertex
        if (at < 0 || at >= n)
          fail(path, lines.number,
               "face index " + std::to_string(i) + " refers to a vertex not defined before it (" + std::to_string(n) +
                   " so far)");
        poly.push_back(static_cast<int>(at));
      }
      add_polygon(mesh, poly);
    }
    // vt, vn, g, o, s, usemtl, mtllib, l, p and other statements carry nothing Waymark needs.
  }
  return mesh;
}

TriangleMesh read_off(const std::filesystem::path& path, const std::string& text) {
  TriangleMesh mesh;
  Lines lines(text);
  std::string_view line;
  if (!lines.next(line)) throw Error(path.string() + ": empty OFF file");
  auto t = split(line);
  // Header "OFF" (or COFF, NOFF, CNOFF: extra per-vertex values are ignored); the counts may
  // follow on the same line.
  const std::string_view magic = t[0];
  if (magic.size() < 3 || magic.substr(magic.size() - 3) != "OFF" || magic.size() > 5)
    fail(path, lines.number, "not an OFF file (first word '" + std::string(magic) + "')");
  if (magic.find('4') != std::string_view::npos || magic.find('n') != std::string_view::npos)
    fail(path, lines.number, "only 3D OFF files are supported");
  std::vector<std::string_view> counts(t.begin() + 1, t.end());
  if (counts.empty()) {
    if (!lines.next(line)) fail(path, lines.number, "missing vertex and face counts");
    counts = split(line);
  }
  long long nv = 0, nf = 0;
  if (counts.size() < 2 || !to_long(counts[0], nv) || !to_long(counts[1], nf) || nv < 0 || nf < 0)
    fail(path, lines.number, "expected 'vertices faces edges' counts");
  // Each vertex and face takes a line: counts beyond the file's line count are wrong.
  const auto line_count = static_cast<long long>(std::count(text.begin(), text.end(), '\n')) + 1;
  if (nv > line_count || nf > line_count || nv + nf > line_count)
    fail(path, lines.number,
         "counts (" + std::to_string(nv) + " vertices, " + std::to_string(nf) + " faces) exceed the file's " +
             std::to_string(line_count) + " lines");
  mesh.vertices.reserve(static_cast<std::size_t>(nv));
  for (long long i = 0; i < nv; ++i) {
    if (!lines.next(line)) fail(path, lines.number, "file ends after " + std::to_string(i) + " of the vertices");
    t = split(line);
    Eigen::Vector3d v;
    if (t.size() < 3) fail(path, lines.number, "vertex needs 3 coordinates");
    for (int k = 0; k < 3; ++k)
      if (!to_double(t[static_cast<std::size_t>(k)], v[k])) fail(path, lines.number, "malformed vertex coordinate");
    mesh.vertices.push_back(v);
  }
  std::vector<int> poly;
  for (long long i = 0; i < nf; ++i) {
    if (!lines.next(line)) fail(path, lines.number, "file ends after " + std::to_string(i) + " of the faces");
    t = split(line);
    long long n = 0;
    if (!to_long(t[0], n) || n < 3 || static_cast<std::size_t>(n) + 1 > t.size())
      fail(path, lines.number, "face needs a vertex count of at least 3 and that many indices");
    poly.clear();
    for (long long k = 1; k <= n; ++k) {
      long long idx = 0;
      if (!to_long(t[static_cast<std::size_t>(k)], idx) || idx < 0 || idx >= nv)
        fail(path, lines.number,
             "face index '" + std::string(t[static_cast<std::size_t>(k)]) + "' is not a vertex (0.." +
                 std::to_string(nv - 1) + ")");
      poly.push_back(static_cast<int>(idx));
    }
    add_polygon(mesh, poly);
  }
  return mesh;
}

// ---- PLY ----------------------------------------------------------------------------------
enum class PlyType { I8, U8, I16, U16, I32, U32, F32, F64 };

bool ply_type(std::string_view s, PlyType& t) {
  static const std::pair<const char*, PlyType> kTypes[] = {
      {"char", PlyType::I8},   {"int8", PlyType::I8},     {"uchar", PlyType::U8},   {"uint8", PlyType::U8},
      {"short", PlyType::I16}, {"int16", PlyType::I16},   {"ushort", PlyType::U16}, {"uint16", PlyType::U16},
      {"int", PlyType::I32},   {"int32", PlyType::I32},   {"uint", PlyType::U32},   {"uint32", PlyType::U32},
      {"float", PlyType::F32}, {"float32", PlyType::F32}, {"double", PlyType::F64}, {"float64", PlyType::F64}};
  for (const auto& [name, type] : kTypes)
    if (s == name) {
      t = type;
      return true;
    }
  return false;
}

std::size_t ply_size(PlyType t) {
  switch (t) {
    case PlyType::I8:
    case PlyType::U8:
      return 1;
    case PlyType::I16:
    case PlyType::U16:
      return 2;
    case PlyType::I32:
    case PlyType::U32:
    case PlyType::F32:
      return 4;
    case PlyType::F64:
      return 8;
  }
  return 1;
}

struct PlyProperty {
  std::string name;
  bool list = false;
  PlyType count_type = PlyType::U8, type = PlyType::F32;
};

struct PlyElement {
  std::string name;
  long long count = 0;
  std::vector<PlyProperty> properties;
};

// Reads values of a PLY body, ASCII or binary, with bounds checks.
class PlyBody {
 public:
  PlyBody(const std::filesystem::path& path, const std::string& text, std::size_t start, int format)
      : path_(path), text_(text), pos_(start), format_(format) {}

  double value(PlyType t) {
    if (format_ == 0) {
      while (pos_ < text_.size() && (is_space(text_[pos_]) || text_[pos_] == '\n')) ++pos_;
      std::size_t end = pos_;
      while (end < text_.size() && !is_space(text_[end]) && text_[end] != '\n') ++end;
      if (end == pos_) truncated();
      double v = 0;
      if (!to_double(std::string_view(text_.data() + pos_, end - pos_), v))
        throw Error(path_.string() + ": malformed number '" +
                    text_.substr(pos_, std::min<std::size_t>(end - pos_, 32)) + "' in the PLY data");
      pos_ = end;
      return v;
    }
    const std::size_t n = ply_size(t);
    if (text_.size() - pos_ < n) truncated();
    unsigned char b[8];
    std::memcpy(b, text_.data() + pos_, n);
    pos_ += n;
    if (format_ == 2) std::reverse(b, b + n);  // big endian
    switch (t) {
      case PlyType::I8:
        return static_cast<std::int8_t>(b[0]);
      case PlyType::U8:
        return b[0];
      case PlyType::I16: {
        std::int16_t v;
        std::memcpy(&v, b, 2);
        return v;
      }
      case PlyType::U16: {
        std::uint16_t v;
        std::memcpy(&v, b, 2);
        return v;
      }
      case PlyType::I32: {
        std::int32_t v;
        std::memcpy(&v, b, 4);
        return v;
      }
      case PlyType::U32: {
        std::uint32_t v;
        std::memcpy(&v, b, 4);
        return v;
      }
      case PlyType::F32: {
        float v;
        std::memcpy(&v, b, 4);
        return v;
      }
      case PlyType::F64: {
        double v;
        std::memcpy(&v, b, 8);
        return v;
      }
    }
    return 0;
  }
  std::size_t remaining() const { return text_.size() - pos_; }
  [[noreturn]] void truncated() const {
    throw Error(path_.string() + ": PLY data ends before the counts of its header (truncated file?)");
  }

 private:
  const std::filesystem::path& path_;
  const std::string& text_;
  std::size_t pos_;
  int format_;  // 0 ascii, 1 binary little endian, 2 binary big endian
};

TriangleMesh read_ply(const std::filesystem::path& path, const std::string& text) {
  if (text.compare(0, 3, "ply") != 0) throw Error(path.string() + ": not a PLY file (no 'ply' magic)");
  std::vector<PlyElement> elements;
  int format = -1;
  std::size_t pos = 0, line_no = 0;
  bool ended = false;
  while (pos < text.size()) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string::npos) end = text.size();
    const std::string_view line(text.data() + pos, end - pos);
    pos = end + 1;
    ++line_no;
    const auto t = split(line);
    if (t.empty() || t[0] == "comment" || t[0] == "obj_info" || (line_no == 1 && t[0] == "ply")) continue;
    if (t[0] == "end_header") {
      ended = true;
      break;
    }
    if (t[0] == "format") {
      if (t.size() < 2) fail(path, line_no, "format line needs a format");
      if (t[1] == "ascii")
        format = 0;
      else if (t[1] == "binary_little_endian")
        format = 1;
      else if (t[1] == "binary_big_endian")
        format = 2;
      else
        fail(path, line_no, "unknown PLY format '" + std::string(t[1]) + "'");
    } else if (t[0] == "element") {
      long long n = 0;
      if (t.size() != 3 || !to_long(t[2], n) || n < 0) fail(path, line_no, "expected 'element NAME COUNT'");
      elements.push_back({std::string(t[1]), n, {}});
    } else if (t[0] == "property") {
      if (elements.empty()) fail(path, line_no, "property before any element");
      PlyProperty p;
      if (t.size() == 5 && t[1] == "list") {
        p.list = true;
        if (!ply_type(t[2], p.count_type) || !ply_type(t[3], p.type)) fail(path, line_no, "unknown list property type");
        p.name = std::string(t[4]);
      } else if (t.size() == 3) {
        if (!ply_type(t[1], p.type)) fail(path, line_no, "unknown property type '" + std::string(t[1]) + "'");
        p.name = std::string(t[2]);
      } else {
        fail(path, line_no, "expected 'property TYPE NAME' or 'property list COUNT_TYPE TYPE NAME'");
      }
      elements.back().properties.push_back(p);
    } else {
      fail(path, line_no, "unexpected header line '" + std::string(t[0]) + "'");
    }
  }
  if (!ended) throw Error(path.string() + ": PLY header has no end_header line");
  if (format < 0) throw Error(path.string() + ": PLY header has no format line");

  PlyBody body(path, text, std::min(pos, text.size()), format);
  TriangleMesh mesh;
  std::vector<int> poly;
  bool have_vertices = false;
  for (const PlyElement& el : elements) {
    // Every row takes at least one byte (binary) or two characters (ASCII): larger counts
    // cannot be in the file, and nothing is reserved beyond what it can hold.
    std::size_t row_min = 0;
    for (const auto& p : el.properties) row_min += p.list ? ply_size(p.count_type) : ply_size(p.type);
    if (format == 0) row_min = 2 * el.properties.size();
    if (row_min > 0 && static_cast<unsigned long long>(el.count) > body.remaining() / row_min) body.truncated();
    const bool is_vertex = el.name == "vertex", is_face = el.name == "face";
    int ix = -1, iy = -1, iz = -1, iface = -1;
    for (std::size_t k = 0; k < el.properties.size(); ++k) {
      const auto& p = el.properties[k];
      if (p.name == "x" && !p.list) ix = static_cast<int>(k);
      if (p.name == "y" && !p.list) iy = static_cast<int>(k);
      if (p.name == "z" && !p.list) iz = static_cast<int>(k);
      if ((p.name == "vertex_indices" || p.name == "vertex_index") && p.list) iface = static_cast<int>(k);
    }
    if (is_vertex) {
      if (ix < 0 || iy < 0 || iz < 0) throw Error(path.string() + ": PLY vertex element lacks x, y or z");
      mesh.vertices.reserve(static_cast<std::size_t>(el.count));
      have_vertices = true;
    }
    if (is_face && iface < 0) throw Error(path.string() + ": PLY face element lacks a vertex_indices list");
    if (is_face && !have_vertices) throw Error(path.string() + ": PLY face element comes before the vertex element");
    if (el.properties.empty()) continue;  // rows of nothing: no bytes to read
    for (long long r = 0; r < el.count; ++r) {
      Eigen::Vector3d v = Eigen::Vector3d::Zero();
      for (std::size_t k = 0; k < el.properties.size(); ++k) {
        const auto& p = el.properties[k];
        if (!p.list) {
          const double x = body.value(p.type);
          if (static_cast<int>(k) == ix) v.x() = x;
          if (static_cast<int>(k) == iy) v.y() = x;
          if (static_cast<int>(k) == iz) v.z() = x;
          continue;
        }
        const double nd = body.value(p.count_type);
        if (!(nd >= 0) || nd > static_cast<double>(body.remaining()))
          throw Error(path.string() + ": PLY " + el.name + " " + std::to_string(r) + " has an impossible list length");
        const auto n = static_cast<std::size_t>(nd);
        const bool indices = is_face && static_cast<int>(k) == iface;
        if (indices) poly.clear();
        for (std::size_t i = 0; i < n; ++i) {
          const double x = body.value(p.type);
          if (!indices) continue;
          if (!(x >= 0 && x < static_cast<double>(mesh.vertices.size())) ||
              x != static_cast<double>(static_cast<long long>(x)))
            throw Error(path.string() + ": PLY face " + std::to_string(r) + " has index " + std::to_string(x) +
                        ", not a vertex (0.." + std::to_string(static_cast<long long>(mesh.vertices.size()) - 1) + ")");
          poly.push_back(static_cast<int>(x));
        }
        if (indices) {
          if (poly.size() < 3)
            throw Error(path.string() + ": PLY face " + std::to_string(r) + " has fewer than 3 vertices");
          add_polygon(mesh, poly);
        }
      }
      if (is_vertex) mesh.vertices.push_back(v);
    }
  }
  return mesh;
}

// ---- STL ----------------------------------------------------------------------------------
TriangleMesh read_stl(const std::filesystem::path& path, const std::string& text) {
  TriangleMesh mesh;
  auto add_triangle = [&](const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
    const int base = static_cast<int>(mesh.vertices.size());
    mesh.vertices.push_back(a);
    mesh.vertices.push_back(b);
    mesh.vertices.push_back(c);
    mesh.faces.push_back({base, base + 1, base + 2});
  };
  if (text.size() >= 84) {
    std::uint32_t n = 0;
    std::memcpy(&n, text.data() + 80, 4);
    if (84 + 50ull * n == text.size()) {
      mesh.vertices.reserve(3ull * n);
      mesh.faces.reserve(n);
      for (std::uint32_t i = 0; i < n; ++i) {
        float f[12];
        std::memcpy(f, text.data() + 84 + 50ull * i, sizeof f);
        add_triangle({f[3], f[4], f[5]}, {f[6], f[7], f[8]}, {f[9], f[10], f[11]});
      }
      return mesh;
    }
    if (text.compare(0, 5, "solid") != 0)
      throw Error(path.string() + ": binary STL says " + std::to_string(n) + " triangles (" +
                  std::to_string(84 + 50ull * n) + " bytes) but the file has " + std::to_string(text.size()) +
                  " bytes (truncated?)");
  }
  if (text.compare(0, 5, "solid") != 0)
    throw Error(path.string() + ": not an STL file (too short for binary, no 'solid')");
  Lines lines(text);
  std::string_view line;
  std::vector<Eigen::Vector3d> corners;
  while (lines.next(line, false)) {
    const auto t = split(line);
    if (t[0] == "vertex") {
      Eigen::Vector3d v;
      if (t.size() != 4) fail(path, lines.number, "vertex needs 3 coordinates");
      for (int k = 0; k < 3; ++k)
        if (!to_double(t[static_cast<std::size_t>(k + 1)], v[k]))
          fail(path, lines.number, "malformed vertex coordinate");
      corners.push_back(v);
    } else if (t[0] == "endloop") {
      if (corners.size() != 3)
        fail(path, lines.number, "facet loop has " + std::to_string(corners.size()) + " vertices, not 3");
      add_triangle(corners[0], corners[1], corners[2]);
      corners.clear();
    } else if (t[0] != "solid" && t[0] != "facet" && t[0] != "outer" && t[0] != "endfacet" && t[0] != "endsolid") {
      fail(path, lines.number, "unexpected '" + std::string(t[0]) + "' in ASCII STL");
    }
  }
  if (!corners.empty()) throw Error(path.string() + ": ASCII STL ends inside a facet (truncated?)");
  return mesh;
}

}  // namespace

TriangleMesh read_mesh_file(const std::filesystem::path& path, const std::string& lower_extension) {
  return parse_mesh_text(read_all(path), lower_extension, path);
}

TriangleMesh parse_mesh_text(const std::string& text, const std::string& lower_extension,
                             const std::filesystem::path& path) {
  TriangleMesh mesh;
  if (lower_extension == ".obj")
    mesh = read_obj(path, text);
  else if (lower_extension == ".off")
    mesh = read_off(path, text);
  else if (lower_extension == ".ply")
    mesh = read_ply(path, text);
  else if (lower_extension == ".stl")
    mesh = read_stl(path, text);
  else
    throw Error(path.string() + ": no reader for '" + lower_extension + "'");
  for (std::size_t i = 0; i < mesh.vertices.size(); ++i)
    if (!mesh.vertices[i].allFinite())
      throw Error(path.string() + ": vertex " + std::to_string(i + 1) + " has a non-finite coordinate");
  return mesh;
}

}  // namespace waymark
