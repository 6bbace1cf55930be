#pragma once
/// Sleeps that a stop flag can cut short: device loops (cameras, recorded streams) wait for their
/// next frame in slices so that stop() from another thread is seen within 50 ms.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <thread>

namespace poseservo {

/// std::chrono::steady_clock now, in ns.
inline std::int64_t steadyNanoseconds() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

/// Sleeps until steadyNanoseconds() >= due_ns; false when `stop` was set first.
inline bool sleepUntilOrStopped(std::int64_t due_ns, const std::atomic<bool>& stop) {
  while (!stop.load()) {
    const std::int64_t left = due_ns - steadyNanoseconds();
    if (left <= 0) return true;
    std::this_thread::sleep_for(std::chrono::nanoseconds(std::min<std::int64_t>(left, 50'000'000)));
  }
  return false;
}

}  // namespace poseservo
