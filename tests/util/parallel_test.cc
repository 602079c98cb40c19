// ParallelFor on its worker pool (util/parallel.h): every index runs exactly once, results per index do not
// depend on the thread count, the chunks are the documented contiguous ranges, exceptions reach the caller after
// the other chunks finished, nested calls run inline, and callers on several threads at once are all served.
#include "hdrslam/util/parallel.h"

#include <gtest/gtest.h>

#include "hdrslam/util/error.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <mutex>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

namespace hdrslam {
namespace {

// A per-index result that depends only on the index.
std::uint64_t Mix(std::size_t i) {
  std::uint64_t x = i * 0x9e3779b97f4a7c15ull;
  x ^= x >> 31;
  return x * 0xbf58476d1ce4e5b9ull;
}

TEST(ParallelFor, CoversEveryIndexExactlyOnce) {
  for (int threads : {0, 1, 2, 3, 7, 64}) {
    for (std::size_t begin : {0u, 5u}) {
      const std::size_t end = begin + 1001;
      std::vector<std::atomic<int>> hits(end);
      ParallelFor(begin, end, [&](std::size_t i) { hits[i].fetch_add(1); }, threads);
      for (std::size_t i = 0; i < end; ++i)
        ASSERT_EQ(hits[i].load(), i >= begin ? 1 : 0) << "index " << i << " threads " << threads;
    }
  }
  int calls = 0;
  ParallelFor(3, 3, [&](std::size_t) { ++calls; });
  ParallelFor(4, 2, [&](std::size_t) { ++calls; });
  EXPECT_EQ(calls, 0);
}

TEST(ParallelFor, RethrowsABodysExceptionAfterAllWorkersFinished) {
  for (int threads : {1, 4}) {
    std::atomic<int> done{0};
    try {
      ParallelFor(0, 400, [&](std::size_t i) {
        if (i == 250) throw std::runtime_error("index 250 failed");
        done.fetch_add(1);
      }, threads);
      ADD_FAILURE() << "expected the body's exception";
    } catch (const std::runtime_error& e) {
      EXPECT_STREQ(e.what(), "index 250 failed");
    }
    if (threads == 4) {
      // The other three chunks (0-99, 100-199, 300-399) ran to the end, and 200-249 before the throw.
      EXPECT_EQ(done.load(), 350);
    } else {
      EXPECT_EQ(done.load(), 250);
    }
  }
}

TEST(ParallelFor, ResolveThreadCountIsAtLeastOneForZeroAndNegativeCounts) {
  EXPECT_GE(ResolveThreadCount(0), 1);
  EXPECT_GE(ResolveThreadCount(-2), 1);
}

TEST(ParallelPool, ResultsPerIndexAreTheSameForAnyThreadCount) {
  const std::size_t n = 10007;
  std::vector<std::uint64_t> reference(n);
  ParallelFor(0, n, [&](std::size_t i) { reference[i] = Mix(i); }, 1);
  for (int threads : {0, 2, 3, 16}) {
    for (int repeat = 0; repeat < 50; ++repeat) {  // many calls in a row: the pool is reused
      std::vector<std::uint64_t> out(n, 0);
      ParallelFor(0, n, [&](std::size_t i) { out[i] = Mix(i); }, threads);
      ASSERT_EQ(out, reference) << "threads " << threads << " repeat " << repeat;
    }
  }
}

TEST(ParallelPool, ChunksAreTheDocumentedContiguousRanges) {
  // 3 chunks of 100: [0, 33), [33, 66), [66, 100). A throw at the second index of each ends each chunk there, so
  // exactly the first index of every chunk runs to completion, whichever thread runs which chunk.
  for (int repeat = 0; repeat < 20; ++repeat) {
    std::vector<std::atomic<int>> ran(100);
    try {
      ParallelFor(0, 100, [&](std::size_t i) {
        if (i == 1 || i == 34 || i == 67) throw std::runtime_error(std::to_string(i));
        ran[i].fetch_add(1);
      }, 3);
      ADD_FAILURE() << "expected an exception";
    } catch (const std::runtime_error& e) {
      EXPECT_STREQ(e.what(), "1");
    }
    for (std::size_t i = 0; i < 100; ++i)
      ASSERT_EQ(ran[i].load(), i == 0 || i == 33 || i == 66 ? 1 : 0) << "index " << i;
  }
}

TEST(ParallelPool, TheLowestThrowingChunksExceptionReachesTheCaller) {
  for (int repeat = 0; repeat < 20; ++repeat) {
    std::atomic<int> done{0};
    try {
      ParallelFor(0, 100, [&](std::size_t i) {
        if (i == 10) throw std::runtime_error("chunk 0");
        if (i == 60) throw std::runtime_error("chunk 1");
        done.fetch_add(1);
      }, 2);
      ADD_FAILURE() << "expected an exception";
    } catch (const std::runtime_error& e) {
      EXPECT_STREQ(e.what(), "chunk 0");
    }
    EXPECT_EQ(done.load(), 10 + 10);  // 0-9 and 50-59
    // The pool still works after an exception.
    std::atomic<int> calls{0};
    ParallelFor(0, 64, [&](std::size_t) { calls.fetch_add(1); }, 2);
    EXPECT_EQ(calls.load(), 64);
  }
}

TEST(ParallelPool, NestedCallsRunInlineAndComplete) {
  EXPECT_FALSE(InParallelFor());
  const std::size_t outer = 8, inner = 50;
  std::vector<std::uint64_t> out(outer * inner, 0);
  std::atomic<int> inline_everywhere{1};
  ParallelFor(0, outer, [&](std::size_t i) {
    if (!InParallelFor()) inline_everywhere = 0;
    const std::thread::id self = std::this_thread::get_id();
    ParallelFor(0, inner, [&](std::size_t j) {
      if (std::this_thread::get_id() != self) inline_everywhere = 0;  // nested: on the outer chunk's thread
      out[i * inner + j] = Mix(i * inner + j);
      // A third level, still inline.
      ParallelFor(0, 2, [&](std::size_t) {}, 0);
    }, 0);
  }, 0);
  EXPECT_EQ(inline_everywhere.load(), 1);
  EXPECT_FALSE(InParallelFor());
  for (std::size_t k = 0; k < out.size(); ++k) ASSERT_EQ(out[k], Mix(k)) << k;
}

TEST(ParallelPool, NestedExceptionPropagatesThroughBothLevels) {
  try {
    ParallelFor(0, 4, [&](std::size_t i) {
      ParallelFor(0, 10, [&](std::size_t j) {
        if (i == 3 && j == 7) throw std::runtime_error("inner");
      }, 2);
    }, 2);
    ADD_FAILURE() << "expected an exception";
  } catch (const std::runtime_error& e) {
    EXPECT_STREQ(e.what(), "inner");
  }
  EXPECT_FALSE(InParallelFor());
}

TEST(ParallelPool, CallersOnSeveralThreadsAtOnceAreAllServed) {
  // While one thread holds the pool, the others run on threads of their own; every result must be complete.
  const int callers = 4;
  const std::size_t n = 5000;
  std::vector<std::vector<std::uint64_t>> out(callers, std::vector<std::uint64_t>(n, 0));
  std::vector<std::thread> threads;
  for (int c = 0; c < callers; ++c)
    threads.emplace_back([&, c] {
      for (int repeat = 0; repeat < 30; ++repeat)
        ParallelFor(0, n, [&](std::size_t i) { out[c][i] = Mix(i) + static_cast<std::uint64_t>(repeat); }, 2);
    });
  for (auto& thread : threads) thread.join();
  for (int c = 0; c < callers; ++c)
    for (std::size_t i = 0; i < n; ++i) ASSERT_EQ(out[c][i], Mix(i) + 29u) << c << " " << i;
}

TEST(ParallelPool, TheDefaultThreadCountStandsForZero) {
  SetDefaultThreadCount(3);
  EXPECT_EQ(DefaultThreadCount(), 3);
  EXPECT_EQ(ResolveThreadCount(0), 3);
  EXPECT_EQ(ResolveThreadCount(2), 2);  // an explicit count wins
  // "0 = all cores" now runs three chunks: count the distinct first indices of the chunks through exceptions.
  std::atomic<int> chunks{0};
  std::vector<int> seen(9, 0);
  ParallelFor(0, 9, [&](std::size_t i) { seen[i] = 1; });
  for (int s : seen) EXPECT_EQ(s, 1);
  try {
    ParallelFor(0, 9, [&](std::size_t i) {
      if (i % 3 == 0) ++chunks;
      throw std::runtime_error(std::to_string(i));
    });
  } catch (const std::runtime_error& e) {
    EXPECT_STREQ(e.what(), "0");
  }
  EXPECT_EQ(chunks.load(), 3);  // chunks [0, 3), [3, 6), [6, 9): each ran its first index only
  EXPECT_THROW(SetDefaultThreadCount(-1), Error);
  SetDefaultThreadCount(0);  // back to HDRSLAM_THREADS or the hardware
  EXPECT_GE(DefaultThreadCount(), 1);
}

TEST(ParallelPool, ThreadCountsAreCappedAtFourTimesTheHardwareConcurrency) {
  const int hardware = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  EXPECT_EQ(MaxThreadCount(), 4 * hardware);
  // --threads 4096 (SetDefaultThreadCount) and an explicit count alike.
  EXPECT_EQ(SetDefaultThreadCount(4096), 4 * hardware);
  EXPECT_EQ(DefaultThreadCount(), 4 * hardware);
  EXPECT_EQ(ResolveThreadCount(0), 4 * hardware);
  EXPECT_EQ(SetDefaultThreadCount(4 * hardware), 4 * hardware);  // the cap itself is allowed
  EXPECT_EQ(SetDefaultThreadCount(2), 2);
  EXPECT_EQ(ResolveThreadCount(100000), 4 * hardware);
  EXPECT_EQ(ResolveThreadCount(3), std::min(3, 4 * hardware));
  // What runs at once: never more than the hardware.
  EXPECT_EQ(ConcurrentThreadCount(4096), hardware);
  EXPECT_EQ(ConcurrentThreadCount(1), 1);
  EXPECT_EQ(SetDefaultThreadCount(0), 0);
  EXPECT_LE(DefaultThreadCount(), 4 * hardware);
}

TEST(ParallelPool, MoreChunksThanCoresQueueOnThePoolInsteadOfStartingThreads) {
  // Oversubscription (the cause of --threads 16 running 35x slower than 2 on two cores): a loop of 4 x the
  // hardware concurrency chunks used to start a thread per extra chunk, on every call, all running at once. The
  // chunks now queue on the pool: at most the hardware concurrency run at once, on the same threads call after
  // call. Each index sleeps, so that chunks on threads of their own would overlap.
  const int hardware = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  const std::size_t chunks = static_cast<std::size_t>(MaxThreadCount());
  std::atomic<int> running{0}, most{0};
  std::mutex mutex;
  std::vector<std::thread::id> threads;
  for (int repeat = 0; repeat < 5; ++repeat) {
    ParallelFor(0, chunks, [&](std::size_t) {
      const int now = running.fetch_add(1) + 1;
      for (int seen = most.load(); now > seen && !most.compare_exchange_weak(seen, now);) {
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
      running.fetch_sub(1);
      const std::lock_guard<std::mutex> lock(mutex);
      if (std::find(threads.begin(), threads.end(), std::this_thread::get_id()) == threads.end())
        threads.push_back(std::this_thread::get_id());
    }, static_cast<int>(chunks));
  }
  EXPECT_LE(most.load(), hardware) << "chunks ran at once, on " << hardware << " hardware threads";
  EXPECT_LE(static_cast<int>(threads.size()), hardware) << "distinct threads ran the chunks of 5 loops";
}

TEST(ParallelPool, ParallelTasksRunsEveryTaskOnAThreadOfItsOwn) {
  // Three long tasks on any machine run at once (the CRF's channels): each waits until all three have started.
  std::atomic<int> started{0};
  std::vector<std::thread::id> ids(3);
  ParallelTasks(3, [&](std::size_t t) {
    started.fetch_add(1);
    for (int wait = 0; started.load() < 3 && wait < 5000; ++wait)
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    ids[t] = std::this_thread::get_id();
  });
  EXPECT_EQ(started.load(), 3);
  EXPECT_NE(ids[0], ids[1]);
  EXPECT_NE(ids[1], ids[2]);
  EXPECT_NE(ids[0], ids[2]);
  EXPECT_THROW(ParallelTasks(2, [](std::size_t t) {
    if (t == 1) throw std::runtime_error("task 1");
  }), std::runtime_error);
}

}  // namespace
}  // namespace hdrslam
