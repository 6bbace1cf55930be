#pragma once
/// A fixed team of threads for short data-parallel loops (the knots of an optimal control
/// problem: ~30 independent evaluations of a few microseconds each). The calling thread works
/// too. After a loop the helpers spin for `spin` (the gap between the loops of one solver
/// iteration), then sleep on an atomic wait: a loop costs a microsecond of hand-off while they
/// spin, a futex wake-up after. Not for blocking work, and not shared between callers: one owner
/// calls run() at a time.

#include <atomic>
#include <chrono>
#include <cstdint>
#include <exception>
#include <thread>
#include <vector>

namespace poseservo {

class ForkJoinPool {
 public:
  /// `threads` >= 1 in total, the caller included (1: run() is a plain loop).
  explicit ForkJoinPool(int threads, std::chrono::microseconds spin = std::chrono::microseconds(500));
  ~ForkJoinPool();
  ForkJoinPool(const ForkJoinPool&) = delete;
  ForkJoinPool& operator=(const ForkJoinPool&) = delete;

  int threads() const { return int(helpers_.size()) + 1; }

  /// Calls body(i) for i in [0, count), in contiguous chunks, one per thread (chunk 0 on the
  /// caller). Returns when all are done; rethrows the first exception a body threw.
  template <class Body>
  void run(int count, Body&& body) {
    if (helpers_.empty() || count < 2) {
      for (int i = 0; i < count; ++i) body(i);
      return;
    }
    using B = std::remove_reference_t<Body>;
    runErased(
        count,
        [](void* context, int begin, int end) {
          B& b = *static_cast<B*>(context);
          for (int i = begin; i < end; ++i) b(i);
        },
        const_cast<void*>(static_cast<const void*>(&body)));
  }

 private:
  using Chunk = void (*)(void* context, int begin, int end);
  void runErased(int count, Chunk chunk, void* context);
  void helperLoop(int index);
  void runChunk(int index);

  std::chrono::microseconds spin_;
  std::vector<std::thread> helpers_;
  // The current loop, published by a release increment of generation_.
  Chunk chunk_ = nullptr;
  void* context_ = nullptr;
  int count_ = 0;
  std::atomic<std::uint64_t> generation_{0};
  std::atomic<int> pending_{0};  ///< helpers still working on the current loop
  std::atomic<bool> stop_{false};
  std::vector<std::exception_ptr> errors_;  ///< one per thread, caller first
};

}  // namespace poseservo
