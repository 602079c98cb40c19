// A minimal parallel-for over an index range, sized to the machine: the frame loops and calibrations
// parallelise over rows or channels with it. Work is split into contiguous chunks, so results that are
// written per index are deterministic whatever the thread count.
#pragma once

#include <algorithm>
#include <cstddef>
#include <exception>
#include <functional>
#include <thread>
#include <vector>

namespace hdrslam {

// Number of worker threads to use: `requested` if > 0, else the hardware concurrency (at least 1).
inline int ResolveThreadCount(int requested) {
  if (requested > 0) return requested;
  return std::max(1u, std::thread::hardware_concurrency());
}

// Calls body(i) for i in [begin, end) on up to `num_threads` threads (0 = all cores). The first exception
// thrown by a body is rethrown on the calling thread after all workers finished.
inline void ParallelFor(std::size_t begin, std::size_t end, const std::function<void(std::size_t)>& body,
                        int num_threads = 0) {
  if (end <= begin) return;
  const std::size_t count = end - begin;
  const std::size_t threads = std::min<std::size_t>(ResolveThreadCount(num_threads), count);
  if (threads <= 1) {
    for (std::size_t i = begin; i < end; ++i) body(i);
    return;
  }
  std::vector<std::exception_ptr> errors(threads);
  std::vector<std::thread> workers;
  workers.reserve(threads);
  for (std::size_t t = 0; t < threads; ++t) {
    workers.emplace_back([&, t] {
      const std::size_t first = begin + count * t / threads;
      const std::size_t last = begin + count * (t + 1) / threads;
      try {
        for (std::size_t i = first; i < last; ++i) body(i);
      } catch (...) {
        errors[t] = std::current_exception();
      }
    });
  }
  for (auto& worker : workers) worker.join();
  for (auto& error : errors)
    if (error) std::rethrow_exception(error);
}

}  // namespace hdrslam
