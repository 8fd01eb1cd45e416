#pragma once
// Outputs are written to a temporary name beside the target and renamed when complete, so
// a failed run never leaves a half-written file. An AtomicOutputSet commits several files
// together: nothing becomes visible until every file has been written.
#include <filesystem>
#include <string>
#include <vector>

namespace waymark {

// Creates `dir` (and parents) if needed; throws Error(Output) when it cannot be created or
// is not a writable directory.
void ensure_output_dir(const std::filesystem::path& dir);

class AtomicOutputSet {
 public:
  AtomicOutputSet() = default;
  AtomicOutputSet(const AtomicOutputSet&) = delete;
  AtomicOutputSet& operator=(const AtomicOutputSet&) = delete;
  ~AtomicOutputSet();  // removes temporaries of an uncommitted set

  // Writes `contents` to a temporary file for `target`; throws Error(Output) on failure.
  void add(const std::filesystem::path& target, const std::string& contents);
  // Renames every temporary to its target.
  void commit();

 private:
  struct Entry {
    std::filesystem::path target, temp;
  };
  std::vector<Entry> entries_;
  bool committed_ = false;
};

// Convenience for a single file.
void write_file_atomically(const std::filesystem::path& target, const std::string& contents);

}  // namespace waymark
