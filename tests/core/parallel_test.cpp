// The one parallel loop (host/core/parallel.h): every task once, worker indices in range, the
// caller's thread as worker 0, in-order tasks on one worker, and the first exception rethrown.
#include "host/core/parallel.h"

#include <gtest/gtest.h>

#include <atomic>
#include <stdexcept>
#include <thread>
#include <vector>

namespace {

TEST(ParallelFor, RunsEveryTaskExactlyOnceWithWorkerIndicesInRange) {
  constexpr std::size_t kTasks = 20000;
  for (unsigned threads : {0u, 1u, 3u, 8u}) {
    std::vector<std::atomic<int>> runs(kTasks);
    const unsigned workers = prt::parallel_workers(kTasks, threads);
    std::atomic<bool> in_range{true};
    prt::parallel_for(
        kTasks,
        [&](std::size_t i, unsigned w) {
          runs[i].fetch_add(1);
          if (w >= workers) in_range = false;
        },
        threads);
    for (std::size_t i = 0; i < kTasks; ++i) ASSERT_EQ(runs[i].load(), 1) << i << " " << threads;
    EXPECT_TRUE(in_range.load()) << threads;
  }
}

TEST(ParallelFor, WorkerCountIsBoundedByTasksAndRequest) {
  EXPECT_EQ(prt::parallel_workers(0, 4), 1u);
  EXPECT_EQ(prt::parallel_workers(2, 8), 2u);
  EXPECT_EQ(prt::parallel_workers(100, 3), 3u);
  EXPECT_GE(prt::parallel_workers(100, 0), 1u);
  EXPECT_EQ(prt::resolve_threads(5), 5u);
  EXPECT_GE(prt::resolve_threads(0), 1u);
}

TEST(ParallelFor, OneWorkerRunsTheTasksInOrderOnTheCaller) {
  std::vector<std::size_t> order;
  const std::thread::id caller = std::this_thread::get_id();
  bool on_caller = true;
  prt::parallel_for(
      50,
      [&](std::size_t i, unsigned w) {
        order.push_back(i);
        on_caller = on_caller && std::this_thread::get_id() == caller && w == 0;
      },
      1);
  ASSERT_EQ(order.size(), 50u);
  for (std::size_t i = 0; i < order.size(); ++i) EXPECT_EQ(order[i], i);
  EXPECT_TRUE(on_caller);
  int calls = 0;
  prt::parallel_for(0, [&](std::size_t, unsigned) { ++calls; }, 4);
  EXPECT_EQ(calls, 0);
}

TEST(ParallelFor, TheFirstExceptionStopsTheHandOutAndIsRethrown) {
  constexpr std::size_t kTasks = 1000000;
  std::atomic<std::size_t> ran{0};
  EXPECT_THROW(prt::parallel_for(
                   kTasks,
                   [&](std::size_t i, unsigned) {
                     ran.fetch_add(1);
                     if (i == 10) throw std::runtime_error("task 10");
                   },
                   4),
               std::runtime_error);
  // The hand-out stops: far fewer tasks than the count ran.
  EXPECT_LT(ran.load(), kTasks / 2);
}

}  // namespace
