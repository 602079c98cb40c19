// The worker pool behind ParallelFor: hardware concurrency - 1 threads that sleep on a condition variable
// between loops; the caller claims chunks alongside them. Chunks beyond the pool's threads queue on it, so
// that a loop of more chunks than cores starts no thread per extra chunk on every call (some fifty calls a
// frame), and a thread count above the cores does not cut the loops into slivers (docs/hardening.md).
#include "hdrslam/util/parallel.h"

#include <atomic>
#include <cstdint>
#include <condition_variable>
#include <cstdlib>
#include <exception>
#include <mutex>
#include <vector>

#include "hdrslam/util/error.h"

namespace hdrslam {
namespace {

thread_local bool in_parallel_for = false;

int HardwareThreads() {
  static const int threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  return threads;
}

// Marks the current thread as running chunks, for the nesting rule (restored on exit, also by an exception).
class ChunkScope {
 public:
  ChunkScope() : previous_(in_parallel_for) { in_parallel_for = true; }
  ~ChunkScope() { in_parallel_for = previous_; }
  ChunkScope(const ChunkScope&) = delete;
  ChunkScope& operator=(const ChunkScope&) = delete;

 private:
  bool previous_;
};

// One ParallelFor: chunks are claimed through `next`, so whichever thread is free takes the next one; which
// thread runs a chunk never changes what the chunk computes.
struct Job {
  const std::function<void(std::size_t)>* body = nullptr;
  std::size_t begin = 0, count = 0, chunks = 0;
  std::atomic<std::size_t> next{0};
  std::vector<std::exception_ptr> errors;  // per chunk

  void RunChunk(std::size_t t) {
    const std::size_t first = begin + count * t / chunks, last = begin + count * (t + 1) / chunks;
    try {
      for (std::size_t i = first; i < last; ++i) (*body)(i);
    } catch (...) {
      errors[t] = std::current_exception();
    }
  }
  void RunChunks() {
    const ChunkScope scope;
    for (std::size_t t = next.fetch_add(1); t < chunks; t = next.fetch_add(1)) RunChunk(t);
  }
};

class Pool {
 public:
  explicit Pool(int workers) {
    threads_.reserve(static_cast<std::size_t>(workers));
    for (int w = 0; w < workers; ++w) threads_.emplace_back([this] { Work(); });
  }
  // The pool lives until the process exits (see Instance): its workers are never joined.
  Pool(const Pool&) = delete;
  Pool& operator=(const Pool&) = delete;

  static Pool& Instance() {
    // Never destroyed, so that a ParallelFor from another static object's destructor still finds it; the
    // sleeping workers end with the process.
    static Pool* const pool = new Pool(HardwareThreads() - 1);
    return *pool;
  }

  bool has_workers() const { return !threads_.empty(); }
  std::size_t workers() const { return threads_.size(); }

  // Runs `job` on the workers and the calling thread; false (nothing run) if another thread's job is running.
  bool TryRun(Job* job) {
    std::unique_lock<std::mutex> caller(caller_mutex_, std::try_to_lock);
    if (!caller.owns_lock()) return false;
    {
      const std::lock_guard<std::mutex> lock(mutex_);
      job_ = job;
      ++generation_;
    }
    // Wake only as many workers as there are chunks for them (a worker woken for nothing costs a switch).
    const std::size_t helpers = std::min(job->chunks - 1, threads_.size());
    if (helpers == threads_.size()) {
      work_.notify_all();
    } else {
      for (std::size_t w = 0; w < helpers; ++w) work_.notify_one();
    }
    job->RunChunks();
    // Every chunk has been claimed; wait for the workers still running one, then retire the job so that a
    // worker waking late cannot reach it.
    std::unique_lock<std::mutex> lock(mutex_);
    done_.wait(lock, [&] { return busy_ == 0; });
    job_ = nullptr;
    return true;
  }

 private:
  void Work() {
    std::unique_lock<std::mutex> lock(mutex_);
    std::uint64_t seen = 0;
    for (;;) {
      work_.wait(lock, [&] { return generation_ != seen; });
      seen = generation_;
      Job* job = job_;
      if (job == nullptr) continue;  // woke after the caller finished it alone
      ++busy_;
      lock.unlock();
      job->RunChunks();
      lock.lock();
      if (--busy_ == 0) done_.notify_one();
    }
  }

