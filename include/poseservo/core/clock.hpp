#pragma once
/// One monotonic time type for the whole pipeline, and a clock interface with a real and a
/// virtual (manually advanced) implementation so that pipelines can be replayed deterministically.

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <mutex>

namespace poseservo {

/// Nanoseconds since an arbitrary epoch of a monotonic clock. Never wall-clock time.
using Duration = std::chrono::nanoseconds;
/// A point in time on the pipeline clock (camera frames, poses, controller gains).
struct Timestamp {
  Duration since_epoch{0};

  static constexpr Timestamp fromSeconds(double seconds) {
    return Timestamp{std::chrono::duration_cast<Duration>(std::chrono::duration<double>(seconds))};
  }
  static constexpr Timestamp fromNanoseconds(std::int64_t ns) { return Timestamp{Duration(ns)}; }
  constexpr double seconds() const { return std::chrono::duration<double>(since_epoch).count(); }
  constexpr std::int64_t nanoseconds() const { return since_epoch.count(); }

  friend constexpr auto operator<=>(const Timestamp&, const Timestamp&) = default;
  friend constexpr Timestamp operator+(Timestamp t, Duration d) { return Timestamp{t.since_epoch + d}; }
  friend constexpr Timestamp operator-(Timestamp t, Duration d) { return Timestamp{t.since_epoch - d}; }
  friend constexpr Duration operator-(Timestamp a, Timestamp b) { return a.since_epoch - b.since_epoch; }
};

/// Converts a duration to seconds as a double.
constexpr double toSeconds(Duration d) { return std::chrono::duration<double>(d).count(); }
/// Converts seconds to a Duration (rounded toward zero to whole nanoseconds).
constexpr Duration fromSeconds(double seconds) {
  return std::chrono::duration_cast<Duration>(std::chrono::duration<double>(seconds));
}

/// A value tagged with the time it refers to (capture time of a frame, of a pose, of a solution).
/// Perception and control exchange only such small stamped types.
template <class T>
struct Stamped {
  Timestamp stamp{};
  T value{};
};

/// Source of time for a pipeline. Implementations are thread-safe.
class Clock {
 public:
  virtual ~Clock() = default;
  virtual Timestamp now() const = 0;
  /// Blocks until now() >= t (returns at once if it already is).
  virtual void sleepUntil(Timestamp t) = 0;
  void sleepFor(Duration d) { sleepUntil(now() + d); }
};

/// std::chrono::steady_clock.
class RealClock final : public Clock {
 public:
  Timestamp now() const override;
  void sleepUntil(Timestamp t) override;
};

/// Time that moves only when advance() or set() is called. sleepUntil() blocks the caller until
/// another thread advances the clock far enough, which makes multi-threaded replays repeatable.
class VirtualClock final : public Clock {
 public:
  explicit VirtualClock(Timestamp start = Timestamp{}) : now_(start) {}
  Timestamp now() const override;
  void sleepUntil(Timestamp t) override;
  /// Moves time forward by d (d >= 0) and wakes sleepers whose deadline has passed.
  void advance(Duration d);
  /// Sets the time; it must not go backwards (throws InvalidArgument).
  void set(Timestamp t);

 private:
  mutable std::mutex mutex_;
  std::condition_variable wake_;
  Timestamp now_;
};

}  // namespace poseservo
