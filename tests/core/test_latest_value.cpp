#include <array>
#include <thread>

#include <gtest/gtest.h>

#include "poseservo/core/latest_value.hpp"

namespace poseservo {
namespace {

#ifdef POSESERVO_UNDER_SANITIZER
constexpr std::uint64_t kHammerCount = 1'000'000;
#else
constexpr std::uint64_t kHammerCount = 4'000'000;
#endif

struct Gains {
  std::uint64_t version = 0;
  std::array<double, 15> values{};  // a torn read would mix versions
  static Gains make(std::uint64_t v) {
    Gains g;
    g.version = v;
    for (std::size_t i = 0; i < g.values.size(); ++i) g.values[i] = double(v) + double(i) * 0.5;
    return g;
  }
  bool intact() const {
    for (std::size_t i = 0; i < values.size(); ++i)
      if (values[i] != double(version) + double(i) * 0.5) return false;
    return true;
  }
};

TEST(LatestValue, ReaderSeesNewestOnceAndKeepsIt) {
  LatestValue<int> slot;
  EXPECT_FALSE(slot.refresh());
  EXPECT_FALSE(slot.hasValue());
  slot.write(1);
  slot.write(2);
  EXPECT_TRUE(slot.refresh());
  EXPECT_EQ(slot.current(), 2);
  EXPECT_FALSE(slot.refresh());  // nothing new
  EXPECT_EQ(slot.current(), 2);
  slot.writeWith([](int& v) { v = 7; });
  EXPECT_EQ(slot.latest(), 7);
  EXPECT_EQ(slot.writeCount(), 3u);
  EXPECT_TRUE(slot.hasValue());
}

TEST(LatestValue, InitialValueIsVisibleBeforeAnyWrite) {
  LatestValue<std::array<int, 3>> slot(std::array<int, 3>{4, 5, 6});
  EXPECT_EQ(slot.current()[1], 5);
  EXPECT_FALSE(slot.hasValue());
}

TEST(LatestValue, TwoThreadsNoTornOrStaleReads) {
  LatestValue<Gains> slot;
  std::thread writer([&] {
    for (std::uint64_t v = 1; v <= kHammerCount; ++v) slot.write(Gains::make(v));
  });
  std::uint64_t last = 0, torn = 0, went_back = 0, fresh = 0;
  while (last < kHammerCount) {
    if (!slot.refresh()) continue;
    ++fresh;
    const Gains& g = slot.current();
    torn += g.intact() ? 0 : 1;
    went_back += g.version > last ? 0 : 1;
    last = g.version;
  }
  writer.join();
  EXPECT_EQ(torn, 0u);
  EXPECT_EQ(went_back, 0u);
  EXPECT_EQ(slot.current().version, kHammerCount);
  EXPECT_EQ(slot.writeCount(), kHammerCount);
  EXPECT_GT(fresh, 1u);
}

}  // namespace
}  // namespace poseservo
