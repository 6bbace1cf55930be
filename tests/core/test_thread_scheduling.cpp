// Thread scheduling helpers: pinning restricts the calling thread (and the threads it creates)
// to the CPUs asked for and leaves it as it was when refused; SCHED_FIFO is reported as it held.
#include <gtest/gtest.h>

#include <pthread.h>
#include <sched.h>

#include <thread>

#include "poseservo/core/error.hpp"
#include "poseservo/core/thread_scheduling.hpp"

namespace poseservo {
namespace {

TEST(ThreadScheduling, PinningRestrictsTheThreadAndItsChildrenAndARefusalChangesNothing) {
  std::thread([] {
    const std::vector<int> all = currentThreadCpus();
    ASSERT_FALSE(all.empty());
    const int last = all.back();
    ASSERT_TRUE(pinCurrentThread({last}));
    EXPECT_EQ(currentThreadCpus(), std::vector<int>{last});
    std::vector<int> child;
    std::thread([&child] { child = currentThreadCpus(); }).join();
    EXPECT_EQ(child, std::vector<int>{last});  // inherited
    EXPECT_FALSE(pinCurrentThread({1000}));    // no such CPU
    EXPECT_FALSE(pinCurrentThread({5000}));    // beyond any CPU set
    EXPECT_EQ(currentThreadCpus(), std::vector<int>{last});
    EXPECT_TRUE(pinCurrentThread({}));  // no change
    EXPECT_EQ(currentThreadCpus(), std::vector<int>{last});
    EXPECT_THROW(pinCurrentThread({-1}), InvalidArgument);
    ASSERT_TRUE(pinCurrentThread(all));
    EXPECT_EQ(currentThreadCpus(), all);
  }).join();
}

TEST(ThreadScheduling, RealtimePriorityIsReportedAsItHeld) {
  std::thread([] {
    EXPECT_THROW(setRealtimePriority(0), InvalidArgument);
    EXPECT_THROW(setRealtimePriority(100), InvalidArgument);
    const bool held = setRealtimePriority(10);
    int policy = -1;
    sched_param param{};
    ASSERT_EQ(pthread_getschedparam(pthread_self(), &policy, &param), 0);
    if (held) {
      EXPECT_EQ(policy, SCHED_FIFO);
      EXPECT_EQ(param.sched_priority, 10);
    } else {
      EXPECT_EQ(policy, SCHED_OTHER);  // refused: unchanged
    }
  }).join();
}

}  // namespace
}  // namespace poseservo
