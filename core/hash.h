#pragma once
// FNV-1a 64-bit hashes of file contents, as 16 hex digits: input fingerprints in reports
// and feature files (not cryptographic).
#include <filesystem>
#include <string>
#include <vector>

namespace waymark {

std::string fnv1a_hex(const std::vector<std::filesystem::path>& files);
inline std::string fnv1a_hex(const std::filesystem::path& file) {
  return fnv1a_hex(std::vector<std::filesystem::path>{file});
}

// The same hash of a string's bytes.
std::string fnv1a_hex_of_text(const std::string& text);

}  // namespace waymark
