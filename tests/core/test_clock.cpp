#include <atomic>
#include <thread>

#include <gtest/gtest.h>

#include "poseservo/core/clock.hpp"
#include "poseservo/core/error.hpp"

namespace poseservo {
namespace {

using namespace std::chrono_literals;

TEST(Timestamp, ArithmeticAndConversions) {
  const Timestamp t = Timestamp::fromSeconds(1.5);
  EXPECT_EQ(t.nanoseconds(), 1'500'000'000);
  EXPECT_DOUBLE_EQ((t + 2ms).seconds(), 1.502);
  EXPECT_EQ((t + 5ms) - t, Duration(5'000'000));
  EXPECT_LT(t, t + 1ns);
  EXPECT_DOUBLE_EQ(toSeconds(33ms), 0.033);
  EXPECT_EQ(fromSeconds(0.001), Duration(1'000'000));
}

TEST(RealClock, IsMonotonicAndSleepsUntilTheDeadline) {
  RealClock clock;
  const Timestamp a = clock.now();
  const Timestamp deadline = a + 3ms;
  clock.sleepUntil(deadline);
  EXPECT_GE(clock.now(), deadline);
  Timestamp previous = clock.now();
  for (int i = 0; i < 1000; ++i) {
    const Timestamp now = clock.now();
    EXPECT_GE(now, previous);
    previous = now;
  }
}

TEST(VirtualClock, MovesOnlyWhenAdvanced) {
  VirtualClock clock(Timestamp::fromSeconds(10));
  EXPECT_EQ(clock.now(), Timestamp::fromSeconds(10));
  clock.advance(250ms);
  EXPECT_EQ(clock.now(), Timestamp::fromSeconds(10.25));
  clock.set(Timestamp::fromSeconds(11));
  EXPECT_EQ(clock.now(), Timestamp::fromSeconds(11));
  EXPECT_THROW(clock.set(Timestamp::fromSeconds(10)), InvalidArgument);
  EXPECT_THROW(clock.advance(-1ms), InvalidArgument);
  clock.sleepUntil(Timestamp::fromSeconds(5));  // in the past: returns at once
}

TEST(VirtualClock, SleeperWakesOnlyOnceTimeReachesItsDeadline) {
  VirtualClock clock;
  std::atomic<bool> woke{false};
  std::thread sleeper([&] {
    clock.sleepUntil(Timestamp{} + 10ms);
    woke = true;
  });
  clock.advance(4ms);
  clock.advance(5ms);
  std::this_thread::sleep_for(20ms);  // give a wrong wake-up every chance to happen
  EXPECT_FALSE(woke.load());
  clock.advance(1ms);
  sleeper.join();
  EXPECT_TRUE(woke.load());
}

TEST(VirtualClock, ManySleepersReplayInDeadlineOrder) {
  VirtualClock clock;
  constexpr int kSleepers = 8;
  std::atomic<int> woken{0};
  std::vector<std::thread> threads;
  for (int i = 0; i < kSleepers; ++i) {
    threads.emplace_back([&, i] {
      clock.sleepUntil(Timestamp{} + std::chrono::milliseconds(i + 1));
      ++woken;
    });
  }
  for (int i = 0; i < kSleepers; ++i) {
    clock.advance(1ms);
    // Exactly i + 1 sleepers have deadlines <= now; wait until they have woken.
    while (woken.load() < i + 1) std::this_thread::yield();
    EXPECT_EQ(woken.load(), i + 1);
  }
  for (auto& t : threads) t.join();
}

}  // namespace
}  // namespace poseservo
