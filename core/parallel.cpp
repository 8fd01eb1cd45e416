#include "core/parallel.h"

#include <algorithm>
#include <cstdint>
#include <condition_variable>
#include <cstdlib>
#include <exception>
#include <memory>
#include <mutex>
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

namespace {

// Set on the pool's workers and on a caller while its job runs: a parallel call from inside
// a chunk runs its chunks inline (same chunks, so the same results) instead of waiting on
// workers that are busy with the outer job.
thread_local bool t_in_job = false;

// One job at a time on a set of persistent workers (the engine makes hundreds of short
// parallel calls per motion; a thread each time cost ~60 µs per call). The caller takes
// chunks too; chunk i always gets the same [begin, end) and index i, whoever runs it.
class Pool {
 public:
  static Pool& instance() {
    static Pool* pool = new Pool;  // never destroyed: workers may outlive static destructors
    return *pool;
  }

  // False when another thread's job holds the pool (the caller then runs inline).
  bool run(std::size_t n, int chunks, const std::function<void(std::size_t, std::size_t, int)>& body) {
    std::unique_lock<std::mutex> job_lock(job_mutex_, std::try_to_lock);
    if (!job_lock.owns_lock()) return false;
    grow(chunks - 1);
    std::vector<std::exception_ptr> errors(static_cast<std::size_t>(chunks));
    std::uint64_t generation;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      job_ = Job{&body, n, chunks, &errors};
      next_ = 0;
      done_ = 0;
      generation = ++generation_;
    }
    wake_.notify_all();
    work(generation);
    std::unique_lock<std::mutex> lock(mutex_);
    finished_.wait(lock, [&] { return done_ == chunks; });
    job_ = Job{};
    lock.unlock();
    for (auto& e : errors)
      if (e) std::rethrow_exception(e);
    return true;
  }

 private:
  struct Job {
    const std::function<void(std::size_t, std::size_t, int)>* body = nullptr;
    std::size_t n = 0;
    int chunks = 0;
    std::vector<std::exception_ptr>* errors = nullptr;
  };

  void grow(int workers) {
    while (static_cast<int>(workers_.size()) < workers)
      workers_.emplace_back([this, seen = generation_] { loop(seen); });
  }

  // Takes chunks of job `generation` until none is left. Chunks are claimed under the lock,
  // so a worker that wakes late can never take a chunk of a later job.
  void work(std::uint64_t generation) {
    const bool outer = t_in_job;
    t_in_job = true;
    std::unique_lock<std::mutex> lock(mutex_);
    while (generation_ == generation && next_ < job_.chunks) {
      const int c = next_++;
      const Job job = job_;
      lock.unlock();
      const auto total = static_cast<std::size_t>(job.chunks);
      try {
        (*job.body)(job.n * static_cast<std::size_t>(c) / total, job.n * static_cast<std::size_t>(c + 1) / total, c);
      } catch (...) {
        (*job.errors)[static_cast<std::size_t>(c)] = std::current_exception();
      }
      lock.lock();
      if (++done_ == job.chunks) finished_.notify_all();
    }
    t_in_job = outer;
  }

  void loop(std::uint64_t seen) {
    for (;;) {
      {
        std::unique_lock<std::mutex> lock(mutex_);
        wake_.wait(lock, [&] { return generation_ != seen; });
        seen = generation_;
      }
      work(seen);
    }
  }

  std::mutex job_mutex_;  // one job at a time
  std::mutex mutex_;
  std::condition_variable wake_, finished_;
  std::vector<std::thread> workers_;
  Job job_;
  int next_ = 0, done_ = 0;
  std::uint64_t generation_ = 0;
};

}  // namespace

void parallel_chunks(std::size_t n, int threads, const std::function<void(std::size_t, std::size_t, int)>& body) {
  if (threads <= 0) threads = default_thread_count();
  threads = static_cast<int>(std::min<std::size_t>(static_cast<std::size_t>(threads), std::max<std::size_t>(n, 1)));
  if (threads <= 1) {
    body(0, n, 0);
    return;
  }
  if (!t_in_job && Pool::instance().run(n, threads, body)) return;
  // Inside another job's chunk (or while another thread's job holds the pool): the same
  // chunks, one after another on this thread.
  for (int t = 0; t < threads; ++t) {
    const auto total = static_cast<std::size_t>(threads);
    body(n * static_cast<std::size_t>(t) / total, n * static_cast<std::size_t>(t + 1) / total, t);
  }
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
