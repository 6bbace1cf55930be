#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "poseservo/core/error.hpp"
#include "poseservo/core/log.hpp"

namespace poseservo {
namespace {

TEST(Error, InputErrorFormatsItsLocation) {
  const InputError e({"panda.urdf", 42, "joint[panda_joint3].limit.effort"}, "must be > 0, got -1");
  EXPECT_STREQ(e.what(), "panda.urdf:42: field 'joint[panda_joint3].limit.effort': must be > 0, got -1");
  EXPECT_EQ(e.where().line, 42);
  EXPECT_EQ(e.detail(), "must be > 0, got -1");
  EXPECT_EQ(formatLocation({"a.csv", -1, {}}), "a.csv");
  EXPECT_EQ(formatLocation({{}, 3, {}}), "<input>:3");
}

TEST(Error, RequireThrowsWithTheConcatenatedMessage) {
  EXPECT_NO_THROW(require(true, "unused"));
  try {
    require(false, "depth scale must be > 0, got ", -0.5);
    FAIL();
  } catch (const InvalidArgument& e) {
    EXPECT_STREQ(e.what(), "depth scale must be > 0, got -0.5");
  }
}

class LogTest : public ::testing::Test {
 protected:
  void SetUp() override {
    previous_level_ = log::level();
    previous_sink_ = log::setSink([this](log::Level l, std::string_view m) {
      lines_.push_back(std::string(log::levelName(l)) + ":" + std::string(m));
    });
  }
  void TearDown() override {
    log::setSink(previous_sink_);
    log::setLevel(previous_level_);
  }
  std::vector<std::string> lines_;
  log::Level previous_level_{};
  log::Sink previous_sink_;
};

TEST_F(LogTest, FiltersByLevelAndFormatsArguments) {
  log::setLevel(log::Level::info);
  log::debug("hidden");
  log::info("frame ", 12, " took ", 1.5, " ms");
  log::warn("late");
  log::setLevel(log::Level::off);
  log::error("silenced");
  EXPECT_EQ(lines_, (std::vector<std::string>{"info:frame 12 took 1.5 ms", "warn:late"}));
}

TEST_F(LogTest, ParsesLevelNames) {
  EXPECT_EQ(log::parseLevel("debug"), log::Level::debug);
  EXPECT_EQ(log::parseLevel("off"), log::Level::off);
  EXPECT_THROW(log::parseLevel("verbose"), InvalidArgument);
}

TEST_F(LogTest, IsSafeFromSeveralThreads) {
  log::setLevel(log::Level::info);
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t)
    threads.emplace_back([] {
      for (int i = 0; i < 500; ++i) log::info("line ", i);
    });
  for (auto& th : threads) th.join();
  EXPECT_EQ(lines_.size(), 2000u);
}

}  // namespace
}  // namespace poseservo
