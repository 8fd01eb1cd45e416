#pragma once
// Helpers shared by the test suites: temporary folders, small files, the shared data path.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "planning/astar.h"

namespace waymark::test {
namespace fs = std::filesystem;

inline fs::path source_dir() { return WAYMARK_SOURCE_DIR; }

// Runs the built `waymark` with `args` (a shell command line), stdout and stderr together.
struct CliRun {
  int rc = -1;
  std::string out;
};
// Any shell command line, stdout and stderr together.
inline CliRun run_shell(const std::string& command) {
  const std::string cmd = command + " 2>&1";
  CliRun r;
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return r;
  char buf[4096];
  std::size_t n;
  while ((n = fread(buf, 1, sizeof buf, p)) > 0) r.out.append(buf, n);
  const int status = pclose(p);
  r.rc = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}
inline CliRun run_waymark(const std::string& args) { return run_shell(std::string(WAYMARK_BINARY) + " " + args); }
inline fs::path shared_dir() { return WAYMARK_SHARED_DIR; }
inline bool have_shared() { return fs::exists(shared_dir() / "data"); }
// Tests that go over every SAMP take read every k-th under the sanitizers
// (WAYMARK_TEST_TAKE_STRIDE, set by scripts/sanitize.sh): the same code paths in a fraction of
// the time; the main build reads them all.
inline std::size_t take_stride() {
  const char* v = std::getenv("WAYMARK_TEST_TAKE_STRIDE");
  return v ? static_cast<std::size_t>(std::max(1, std::atoi(v))) : 1;
}

// A fresh folder under the system temp dir, removed when the object dies.
class TempDir {
 public:
  TempDir() {
    static std::mt19937_64 rng(std::random_device{}());
    path_ = fs::temp_directory_path() / ("waymark_test_" + std::to_string(rng()));
    fs::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  const fs::path& path() const { return path_; }
  fs::path operator/(const std::string& s) const { return path_ / s; }

 private:
  fs::path path_;
};

inline void write_text(const fs::path& p, const std::string& s) {
  fs::create_directories(p.parent_path());
  std::ofstream out(p, std::ios::binary);
  out << s;
}

inline std::string read_text(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// OBJ of the axis-aligned box [lo, hi], outward counter-clockwise faces.
inline std::string box_obj(double x0, double y0, double z0, double x1, double y1, double z1) {
  std::ostringstream s;
  const double xs[2] = {x0, x1}, ys[2] = {y0, y1}, zs[2] = {z0, z1};
  for (int i = 0; i < 8; ++i) s << "v " << xs[i & 1] << " " << ys[(i >> 1) & 1] << " " << zs[(i >> 2) & 1] << "\n";
  static const int q[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& f : q) {
    s << "f " << f[0] + 1 << " " << f[1] + 1 << " " << f[2] + 1 << "\n";
    s << "f " << f[0] + 1 << " " << f[2] + 1 << " " << f[3] + 1 << "\n";
  }
  return s.str();
}

// A small grid from rows of text: '#' blocked, anything else free.
struct TextGrid {
  int w, h;
  std::vector<std::uint8_t> b;
  explicit TextGrid(const std::vector<std::string>& rows)
      : w(static_cast<int>(rows[0].size())), h(static_cast<int>(rows.size())) {
    for (const auto& r : rows)
      for (char c : r) b.push_back(c == '#');
  }
  GridView view() const { return {b.data(), w, h}; }
};

}  // namespace waymark::test
