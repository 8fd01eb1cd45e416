#pragma once
// Running a third-party parser on an untrusted file without trusting it: `work` runs in a
// child process (fork), its result comes back through a pipe, and a crash, a hang past
// `timeout_ms`, or a result over `max_bytes` becomes a waymark::Error naming `what` — the
// caller's process is never taken down by the parser. A waymark::Error thrown by `work`
// comes back as the same message. Used for the files that reach assimp (glTF, GLB, FBX
// meshes and skeletons), whose parsers the project does not control.
#include <cstdint>
#include <functional>
#include <string>

namespace waymark {

// The largest file handed to such a parser (larger ones are refused before it runs).
constexpr std::uintmax_t kMaxContainedFileBytes = std::uintmax_t{512} << 20;

std::string run_contained(const std::function<std::string()>& work, const std::string& what, int timeout_ms = 60000,
                          std::size_t max_bytes = std::size_t{1} << 31);

}  // namespace waymark
