#include "core/hash.h"

#include <cstdint>
#include <cstdio>
#include <fstream>

namespace waymark {

std::string fnv1a_hex(const std::vector<std::filesystem::path>& files) {
  std::uint64_t h = 1469598103934665603ull;
  for (const auto& p : files) {
    std::ifstream in(p, std::ios::binary);
    char buf[65536];
    while (in) {
      in.read(buf, sizeof buf);
      for (std::streamsize i = 0; i < in.gcount(); ++i) {
        h ^= static_cast<std::uint8_t>(buf[i]);
        h *= 1099511628211ull;
      }
    }
  }
  char out[17];
  std::snprintf(out, sizeof out, "%016llx", static_cast<unsigned long long>(h));
  return out;
}

}  // namespace waymark
