// A minimal parallel-for over an index range, sized to the machine: the frame loops and calibrations
// parallelise over rows or channels with it. Work is split into contiguous chunks, so results that are
// written per index are deterministic whatever the thread count.
//
// The chunks run on a process-wide pool of worker threads started on first use (a frame of the SLAM pipeline
// makes some fifty parallel calls, and starting threads for each cost more than some of the loops). The calling
// thread runs chunks too. A ParallelFor inside a chunk runs inline on that thread (the pool's workers are
// already busy with the outer loop, and waiting for them from inside it could deadlock); a ParallelFor from a
// second thread while the pool serves another caller starts threads of its own, as before the pool.
#pragma once

#include <algorithm>
#include <cstddef>
#include <functional>
#include <thread>

namespace hdrslam {

// The thread count that "0 = all cores" stands for: the value of SetDefaultThreadCount if > 0 (the tools'
// --threads), else the environment variable HDRSLAM_THREADS if it holds a positive integer, else the hardware
// concurrency (at least 1). Results never depend on it (see ParallelFor); only the speed does.
int DefaultThreadCount();
// Sets the default for this process (0 = back to HDRSLAM_THREADS or the hardware). Throws hdrslam::Error for
// a negative count. Call it before parallel work starts (e.g. right after parsing the command line).
void SetDefaultThreadCount(int threads);

// Number of worker threads to use: `requested` if > 0, else DefaultThreadCount().
inline int ResolveThreadCount(int requested) {
  if (requested > 0) return requested;
  return DefaultThreadCount();
}

// Calls body(i) for i in [begin, end) in min(ResolveThreadCount(num_threads), end - begin) contiguous chunks
// (0 = all cores; 1 = inline on the calling thread), chunk t covering [begin + count t / chunks, begin + count
// (t + 1) / chunks). At most hardware-concurrency chunks run at once; more chunks than that queue. A body's
// exception ends its own chunk only; once all chunks finished, the exception of the lowest chunk that threw is
// rethrown on the calling thread.
void ParallelFor(std::size_t begin, std::size_t end, const std::function<void(std::size_t)>& body,
                 int num_threads = 0);

// Whether the calling thread is running a chunk of a ParallelFor (for tests and assertions).
bool InParallelFor();

}  // namespace hdrslam
