#pragma once
/// Bounded single-producer single-consumer lock-free ring buffer (camera frames between threads).
///
/// Each cell carries a sequence number (as in Vyukov's bounded queue), which lets the producer
/// evict the oldest element when the buffer is full (OverflowPolicy::overwrite_oldest) without
/// ever touching a cell the consumer is reading. Push and pop never block and never allocate.
/// The only wait is in overwrite mode when the consumer is in the middle of moving out the very
/// element being evicted: the producer then spins for that one move.

#include <atomic>
#include <cstddef>
#include <memory>
#include <new>
#include <optional>
#include <thread>
#include <type_traits>
#include <utility>

#include "poseservo/core/error.hpp"

namespace poseservo {

enum class OverflowPolicy {
  reject,           ///< push on a full buffer fails and returns PushResult::full
  overwrite_oldest  ///< push on a full buffer drops the oldest element
};

enum class PushResult {
  pushed,          ///< stored, nothing lost
  full,            ///< not stored (reject policy)
  dropped_oldest,  ///< stored, the oldest element was dropped (overwrite policy)
};

inline constexpr std::size_t kCacheLine = 64;

template <class T>
class SpscRingBuffer {
  static_assert(std::is_nothrow_move_constructible_v<T>, "elements must be nothrow-movable");
  static_assert(std::is_nothrow_destructible_v<T>, "elements must be nothrow-destructible");

 public:
  /// `capacity` is rounded up to a power of two (>= 1).
  explicit SpscRingBuffer(std::size_t capacity, OverflowPolicy policy = OverflowPolicy::reject);
  ~SpscRingBuffer();
  SpscRingBuffer(const SpscRingBuffer&) = delete;
  SpscRingBuffer& operator=(const SpscRingBuffer&) = delete;

  /// Producer thread only.
  PushResult push(T value);
  /// Consumer thread only. Returns false if empty.
  bool pop(T& out) {
    return consume([&](T&& value) { out = std::move(value); });
  }
  std::optional<T> pop() {
    std::optional<T> result;
    consume([&](T&& value) { result.emplace(std::move(value)); });
    return result;
  }
  /// Consumer thread only: drops everything older than the newest element and returns the
  /// newest (what a real-time consumer that only wants the latest frame calls).
  bool popLatest(T& out);

  /// Elements currently stored; exact only when neither side is active.
  std::size_t sizeApprox() const;
  bool emptyApprox() const { return sizeApprox() == 0; }
  std::size_t capacity() const { return capacity_; }
  OverflowPolicy policy() const { return policy_; }
  /// Elements dropped by overwrite_oldest since construction (producer's count).
  std::size_t droppedCount() const { return dropped_.load(std::memory_order_relaxed); }

 private:
  struct Cell {
    std::atomic<std::size_t> sequence;
    alignas(T) unsigned char storage[sizeof(T)];
    T* get() { return std::launder(reinterpret_cast<T*>(storage)); }
  };
  static std::size_t roundUpToPowerOfTwo(std::size_t n);
  /// Moves the oldest element into `sink(T&&)`; false if empty.
  template <class Sink>
  bool consume(Sink&& sink);

  const std::size_t capacity_;
  const std::size_t mask_;
  const OverflowPolicy policy_;
  std::unique_ptr<Cell[]> cells_;
  alignas(kCacheLine) std::atomic<std::size_t> head_{0};  // next position to write
  alignas(kCacheLine) std::atomic<std::size_t> tail_{0};  // next position to read
  alignas(kCacheLine) std::atomic<std::size_t> dropped_{0};
};

template <class T>
std::size_t SpscRingBuffer<T>::roundUpToPowerOfTwo(std::size_t n) {
  std::size_t p = 1;
  while (p < n) p <<= 1;
  return p;
}

template <class T>
SpscRingBuffer<T>::SpscRingBuffer(std::size_t capacity, OverflowPolicy policy)
    : capacity_(roundUpToPowerOfTwo(capacity == 0 ? 1 : capacity)),
      mask_(capacity_ - 1),
      policy_(policy),
      cells_(new Cell[capacity_]) {
  require(capacity <= (std::size_t(1) << 30), "SpscRingBuffer: capacity ", capacity, " is too large");
  // Cell i is free for position i; it holds position p once sequence == p + 1.
  for (std::size_t i = 0; i < capacity_; ++i) cells_[i].sequence.store(i, std::memory_order_relaxed);
}

template <class T>
SpscRingBuffer<T>::~SpscRingBuffer() {
  const std::size_t head = head_.load(std::memory_order_relaxed);
  for (std::size_t pos = tail_.load(std::memory_order_relaxed); pos != head; ++pos) {
    cells_[pos & mask_].get()->~T();
  }
}

template <class T>
PushResult SpscRingBuffer<T>::push(T value) {
  const std::size_t pos = head_.load(std::memory_order_relaxed);
  Cell& cell = cells_[pos & mask_];
  PushResult result = PushResult::pushed;
  for (;;) {
    const std::size_t seq = cell.sequence.load(std::memory_order_acquire);
    if (seq == pos) break;  // free
    // The cell still holds (or the consumer is moving out) element pos - capacity.
    if (policy_ == OverflowPolicy::reject) return PushResult::full;
    std::size_t oldest = pos - capacity_;
    if (seq == oldest + 1 &&
        tail_.compare_exchange_strong(oldest, oldest + 1, std::memory_order_relaxed)) {
      cell.get()->~T();  // we won the race for it: the consumer never sees this element
      dropped_.fetch_add(1, std::memory_order_relaxed);
      result = PushResult::dropped_oldest;
      break;
    }
    // The consumer took that element and is moving it out: wait for the cell to be released.
    std::this_thread::yield();
  }
  new (cell.storage) T(std::move(value));
  cell.sequence.store(pos + 1, std::memory_order_release);
  head_.store(pos + 1, std::memory_order_release);
  return result;
}

template <class T>
template <class Sink>
bool SpscRingBuffer<T>::consume(Sink&& sink) {
  std::size_t pos = tail_.load(std::memory_order_relaxed);
  for (;;) {
    Cell& cell = cells_[pos & mask_];
    const std::size_t seq = cell.sequence.load(std::memory_order_acquire);
    const auto diff = static_cast<std::ptrdiff_t>(seq - (pos + 1));
    if (diff == 0) {
      if (tail_.compare_exchange_weak(pos, pos + 1, std::memory_order_relaxed)) {
        sink(std::move(*cell.get()));
        cell.get()->~T();
        cell.sequence.store(pos + capacity_, std::memory_order_release);
        return true;
      }
      // pos was reloaded: the producer evicted it.
    } else if (diff < 0) {
      return false;  // empty
    } else {
      pos = tail_.load(std::memory_order_relaxed);  // overtaken by the producer
    }
  }
}

template <class T>
bool SpscRingBuffer<T>::popLatest(T& out) {
  bool any = false;
  while (pop(out)) any = true;
  return any;
}

template <class T>
std::size_t SpscRingBuffer<T>::sizeApprox() const {
  const std::size_t tail = tail_.load(std::memory_order_acquire);
  const std::size_t head = head_.load(std::memory_order_acquire);
  return head >= tail ? head - tail : 0;
}

}  // namespace poseservo
