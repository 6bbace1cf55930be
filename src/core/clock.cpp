#include "poseservo/core/clock.hpp"

#include <thread>

#include "poseservo/core/error.hpp"

namespace poseservo {

Timestamp RealClock::now() const {
  return Timestamp{std::chrono::duration_cast<Duration>(
      std::chrono::steady_clock::now().time_since_epoch())};
}

void RealClock::sleepUntil(Timestamp t) {
  std::this_thread::sleep_until(std::chrono::steady_clock::time_point(
      std::chrono::duration_cast<std::chrono::steady_clock::duration>(t.since_epoch)));
}

Timestamp VirtualClock::now() const {
  std::lock_guard lock(mutex_);
  return now_;
}

void VirtualClock::sleepUntil(Timestamp t) {
  std::unique_lock lock(mutex_);
  wake_.wait(lock, [&] { return now_ >= t; });
}

void VirtualClock::advance(Duration d) {
  require(d.count() >= 0, "VirtualClock::advance: duration must be >= 0, got ", d.count(), " ns");
  {
    std::lock_guard lock(mutex_);
    now_ = now_ + d;
  }
  wake_.notify_all();
}

void VirtualClock::set(Timestamp t) {
  {
    std::lock_guard lock(mutex_);
    require(t >= now_, "VirtualClock::set: time must not go backwards (now ", now_.nanoseconds(),
            " ns, requested ", t.nanoseconds(), " ns)");
    now_ = t;
  }
  wake_.notify_all();
}

}  // namespace poseservo
