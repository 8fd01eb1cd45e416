#include "core/atomic_file.h"

#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <system_error>

#include "core/error.h"

namespace waymark {
namespace fs = std::filesystem;

void ensure_output_dir(const fs::path& dir) {
  std::error_code ec;
  if (fs::exists(dir, ec)) {
    if (!fs::is_directory(dir, ec))
      throw Error(dir.string() + ": output path exists and is not a directory", ErrorKind::Output);
  } else {
    fs::create_directories(dir, ec);
    if (ec) throw Error(dir.string() + ": cannot create output directory (" + ec.message() + ")", ErrorKind::Output);
  }
  if (::access(dir.c_str(), W_OK | X_OK) != 0)
    throw Error(dir.string() + ": output directory is not writable", ErrorKind::Output);
}

AtomicOutputSet::~AtomicOutputSet() {
  if (committed_) return;
  for (const Entry& e : entries_) {
    std::error_code ec;
    fs::remove(e.temp, ec);
  }
}

void AtomicOutputSet::add(const fs::path& target, const std::string& contents) {
  fs::path temp = target;
  temp.replace_filename("." + target.filename().string() + ".tmp" + std::to_string(::getpid()));
  {
    std::ofstream out(temp, std::ios::binary | std::ios::trunc);
    if (!out) throw Error(target.string() + ": cannot open for writing", ErrorKind::Output);
    out.write(contents.data(), static_cast<std::streamsize>(contents.size()));
    out.flush();
    if (!out) {
      out.close();
      std::error_code ec;
      fs::remove(temp, ec);
      throw Error(target.string() + ": write failed (disk full?)", ErrorKind::Output);
    }
  }
  entries_.push_back({target, temp});
}

void AtomicOutputSet::commit() {
  for (const Entry& e : entries_) {
    std::error_code ec;
    fs::rename(e.temp, e.target, ec);
    if (ec) throw Error(e.target.string() + ": cannot rename into place (" + ec.message() + ")", ErrorKind::Output);
  }
  committed_ = true;
}

void write_file_atomically(const fs::path& target, const std::string& contents) {
  AtomicOutputSet set;
  set.add(target, contents);
  set.commit();
}

}  // namespace waymark
