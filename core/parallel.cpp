#include "core/parallel.h"

#include <algorithm>
#include <cstdlib>
#include <exception>
#include <thread>
#include <vector>

namespace waymark {

int default_thread_count() {
  if (const char* env = std::getenv("WAYMARK_THREADS")) {
    int n = std::atoi(env);
    if (n > 0) return n;
  }
  unsigned hw = std::thread::hardware_concurrency();
  return hw == 0 ? 1 : static_cast<int>(hw);
}

void parallel_chunks(std::size_t n, int threads, const std::function<void(std::size_t, std::size_t, int)>& body) {
  if (threads <= 0) threads = default_thread_count();
  threads = static_cast<int>(std::min<std::size_t>(static_cast<std::size_t>(threads), std::max<std::size_t>(n, 1)));
  if (threads <= 1) {
    body(0, n, 0);
    return;
  }
  std::vector<std::thread> pool;
  std::vector<std::exception_ptr> errors(static_cast<std::size_t>(threads));
  for (int t = 0; t < threads; ++t) {
    std::size_t begin = n * static_cast<std::size_t>(t) / static_cast<std::size_t>(threads);
    std::size_t end = n * static_cast<std::size_t>(t + 1) / static_cast<std::size_t>(threads);
    pool.emplace_back([&, begin, end, t] {
      try {
        body(begin, end, t);
      } catch (...) {
        errors[static_cast<std::size_t>(t)] = std::current_exception();
      }
    });
  }
  for (auto& th : pool) th.join();
  for (auto& e : errors)
    if (e) std::rethrow_exception(e);
}

void parallel_interleaved(std::size_t n, int threads, const std::function<void(std::size_t, int)>& body) {
  if (threads <= 0) threads = default_thread_count();
  threads = static_cast<int>(std::min<std::size_t>(static_cast<std::size_t>(threads), std::max<std::size_t>(n, 1)));
  parallel_chunks(static_cast<std::size_t>(threads), threads, [&](std::size_t b, std::size_t e, int) {
    for (std::size_t t = b; t < e; ++t)
      for (std::size_t i = t; i < n; i += static_cast<std::size_t>(threads)) body(i, static_cast<int>(t));
  });
}

}  // namespace waymark
