// core/parallel: every index runs exactly once with its fixed chunk, whatever the nesting,
// errors reach the caller, and calls from several threads at once all complete.
#include "core/parallel.h"

#include <gtest/gtest.h>

#include <atomic>
#include <stdexcept>
#include <thread>
#include <vector>

namespace waymark {
namespace {

TEST(Parallel, EveryIndexOnceWithItsChunk) {
  for (int threads : {1, 2, 3, 8}) {
    const std::size_t n = 1000;
    std::vector<int> seen(n, 0), chunk_of(n, -1);
    parallel_chunks(n, threads, [&](std::size_t b, std::size_t e, int c) {
      for (std::size_t i = b; i < e; ++i) {
        ++seen[i];
        chunk_of[i] = c;
      }
    });
    for (std::size_t i = 0; i < n; ++i) {
      ASSERT_EQ(seen[i], 1) << "index " << i << ", threads " << threads;
      // Chunk c covers [n·c/T, n·(c+1)/T): the same split whoever runs it.
      int expected = 0;
      while (n * static_cast<std::size_t>(expected + 1) / static_cast<std::size_t>(threads) <= i) ++expected;
      ASSERT_EQ(chunk_of[i], expected) << "index " << i << ", threads " << threads;
    }
  }
}

TEST(Parallel, InterleavedThreadIndexIsFixed) {
  std::vector<int> owner(101, -1);
  parallel_interleaved(owner.size(), 3, [&](std::size_t i, int t) { owner[i] = t; });
  for (std::size_t i = 0; i < owner.size(); ++i) EXPECT_EQ(owner[i], static_cast<int>(i % 3)) << i;
}

TEST(Parallel, NestedCallsComplete) {
  std::vector<std::atomic<int>> hits(64 * 64);
  parallel_interleaved(64, 4, [&](std::size_t i, int) {
    parallel_interleaved(64, 4, [&](std::size_t j, int) { ++hits[i * 64 + j]; });
  });
  for (const auto& h : hits) ASSERT_EQ(h.load(), 1);
}

TEST(Parallel, ErrorsReachTheCaller) {
  EXPECT_THROW(parallel_interleaved(10, 2,
                                    [](std::size_t i, int) {
                                      if (i == 7) throw std::runtime_error("chunk failed");
                                    }),
               std::runtime_error);
  // The pool still works after a failed job.
  std::atomic<int> sum{0};
  parallel_interleaved(10, 2, [&](std::size_t i, int) { sum += static_cast<int>(i); });
  EXPECT_EQ(sum.load(), 45);
}

TEST(Parallel, ConcurrentCallersAllComplete) {
  std::vector<std::thread> callers;
  std::vector<long> sums(6, 0);
  for (std::size_t c = 0; c < sums.size(); ++c)
    callers.emplace_back([&, c] {
      for (int round = 0; round < 200; ++round) {
        std::vector<long> part(2, 0);
        parallel_chunks(100, 2, [&](std::size_t b, std::size_t e, int t) {
          for (std::size_t i = b; i < e; ++i) part[static_cast<std::size_t>(t)] += static_cast<long>(i);
        });
        sums[c] += part[0] + part[1];
      }
    });
  for (auto& t : callers) t.join();
  for (long s : sums) EXPECT_EQ(s, 200L * 4950);
}

}  // namespace
}  // namespace waymark
