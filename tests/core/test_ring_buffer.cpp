#include <array>
#include <atomic>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "poseservo/core/ring_buffer.hpp"

namespace poseservo {
namespace {

#ifdef POSESERVO_UNDER_SANITIZER
constexpr std::uint64_t kHammerCount = 1'000'000;
#else
constexpr std::uint64_t kHammerCount = 4'000'000;
#endif

/// A payload large enough to tear if a read overlapped a write.
struct Frame {
  std::uint64_t sequence = 0;
  std::array<std::uint64_t, 7> copies{};
  static Frame make(std::uint64_t s) {
    Frame f;
    f.sequence = s;
    for (auto& c : f.copies) c = s * 2654435761u;
    return f;
  }
  bool intact() const {
    for (auto c : copies)
      if (c != sequence * 2654435761u) return false;
    return true;
  }
};

TEST(SpscRingBuffer, FifoOrderAndRejectWhenFull) {
  SpscRingBuffer<int> ring(3);  // rounded up to 4
  EXPECT_EQ(ring.capacity(), 4u);
  for (int i = 0; i < 4; ++i) EXPECT_EQ(ring.push(i), PushResult::pushed);
  EXPECT_EQ(ring.push(99), PushResult::full);
  EXPECT_EQ(ring.sizeApprox(), 4u);
  for (int i = 0; i < 4; ++i) EXPECT_EQ(ring.pop(), std::optional<int>(i));
  EXPECT_EQ(ring.pop(), std::nullopt);
  EXPECT_TRUE(ring.emptyApprox());
}

TEST(SpscRingBuffer, OverwriteDropsTheOldest) {
  SpscRingBuffer<int> ring(4, OverflowPolicy::overwrite_oldest);
  for (int i = 0; i < 4; ++i) EXPECT_EQ(ring.push(i), PushResult::pushed);
  EXPECT_EQ(ring.push(4), PushResult::dropped_oldest);
  EXPECT_EQ(ring.push(5), PushResult::dropped_oldest);
  EXPECT_EQ(ring.droppedCount(), 2u);
  std::vector<int> got;
  while (auto v = ring.pop()) got.push_back(*v);
  EXPECT_EQ(got, (std::vector<int>{2, 3, 4, 5}));
}

TEST(SpscRingBuffer, PopLatestSkipsToTheNewest) {
  SpscRingBuffer<int> ring(8);
  for (int i = 0; i < 5; ++i) ring.push(i);
  int latest = -1;
  EXPECT_TRUE(ring.popLatest(latest));
  EXPECT_EQ(latest, 4);
  EXPECT_FALSE(ring.popLatest(latest));
}

TEST(SpscRingBuffer, WrapsAroundManyTimes) {
  SpscRingBuffer<std::string> ring(2);
  for (int i = 0; i < 1000; ++i) {
    ASSERT_EQ(ring.push(std::to_string(i)), PushResult::pushed);
    ASSERT_EQ(ring.pop(), std::optional<std::string>(std::to_string(i)));
  }
}

TEST(SpscRingBuffer, DestroysEveryElementExactlyOnce) {
  static std::atomic<int> live{0};
  struct Counted {
    std::unique_ptr<int> payload;
    Counted() { ++live; }
    explicit Counted(int v) : payload(std::make_unique<int>(v)) { ++live; }
    Counted(Counted&& o) noexcept : payload(std::move(o.payload)) { ++live; }
    Counted& operator=(Counted&&) noexcept = default;
    ~Counted() { --live; }
  };
  {
    SpscRingBuffer<Counted> ring(4, OverflowPolicy::overwrite_oldest);
    for (int i = 0; i < 10; ++i) ring.push(Counted(i));  // six evicted
    Counted out;
    ASSERT_TRUE(ring.pop(out));
    EXPECT_EQ(*out.payload, 6);
  }  // three still inside are destroyed here
  EXPECT_EQ(live.load(), 0);
}

TEST(SpscRingBuffer, TwoThreadsRejectPolicyLoseNothing) {
  SpscRingBuffer<Frame> ring(64, OverflowPolicy::reject);
  std::thread producer([&] {
    for (std::uint64_t i = 0; i < kHammerCount;) {
      if (ring.push(Frame::make(i)) == PushResult::pushed) ++i;
    }
  });
  std::uint64_t expected = 0, torn = 0, out_of_order = 0;
  Frame frame;
  while (expected < kHammerCount) {
    if (!ring.pop(frame)) continue;
    torn += frame.intact() ? 0 : 1;
    out_of_order += frame.sequence == expected ? 0 : 1;
    expected = frame.sequence + 1;
  }
  producer.join();
  EXPECT_EQ(torn, 0u);
  EXPECT_EQ(out_of_order, 0u);
  EXPECT_FALSE(ring.pop(frame));
}

TEST(SpscRingBuffer, TwoThreadsOverwritePolicyAccountForEveryElement) {
  SpscRingBuffer<Frame> ring(8, OverflowPolicy::overwrite_oldest);
  std::atomic<bool> done{false};
  std::thread producer([&] {
    for (std::uint64_t i = 0; i < kHammerCount; ++i) ring.push(Frame::make(i));
    done.store(true, std::memory_order_release);
  });
  std::uint64_t received = 0, torn = 0, not_increasing = 0;
  std::int64_t last = -1;
  Frame frame;
  auto take = [&] {
    ++received;
    torn += frame.intact() ? 0 : 1;
    not_increasing += static_cast<std::int64_t>(frame.sequence) > last ? 0 : 1;
    last = static_cast<std::int64_t>(frame.sequence);
  };
  while (!done.load(std::memory_order_acquire)) {
    if (ring.pop(frame)) take();
  }
  producer.join();
  while (ring.pop(frame)) take();
  EXPECT_EQ(torn, 0u);
  EXPECT_EQ(not_increasing, 0u);  // no duplicates, no reordering
  EXPECT_EQ(received + ring.droppedCount(), kHammerCount);  // every element is received or counted as dropped
  EXPECT_EQ(last, static_cast<std::int64_t>(kHammerCount - 1));  // the newest always survives
  EXPECT_GT(received, 0u);
}

}  // namespace
}  // namespace poseservo
