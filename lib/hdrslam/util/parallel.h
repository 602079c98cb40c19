// A minimal parallel-for over an index range, sized to the machine: the frame loops and calibrations
// parallelise over rows or channels with it. Work is split into contiguous chunks, so results that are
// written per index are deterministic whatever the thread count.
//
// The chunks run on a process-wide pool of worker threads started on first use (a frame of the SLAM pipeline
// makes some fifty parallel calls, and starting threads for each cost more than some of the loops). The calling
// thread runs chunks too. A ParallelFor inside a chunk runs inline on that thread (the pool's workers are
// already busy with the outer loop, and waiting for them from inside it could deadlock); a ParallelFor from a
// second thread while the pool serves another caller starts threads of its own (at most the hardware
// concurrency), as before the pool.
#pragma once

#include <algorithm>
#include <cstddef>
#include <functional>
#include <thread>

namespace hdrslam {

// The largest thread count a process uses: 4 x the hardware concurrency (at least 4). A larger --threads,
// HDRSLAM_THREADS, SetDefaultThreadCount or num_threads is capped to it: no more than the hardware
// concurrency can run at once anyway (see ParallelFor), and an absurd count only sizes the work split.
int MaxThreadCount();

// The thread count that "0 = all cores" stands for: the value of SetDefaultThreadCount if > 0 (the tools'
// --threads), else the environment variable HDRSLAM_THREADS if it holds a positive integer, else the hardware
// concurrency (at least 1), capped at MaxThreadCount(). Results never depend on it (see ParallelFor); only the
// speed does.
int DefaultThreadCount();
// Sets the default for this process (0 = back to HDRSLAM_THREADS or the hardware) and returns the count now in
// effect for a positive `threads`: min(threads, MaxThreadCount()) (the caller warns where it is smaller; the
// tools name their flag). Throws hdrslam::Error for a negative count. Call it before parallel work starts (e.g.
// right after parsing the command line).
int SetDefaultThreadCount(int threads);

// Number of worker threads to use: min(`requested`, MaxThreadCount()) if > 0, else DefaultThreadCount().
inline int ResolveThreadCount(int requested) {
  if (requested > 0) return std::min(requested, MaxThreadCount());
  return DefaultThreadCount();
}

// The threads that run a loop of ResolveThreadCount(num_threads) chunks at once: at most the hardware
// concurrency. Loops that split their work into several pieces per thread (row bands, surfel chunks) size the
// split with this, so that a count above the core count does not cut the work into slivers.
int ConcurrentThreadCount(int num_threads);

// Calls body(i) for i in [begin, end) in min(ResolveThreadCount(num_threads), end - begin) contiguous chunks
// (0 = all cores; 1 = inline on the calling thread), chunk t covering [begin + count t / chunks, begin + count
// (t + 1) / chunks). The chunks run on the process's worker pool and the calling thread: at most
// hardware-concurrency chunks run at once, and more chunks than that queue (no thread is started per call). A
// body's exception ends its own chunk only; once all chunks finished, the exception of the lowest chunk that
// threw is rethrown on the calling thread.
void ParallelFor(std::size_t begin, std::size_t end, const std::function<void(std::size_t)>& body,
                 int num_threads = 0);

// Calls task(t) for t in [0, tasks), each on a thread of its own started for this call (the caller runs task 0),
// whatever the core count: for a few long, equal tasks (the three channels of a CRF fit), which finish sooner
// interleaved than in rounds of ParallelFor's queue. Not for short loops: starting threads costs ~50 us each.
// Exceptions as in ParallelFor (the lowest task's is rethrown once all have finished).
void ParallelTasks(std::size_t tasks, const std::function<void(std::size_t)>& task);

// Whether the calling thread is running a chunk of a ParallelFor (for tests and assertions).
bool InParallelFor();

}  // namespace hdrslam
