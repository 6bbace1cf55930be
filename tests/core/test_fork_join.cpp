#include <atomic>
#include <chrono>
#include <stdexcept>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "poseservo/core/error.hpp"
#include "poseservo/core/fork_join.hpp"

namespace poseservo {
namespace {

TEST(ForkJoinPool, RunsEveryIndexExactlyOnce) {
  for (int threads : {1, 2, 3, 4}) {
    ForkJoinPool pool(threads);
    EXPECT_EQ(pool.threads(), threads);
    for (int count : {0, 1, 2, 3, 7, 31, 100}) {
      std::vector<std::atomic<int>> hits(static_cast<std::size_t>(count));
      pool.run(count, [&](int i) { hits[std::size_t(i)].fetch_add(1, std::memory_order_relaxed); });
      for (int i = 0; i < count; ++i)
        EXPECT_EQ(hits[std::size_t(i)].load(), 1) << threads << " threads, " << count;
    }
  }
}

TEST(ForkJoinPool, ManyShortLoopsSeeEachOthersWrites) {
  // Each loop reads only what the previous loop wrote, possibly on another thread, with plain
  // (non-atomic) memory: the hand-off must order it. The result is compared with a serial replay.
  const auto step = [](std::vector<long>& in, std::vector<long>& out, int i) {
    out[std::size_t(i)] = in[std::size_t(i)] + i;
  };
  const auto shift = [](std::vector<long>& in, std::vector<long>& out, int i) {
    in[std::size_t(i)] = out[std::size_t((i + 1) % 31)] % 1000003;
  };
  for (int threads : {2, 3}) {  // 3 on a 2-core machine: a helper may be descheduled mid-loop
    ForkJoinPool pool(threads);
    std::vector<long> in(31, 1), out(31, 0), serial_in(31, 1), serial_out(31, 0);
    for (int round = 0; round < 300; ++round) {
      pool.run(31, [&](int i) { step(in, out, i); });
      pool.run(31, [&](int i) { shift(in, out, i); });
      for (int i = 0; i < 31; ++i) step(serial_in, serial_out, i);
      for (int i = 0; i < 31; ++i) shift(serial_in, serial_out, i);
    }
    EXPECT_EQ(in, serial_in) << threads;
    EXPECT_EQ(out, serial_out) << threads;
  }
}

TEST(ForkJoinPool, RethrowsAndStaysUsable) {
  ForkJoinPool pool(2);
  EXPECT_THROW(pool.run(10,
                        [](int i) {
                          if (i == 9) throw std::runtime_error("knot 9 failed");
                        }),
               std::runtime_error);
  std::atomic<int> sum{0};
  pool.run(10, [&](int i) { sum += i; });
  EXPECT_EQ(sum.load(), 45);
  EXPECT_THROW(ForkJoinPool(0), InvalidArgument);
}

TEST(ForkJoinPool, WakesSleepingHelpersAndShutsDown) {
  ForkJoinPool pool(2);
  std::atomic<int> sum{0};
  pool.run(4, [&](int i) { sum += i; });
  std::this_thread::sleep_for(std::chrono::milliseconds(20));  // helpers stop spinning and sleep
  pool.run(4, [&](int i) { sum += i; });
  EXPECT_EQ(sum.load(), 12);
}  // the destructor wakes and joins the sleeping helper

}  // namespace
}  // namespace poseservo
