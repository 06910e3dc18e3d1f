// The project's one parallel loop: every multi-threaded pass (bake workers, CPCA, the
// reference, the truncation probe, CPU shading) runs its tasks through parallel_for.
#pragma once

#include <algorithm>
#include <atomic>
#include <cstddef>
#include <exception>
#include <mutex>
#include <system_error>
#include <thread>
#include <vector>

namespace prt {

// The worker count for a request: `requested` when positive, else the hardware's thread count
// (at least 1).
inline unsigned resolve_threads(unsigned requested) {
  if (requested > 0) return requested;
  const unsigned hw = std::thread::hardware_concurrency();
  return hw > 0 ? hw : 1;
}

// The workers parallel_for(count, fn, threads) uses: min(resolve_threads(threads), count), at
// least 1. Worker indices passed to fn are below this, so per-worker state can be sized by it.
inline unsigned parallel_workers(std::size_t count, unsigned threads = 0) {
  return static_cast<unsigned>(
      std::max<std::size_t>(1, std::min<std::size_t>(resolve_threads(threads), count)));
}

// Runs fn(task, worker) for every task in [0, count), on parallel_workers(count, threads)
// threads (the calling thread is worker 0). Tasks are handed out in increasing order from a
// shared counter, so tasks of uneven cost balance; which worker runs a task is unspecified, so
// a result must not depend on it (per-worker scratch only). With one worker the tasks run in
// order on the caller. The first exception stops the hand-out (tasks already started finish)
// and is rethrown here. A thread that cannot be started leaves its tasks to the others.
template <class Fn>
void parallel_for(std::size_t count, Fn&& fn, unsigned threads = 0) {
  const unsigned workers = parallel_workers(count, threads);
  if (workers <= 1) {
    for (std::size_t i = 0; i < count; ++i) fn(i, 0u);
    return;
  }
  std::atomic<std::size_t> next{0};
  std::exception_ptr failure;
  std::mutex failure_mutex;
  auto work = [&](unsigned worker) {
    try {
      for (std::size_t i = next.fetch_add(1); i < count; i = next.fetch_add(1)) fn(i, worker);
    } catch (...) {
      std::lock_guard<std::mutex> lock(failure_mutex);
      if (!failure) failure = std::current_exception();
      next.store(count);
    }
  };
  std::vector<std::thread> pool;
  pool.reserve(workers - 1);
  for (unsigned w = 1; w < workers; ++w) {
    try {
      pool.emplace_back(work, w);
    } catch (const std::system_error&) {
      break;
    }
  }
  work(0);
  for (std::thread& t : pool) t.join();
  if (failure) std::rethrow_exception(failure);
}

}  // namespace prt