  std::mutex caller_mutex_;  // one job at a time
  std::mutex mutex_;         // guards job_, generation_, busy_
  std::condition_variable work_, done_;
  Job* job_ = nullptr;
  std::uint64_t generation_ = 0;
  int busy_ = 0;  // workers inside job_
  std::vector<std::thread> threads_;
};

}  // namespace

bool InParallelFor() { return in_parallel_for; }

namespace {
std::atomic<int> default_thread_count{0};  // 0: not set

int EnvironmentOrHardwareThreads() {
  // Read once: the environment does not change under a running process's feet.
  static const int threads = [] {
    const int hardware = HardwareThreads();
    const char* value = std::getenv("HDRSLAM_THREADS");
    if (value == nullptr || *value == '\0') return hardware;
    char* end = nullptr;
    const long parsed = std::strtol(value, &end, 10);
    // An unusable value is not fatal here (a library call has no user to tell): the hardware count is used,
    // and the tools check the variable up front (tool_common.cc) to report it.
    if (*end != '\0' || parsed < 1 || parsed > 4096) return hardware;
    return std::min(static_cast<int>(parsed), MaxThreadCount());
  }();
  return threads;
}

// Runs the chunks of `job` on `threads` threads started for it (the caller is one of them).
void RunOnOwnThreads(Job* job, std::size_t threads) {
  std::vector<std::thread> started;
  started.reserve(threads - 1);
  for (std::size_t t = 1; t < threads; ++t) started.emplace_back([job] { job->RunChunks(); });
  job->RunChunks();
  for (auto& thread : started) thread.join();
}

void RethrowFirst(const Job& job) {
  for (const auto& error : job.errors)
    if (error) std::rethrow_exception(error);
}
}  // namespace

int MaxThreadCount() { return 4 * HardwareThreads(); }

int DefaultThreadCount() {
  const int set = default_thread_count.load(std::memory_order_relaxed);
  return set > 0 ? set : EnvironmentOrHardwareThreads();
}

int SetDefaultThreadCount(int threads) {
  HDRSLAM_CHECK(threads >= 0, "thread count {} must be >= 0 (0 = HDRSLAM_THREADS or all cores)", threads);
  const int capped = std::min(threads, MaxThreadCount());
  default_thread_count.store(capped, std::memory_order_relaxed);
  return capped;
}

int ConcurrentThreadCount(int num_threads) { return std::min(ResolveThreadCount(num_threads), HardwareThreads()); }

void ParallelFor(std::size_t begin, std::size_t end, const std::function<void(std::size_t)>& body, int num_threads) {
  if (end <= begin) return;
  const std::size_t count = end - begin;
  const std::size_t chunks = std::min<std::size_t>(ResolveThreadCount(num_threads), count);
  Job job;
  job.body = &body;
  job.begin = begin;
  job.count = count;
  job.chunks = chunks;
  job.errors.resize(chunks);
  if (chunks <= 1 || in_parallel_for) {
    // Inline, chunk by chunk: the same chunks (and exception) as in parallel.
    const ChunkScope scope;
    for (std::size_t t = 0; t < chunks; ++t) job.RunChunk(t);
  } else {
    Pool& pool = Pool::Instance();
    // A single core, or a pool that serves another thread: threads of this call's own, no more than the
    // hardware runs at once (the chunks queue on them as on the pool).
    if (!pool.has_workers() || !pool.TryRun(&job))
      RunOnOwnThreads(&job, std::min<std::size_t>(chunks, static_cast<std::size_t>(HardwareThreads())));
  }
  RethrowFirst(job);
}

void ParallelTasks(std::size_t tasks, const std::function<void(std::size_t)>& task) {
  if (tasks == 0) return;
  Job job;
  job.body = &task;
  job.begin = 0;
  job.count = tasks;
  job.chunks = tasks;
  job.errors.resize(tasks);
  if (in_parallel_for) {
    const ChunkScope scope;
    for (std::size_t t = 0; t < tasks; ++t) job.RunChunk(t);
  } else {
    RunOnOwnThreads(&job, tasks);
  }
  RethrowFirst(job);
}

}  // namespace hdrslam
