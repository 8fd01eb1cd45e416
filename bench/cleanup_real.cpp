// The foot-contact cleanup's cost on real motion. A cleanup that is right leaves real people's
// feet where they were, so this applies `lock_foot_contacts` to real takes — every contact label
// on, as the shipped models predict them — and writes them as a motion set that
// `waymark eval` compares with the originals:
//   build/bench/cleanup_real ../shared/data/samp out/cleanup-real [--max-speed 0.3 ...]
//   build/waymark eval --reference ../shared/data/samp --generated out/cleanup-real --fd-stride 10 --json
// (scripts/benchmark-cleanup.sh runs both). FD 0 and the takes' own foot sliding would be a
// cleanup that changes nothing; the figures of each cleanup version are in
// docs/benchmark/history.md. IN is a dataset folder (motions/*.bvh with their *.json, and
// objects/); OUT gets motions/ (the cleaned BVH in metres beside a copy of each take's JSON)
// and a copy of objects/. Options override FootLockOptions' defaults (motion/foot_contact.h).
#include <algorithm>
#include <array>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <string>
#include <vector>

#include <unistd.h>

#include "motion/bvh.h"
#include "motion/foot_contact.h"

namespace fs = std::filesystem;

namespace waymark {
namespace {

int usage() {
  std::cerr << "usage: cleanup_real IN_DATASET OUT_DIR [--max-speed M/S] [--max-height M] [--toe-roll DEG]\n"
               "                    [--heel-roll DEG] [--pelvis-drop M] [--swing-lift M] [--none]\n"
               "  --none writes the takes unchanged (the same BVH writer: eval's FD is then 0)\n";
  return 2;
}

int run(int argc, char** argv) {
  std::vector<std::string> args(argv + 1, argv + argc);
  std::vector<std::string> paths;
  FootLockOptions o;
  bool none = false;
  std::map<std::string, double*> knobs = {{"--max-speed", &o.max_speed},         {"--max-height", &o.max_height},
                                          {"--toe-roll", &o.max_toe_roll_deg},   {"--heel-roll", &o.max_heel_roll_deg},
                                          {"--pelvis-drop", &o.max_pelvis_drop}, {"--swing-lift", &o.swing_lift}};
  for (std::size_t i = 0; i < args.size(); ++i) {
    if (args[i] == "--none") {
      none = true;
    } else if (auto k = knobs.find(args[i]); k != knobs.end()) {
      if (i + 1 == args.size()) return usage();
      char* end = nullptr;
      *k->second = std::strtod(args[++i].c_str(), &end);
      if (end == args[i].c_str() || *end != '\0') {
        std::cerr << "cleanup_real: " << args[i - 1] << ": not a number: " << args[i] << "\n";
        return 2;
      }
    } else if (!args[i].empty() && args[i][0] == '-') {
      return usage();
    } else {
      paths.push_back(args[i]);
    }
  }
  if (paths.size() != 2) return usage();
  const fs::path in = paths[0], out = paths[1];
  if (!fs::is_directory(in / "motions")) {
    std::cerr << "cleanup_real: " << (in / "motions").string() << ": no such folder (IN is a dataset: motions/, objects/)\n";
    return 1;
  }
  fs::create_directories(out / "motions");
  if (fs::is_directory(in / "objects"))
    fs::copy(in / "objects", out / "objects", fs::copy_options::recursive | fs::copy_options::overwrite_existing);
  std::vector<fs::path> takes;
  for (const auto& e : fs::directory_iterator(in / "motions"))
    if (e.path().extension() == ".bvh") takes.push_back(e.path());
  std::sort(takes.begin(), takes.end());
  std::size_t frames = 0, locked = 0;
  const bool tty = isatty(STDERR_FILENO) != 0;
  for (std::size_t i = 0; i < takes.size(); ++i) {
    const fs::path& bvh = takes[i];
    MotionClip clip = read_bvh(bvh).clip;
    if (!none) {
      const std::vector<std::array<double, kContacts>> contacts(clip.frames.size(), [] {
        std::array<double, kContacts> c{};
        c.fill(1.0);
        return c;
      }());
      locked += lock_foot_contacts(clip, contacts, 0.0, o).locked_frames;
    }
    frames += clip.frames.size();
    const fs::path written = out / "motions" / bvh.filename();
    std::ofstream f(written);
    f << write_bvh(clip, LengthUnit::Metres);
    if (!f.flush()) {
      std::cerr << (tty ? "\n" : "") << "cleanup_real: " << written.string() << ": cannot write\n";
      return 1;
    }
    fs::path json = bvh;
    json.replace_extension(".json");
    if (fs::exists(json))
      fs::copy_file(json, out / "motions" / json.filename(), fs::copy_options::overwrite_existing);
    if (tty) std::cerr << "\rcleanup_real: " << i + 1 << " / " << takes.size() << " takes" << std::flush;
  }
  std::cerr << (tty ? "\r" : "") << "cleanup_real: " << takes.size() << " takes, " << frames << " frames, " << locked
            << " foot-frames planted -> " << out.string() << "\n";
  return 0;
}

}  // namespace
}  // namespace waymark

int main(int argc, char** argv) {
  try {
    return waymark::run(argc, argv);
  } catch (const std::exception& e) {
    std::cerr << "cleanup_real: " << e.what() << "\n";
    return 1;
  }
}
