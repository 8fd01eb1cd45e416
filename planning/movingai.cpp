#include "planning/movingai.h"

#include <fstream>
#include <sstream>

#include "core/error.h"

namespace waymark {
namespace fs = std::filesystem;

namespace {
[[noreturn]] void fail(const fs::path& p, int line, const std::string& msg) {
  throw Error(p.string() + ":" + std::to_string(line) + ": " + msg);
}
std::ifstream open(const fs::path& p) {
  std::ifstream in(p);
  if (!in) throw Error(p.string() + ": cannot open file");
  return in;
}
void strip_cr(std::string& s) {
  if (!s.empty() && s.back() == '\r') s.pop_back();
}
}  // namespace

MovingAiMap read_movingai_map(const fs::path& path) {
  std::ifstream in = open(path);
  MovingAiMap map;
  std::string line;
  int lineno = 0;
  bool have_type = false;
  while (std::getline(in, line)) {
    ++lineno;
    strip_cr(line);
    std::istringstream ls(line);
    std::string key;
    ls >> key;
    if (key == "type") {
      std::string t;
      ls >> t;
      if (t != "octile") fail(path, lineno, "expected 'type octile', got 'type " + t + "'");
      have_type = true;
    } else if (key == "height") {
      if (!(ls >> map.height) || map.height <= 0) fail(path, lineno, "expected 'height N' with N > 0");
    } else if (key == "width") {
      if (!(ls >> map.width) || map.width <= 0) fail(path, lineno, "expected 'width N' with N > 0");
    } else if (key == "map") {
      break;
    } else {
      fail(path, lineno, "unexpected header line '" + line + "'");
    }
  }
  if (!have_type) fail(path, lineno, "missing 'type octile' header");
  if (map.width <= 0 || map.height <= 0) fail(path, lineno, "missing width or height before 'map'");
  if (static_cast<double>(map.width) * map.height > 1e8) fail(path, lineno, "map is too large");
  map.blocked.assign(static_cast<std::size_t>(map.width) * map.height, 1);
  for (int y = 0; y < map.height; ++y) {
    if (!std::getline(in, line))
      fail(path, lineno, "map ends after " + std::to_string(y) + " of " + std::to_string(map.height) + " rows");
    ++lineno;
    strip_cr(line);
    if (static_cast<int>(line.size()) != map.width)
      fail(path, lineno,
           "row has " + std::to_string(line.size()) + " characters, expected " + std::to_string(map.width));
    for (int x = 0; x < map.width; ++x) {
      char c = line[static_cast<std::size_t>(x)];
      std::uint8_t b;
      switch (c) {
        case '.':
        case 'G':
        case 'S':
          b = 0;
          break;
        case '@':
        case 'O':
        case 'T':
        case 'W':
          b = 1;
          break;
        default:
          fail(path, lineno, std::string("unknown map character '") + c + "' in column " + std::to_string(x + 1));
      }
      map.blocked[static_cast<std::size_t>(y) * map.width + x] = b;
    }
  }
  return map;
}

std::vector<MovingAiScenario> read_movingai_scenarios(const fs::path& path) {
  std::ifstream in = open(path);
  std::string line;
  int lineno = 0;
  if (!std::getline(in, line)) fail(path, 1, "empty scenario file");
  ++lineno;
  strip_cr(line);
  if (line.rfind("version", 0) != 0) fail(path, 1, "expected 'version 1'");
  std::vector<MovingAiScenario> out;
  while (std::getline(in, line)) {
    ++lineno;
    strip_cr(line);
    if (line.empty()) continue;
    std::istringstream ls(line);
    std::vector<std::string> f;
    std::string tok;
    while (std::getline(ls, tok, '\t')) f.push_back(tok);
    if (f.size() != 9) fail(path, lineno, "expected 9 tab-separated fields, got " + std::to_string(f.size()));
    MovingAiScenario s;
    try {
      std::size_t used = 0;
      auto to_i = [&](const std::string& v) {
        int r = std::stoi(v, &used);
        if (used != v.size()) throw std::invalid_argument(v);
        return r;
      };
      s.bucket = to_i(f[0]);
      s.map = f[1];
      s.map_width = to_i(f[2]);
      s.map_height = to_i(f[3]);
      s.start_x = to_i(f[4]);
      s.start_y = to_i(f[5]);
      s.goal_x = to_i(f[6]);
      s.goal_y = to_i(f[7]);
      s.optimal = std::stod(f[8], &used);
    } catch (const std::exception&) {
      fail(path, lineno, "malformed number in scenario line");
    }
    out.push_back(s);
  }
  return out;
}

}  // namespace waymark
