#pragma once
// Deterministic static parallelism: [0, n) is cut into `threads` contiguous chunks, one per
// thread. Callers arrange that each chunk writes disjoint data, so results are identical
// for any thread count.
#include <cstddef>
#include <functional>

namespace waymark {

// Thread count used when a caller passes 0: WAYMARK_THREADS if set, else the hardware's.
int default_thread_count();

// Calls body(begin, end, chunk_index) for each chunk; runs inline when threads <= 1.
void parallel_chunks(std::size_t n, int threads, const std::function<void(std::size_t, std::size_t, int)>& body);

// Calls body(i, thread) for every i in [0, n); thread t takes i = t, t + threads, ... so
// uneven work spreads evenly. Each i must write only its own outputs.
void parallel_interleaved(std::size_t n, int threads, const std::function<void(std::size_t, int)>& body);

}  // namespace waymark
