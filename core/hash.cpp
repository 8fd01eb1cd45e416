#include "core/hash.h"

#include <cstdint>
#include <cstdio>
#include <fstream>

namespace waymark {

namespace {
constexpr std::uint64_t kOffset = 1469598103934665603ull, kPrime = 1099511628211ull;

void mix(std::uint64_t& h, std::uint8_t byte) {
  h ^= byte;
  h *= kPrime;
}

std::string hex(std::uint64_t h) {
  char out[17];
  std::snprintf(out, sizeof out, "%016llx", static_cast<unsigned long long>(h));
  return out;
}
}  // namespace

std::string fnv1a_hex(const std::vector<std::filesystem::path>& files) {
  std::uint64_t h = kOffset;
  for (const auto& p : files) {
    std::ifstream in(p, std::ios::binary);
    char buf[65536];
    while (in) {
      in.read(buf, sizeof buf);
      for (std::streamsize i = 0; i < in.gcount(); ++i) mix(h, static_cast<std::uint8_t>(buf[i]));
    }
  }
  return hex(h);
}

std::string fnv1a_hex_of_text(const std::string& text) {
  std::uint64_t h = kOffset;
  for (char c : text) mix(h, static_cast<std::uint8_t>(c));
  return hex(h);
}

}  // namespace waymark
