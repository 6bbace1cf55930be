// Core micro-benchmarks: Lie-group operations, projection, ring buffer, latest-value slot.
// Run: build/tests/benchmarks/bench_core --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include <array>
#include <atomic>
#include <thread>

#include <benchmark/benchmark.h>

#include "poseservo/core/camera.hpp"
#include "poseservo/core/latest_value.hpp"
#include "poseservo/core/ring_buffer.hpp"
#include "poseservo/core/se3.hpp"

namespace {

using namespace poseservo;
using Vector6 = Eigen::Matrix<double, 6, 1>;

Vector6 sampleTwist() {
  Vector6 xi;
  xi << 0.1, -0.2, 0.3, 0.4, -0.5, 0.6;
  return xi;
}

void BM_SE3_Exp(benchmark::State& state) {
  Vector6 xi = sampleTwist();
  for (auto _ : state) {
    benchmark::DoNotOptimize(xi);
    benchmark::DoNotOptimize(SE3d::exp(xi));
  }
}
BENCHMARK(BM_SE3_Exp);

void BM_SE3_Log(benchmark::State& state) {
  SE3d X = SE3d::exp(sampleTwist());
  for (auto _ : state) {
    benchmark::DoNotOptimize(X);
    benchmark::DoNotOptimize(X.log());
  }
}
BENCHMARK(BM_SE3_Log);

void BM_SE3_Compose(benchmark::State& state) {
  SE3d A = SE3d::exp(sampleTwist()), B = SE3d::exp(-0.5 * sampleTwist());
  for (auto _ : state) {
    benchmark::DoNotOptimize(A);
    benchmark::DoNotOptimize(B);
    benchmark::DoNotOptimize(A * B);
  }
}
BENCHMARK(BM_SE3_Compose);

// Baseline for composition: the same product through 4x4 homogeneous matrices.
void BM_Matrix4_Compose(benchmark::State& state) {
  Eigen::Matrix4d A = SE3d::exp(sampleTwist()).matrix(), B = SE3d::exp(-0.5 * sampleTwist()).matrix();
  for (auto _ : state) {
    benchmark::DoNotOptimize(A);
    benchmark::DoNotOptimize(B);
    Eigen::Matrix4d C = A * B;
    benchmark::DoNotOptimize(C);
  }
}
BENCHMARK(BM_Matrix4_Compose);

void BM_SE3_RightJacobianInverse(benchmark::State& state) {
  Vector6 xi = sampleTwist();
  for (auto _ : state) {
    benchmark::DoNotOptimize(xi);
    benchmark::DoNotOptimize(SE3d::rightJacobianInverse(xi));
  }
}
BENCHMARK(BM_SE3_RightJacobianInverse);

void BM_Camera_ProjectWithJacobian(benchmark::State& state) {
  CameraIntrinsics in;
  in.distortion = {-0.28, 0.09, 1.2e-3, -6e-4, -0.012};
  const PinholeCamerad camera(in);
  Eigen::Vector3d p(0.1, -0.05, 0.9);
  Eigen::Matrix<double, 2, 3> J;
  for (auto _ : state) {
    benchmark::DoNotOptimize(p);
    benchmark::DoNotOptimize(camera.project(p, &J));
    benchmark::DoNotOptimize(J);
  }
}
BENCHMARK(BM_Camera_ProjectWithJacobian);

struct Frame {
  std::uint64_t sequence = 0;
  std::array<std::uint64_t, 7> payload{};
};

// One thread: push then pop (the uncontended cost of a hand-off).
void BM_Ring_PushPop_SameThread(benchmark::State& state) {
  SpscRingBuffer<Frame> ring(64);
  Frame f, out;
  for (auto _ : state) {
    ++f.sequence;
    ring.push(f);
    ring.pop(out);
    benchmark::DoNotOptimize(out);
  }
}
BENCHMARK(BM_Ring_PushPop_SameThread);

// Two threads: items per second through the buffer, producer and consumer on separate cores.
void BM_Ring_Throughput_TwoThreads(benchmark::State& state) {
  constexpr std::uint64_t kItems = 1 << 20;
  for (auto _ : state) {
    SpscRingBuffer<Frame> ring(1024);
    std::thread producer([&] {
      Frame f;
      for (std::uint64_t i = 0; i < kItems;) {
        f.sequence = i;
        if (ring.push(f) == PushResult::pushed) ++i;
      }
    });
    Frame out;
    for (std::uint64_t received = 0; received < kItems;) received += ring.pop(out) ? 1 : 0;
    producer.join();
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * kItems));
}
BENCHMARK(BM_Ring_Throughput_TwoThreads)->Unit(benchmark::kMillisecond)->UseRealTime();

struct Gains {
  std::array<double, 7 * 14 + 7> values{};  // K0 (7x14) and tau0 (7)
};

void BM_LatestValue_WriteRead_SameThread(benchmark::State& state) {
  LatestValue<Gains> slot;
  Gains g;
  for (auto _ : state) {
    g.values[0] += 1;
    slot.write(g);
    benchmark::DoNotOptimize(slot.latest());
  }
}
BENCHMARK(BM_LatestValue_WriteRead_SameThread);

// Reader cost while another thread writes continuously (the 1 kHz loop reading new gains).
void BM_LatestValue_Read_WhileWriting(benchmark::State& state) {
  LatestValue<Gains> slot;
  std::atomic<bool> stop{false};
  std::thread writer([&] {
    Gains g;
    while (!stop.load(std::memory_order_relaxed)) {
      g.values[0] += 1;
      slot.write(g);
    }
  });
  double sum = 0;
  for (auto _ : state) {
    sum += slot.latest().values[0];
    benchmark::DoNotOptimize(sum);
  }
  stop = true;
  writer.join();
}
BENCHMARK(BM_LatestValue_Read_WhileWriting)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
