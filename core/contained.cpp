#include "core/contained.h"

#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>

#include "core/error.h"

namespace waymark {

namespace {

bool write_all(int fd, const char* p, std::size_t n) {
  while (n > 0) {
    const ssize_t w = ::write(fd, p, n);
    if (w < 0 && errno == EINTR) continue;
    if (w <= 0) return false;
    p += w;
    n -= static_cast<std::size_t>(w);
  }
  return true;
}

}  // namespace

std::string run_contained(const std::function<std::string()>& work, const std::string& what, int timeout_ms,
                          std::size_t max_bytes) {
  int fds[2];
  if (::pipe(fds) != 0) throw Error(what + ": cannot create a pipe (" + std::strerror(errno) + ")");
  const pid_t pid = ::fork();
  if (pid < 0) {
    ::close(fds[0]);
    ::close(fds[1]);
    throw Error(what + ": cannot fork (" + std::strerror(errno) + ")");
  }
  if (pid == 0) {
    // The child: one status byte ('0' result, 'E' error message), then the bytes.
    ::close(fds[0]);
    std::string out;
    char status = '0';
    try {
      out = work();
    } catch (const Error& e) {
      status = 'E';
      out = e.what();
    } catch (const std::exception& e) {
      status = 'E';
      out = what + ": " + e.what();
    } catch (...) {
      status = 'E';
      out = what + ": the parser failed";
    }
    const bool ok = write_all(fds[1], &status, 1) && write_all(fds[1], out.data(), out.size());
    ::close(fds[1]);
    ::_exit(ok ? 0 : 1);
  }
  ::close(fds[1]);
  std::string got;
  bool too_big = false, timed_out = false;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
  char buf[65536];
  for (;;) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now()).count();
    if (left <= 0) {
      timed_out = true;
      break;
    }
    pollfd p{fds[0], POLLIN, 0};
    const int r = ::poll(&p, 1, static_cast<int>(left));
    if (r < 0 && errno == EINTR) continue;
    if (r == 0) {
      timed_out = true;
      break;
    }
    const ssize_t n = ::read(fds[0], buf, sizeof buf);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;
    got.append(buf, static_cast<std::size_t>(n));
    if (got.size() > max_bytes + 1) {
      too_big = true;
      break;
    }
  }
  ::close(fds[0]);
  if (timed_out || too_big) ::kill(pid, SIGKILL);
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  if (timed_out) throw Error(what + ": the parser did not finish within " + std::to_string(timeout_ms / 1000) + " s (stopped)");
  if (too_big) throw Error(what + ": the parser's result is too large");
  if (WIFSIGNALED(status))
    throw Error(what + ": the parser crashed on this file (signal " + std::to_string(WTERMSIG(status)) + ")");
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0 || got.empty())
    throw Error(what + ": the parser failed on this file (exit status " + std::to_string(WEXITSTATUS(status)) + ")");
  if (got[0] == 'E') throw Error(got.substr(1));
  return got.substr(1);
}

}  // namespace waymark
