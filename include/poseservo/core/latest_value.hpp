#pragma once
/// Latest-value slot between one writer and one reader thread (a triple buffer): the newest
/// pose for the controller, the newest Riccati gains for the 1 kHz loop. Wait-free on both
/// sides; the reader never sees a torn value and never blocks the writer, however slow it is.
/// Values that were overwritten before the reader looked are skipped, by design.

#include <array>
#include <atomic>
#include <cstdint>
#include <utility>

namespace poseservo {

template <class T>
class LatestValue {
 public:
  LatestValue() = default;
  /// All three buffers start as copies of `initial` (useful when T holds preallocated matrices).
  explicit LatestValue(const T& initial) : buffers_{initial, initial, initial} {}
  LatestValue(const LatestValue&) = delete;
  LatestValue& operator=(const LatestValue&) = delete;

  // ---- writer thread ----
  void write(const T& value) {
    buffers_[back_] = value;
    publish();
  }
  void write(T&& value) {
    buffers_[back_] = std::move(value);
    publish();
  }
  /// Writes in place: `fill(T&)` edits the writer's buffer (which holds an older value), then it
  /// is published. Avoids allocations when T owns dynamic storage.
  template <class Fill>
  void writeWith(Fill&& fill) {
    fill(buffers_[back_]);
    publish();
  }
  /// Number of writes so far (writer's count, readable from any thread).
  std::uint64_t writeCount() const { return writes_.load(std::memory_order_relaxed); }

  // ---- reader thread ----
  /// Takes the newest published value, if one arrived since the last call; returns whether it did.
  bool refresh() {
    if ((middle_.load(std::memory_order_relaxed) & kFresh) == 0) return false;
    front_ = middle_.exchange(front_, std::memory_order_acq_rel) & kIndexMask;
    has_value_ = true;
    return true;
  }
  /// The value taken by the last refresh() (T{} or `initial` before any).
  const T& current() const { return buffers_[front_]; }
  /// refresh() then current().
  const T& latest() {
    refresh();
    return current();
  }
  /// True once the reader has taken at least one written value.
  bool hasValue() const { return has_value_; }

 private:
  static constexpr std::uint8_t kIndexMask = 0x3;
  static constexpr std::uint8_t kFresh = 0x4;

  void publish() {
    back_ = middle_.exchange(static_cast<std::uint8_t>(back_ | kFresh), std::memory_order_acq_rel) &
            kIndexMask;
    writes_.fetch_add(1, std::memory_order_relaxed);
  }

  std::array<T, 3> buffers_{};
  alignas(64) std::atomic<std::uint8_t> middle_{1};
  alignas(64) std::uint8_t back_ = 0;  // writer-owned
  std::atomic<std::uint64_t> writes_{0};
  alignas(64) std::uint8_t front_ = 2;  // reader-owned
  bool has_value_ = false;
};

}  // namespace poseservo
