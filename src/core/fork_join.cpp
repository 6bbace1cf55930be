#include "poseservo/core/fork_join.hpp"

#include "poseservo/core/error.hpp"

namespace poseservo {

namespace {
inline void cpuRelax() {
#if defined(__x86_64__) || defined(__i386__)
  __builtin_ia32_pause();
#elif defined(__aarch64__)
  asm volatile("yield");
#endif
}
}  // namespace

ForkJoinPool::ForkJoinPool(int threads, std::chrono::microseconds spin) : spin_(spin) {
  require(threads >= 1, "ForkJoinPool: needs at least 1 thread, got ", threads);
  errors_.resize(std::size_t(threads));
  for (int i = 1; i < threads; ++i) helpers_.emplace_back([this, i] { helperLoop(i); });
}

ForkJoinPool::~ForkJoinPool() {
  stop_.store(true, std::memory_order_relaxed);
  generation_.fetch_add(1, std::memory_order_release);
  generation_.notify_all();
  for (auto& t : helpers_) t.join();
}

void ForkJoinPool::runChunk(int index) {
  const int n = threads();
  const int begin = int(std::int64_t(count_) * index / n), end = int(std::int64_t(count_) * (index + 1) / n);
  try {
    chunk_(context_, begin, end);
  } catch (...) {
    errors_[std::size_t(index)] = std::current_exception();
  }
}

void ForkJoinPool::runErased(int count, Chunk chunk, void* context) {
  chunk_ = chunk;
  context_ = context;
  count_ = count;
  for (auto& e : errors_) e = nullptr;
  pending_.store(int(helpers_.size()), std::memory_order_relaxed);
  generation_.fetch_add(1, std::memory_order_release);  // publishes the fields above
  generation_.notify_all();
  runChunk(0);
  // The helpers' chunks take about as long as ours: spin, and sleep only if one was descheduled.
  const auto deadline = std::chrono::steady_clock::now() + spin_;
  for (int polls = 0;; ++polls) {
    const int left = pending_.load(std::memory_order_acquire);
    if (left == 0) break;
    if (polls % 64 == 63 && std::chrono::steady_clock::now() > deadline)
      pending_.wait(left, std::memory_order_acquire);
    else
      cpuRelax();
  }
  for (auto& e : errors_)
    if (e) std::rethrow_exception(e);
}

void ForkJoinPool::helperLoop(int index) {
  std::uint64_t seen = 0;
  for (;;) {
    std::uint64_t now = generation_.load(std::memory_order_acquire);
    const auto deadline = std::chrono::steady_clock::now() + spin_;
    for (int polls = 0; now == seen; ++polls) {
      if (polls % 64 == 63 && std::chrono::steady_clock::now() > deadline)
        generation_.wait(seen, std::memory_order_acquire);
      else
        cpuRelax();
      now = generation_.load(std::memory_order_acquire);
    }
    seen = now;
    if (stop_.load(std::memory_order_relaxed)) return;
    runChunk(index);
    if (pending_.fetch_sub(1, std::memory_order_acq_rel) == 1) pending_.notify_all();
  }
}

}  // namespace poseservo
