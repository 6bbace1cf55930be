// What DDS adds between a ROS 2 camera driver and the tracker: 640x480 RGB-D frames (bgr8 colour,
// 16UC1 depth, camera info, as a RealSense driver publishes them) streamed at a rate, from the
// publish call to the DdsCamera's next() returning the decoded, paired frame. "process": publisher
// and camera in one process (Cyclone delivers locally); "loopback": the camera in a forked child
// process, over UDP on 127.0.0.1 (the loopback participant configuration). One iteration = one
// stream of `frames` frames; counters: latency median / p99 / max (ms) and the fraction of frames
// that arrived. Rates past the throughput limit drop frames (best effort, keep last 5).
//
//   bench_ros2 [--benchmark_filter=loopback]
#include <benchmark/benchmark.h>

#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <thread>
#include <vector>

#include <opencv2/core.hpp>

#include "poseservo/core/quantile.hpp"
#include "poseservo/ros2/dds.hpp"

using namespace poseservo;
using namespace poseservo::ros2;

namespace {

constexpr int kFrames = 300;
constexpr int kDomain = 201;

double wallNow() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

RgbdFrame testFrame(const CameraIntrinsics& k) {
  RgbdFrame f;
  f.color = cv::Mat(k.height, k.width, CV_8UC3);
  cv::randu(f.color, 0, 255);
  f.depth = cv::Mat(k.height, k.width, CV_32FC1);
  cv::randu(f.depth, 0.3, 2.0);
  return f;
}

// Receives until 1.5 s pass without a frame; the latency of each frame (arrival - stamp, s).
std::vector<double> receive(DdsParticipant& participant) {
  DdsCameraConfig config;
  config.info_timeout = 20;
  DdsCamera camera(participant, config);
  std::vector<double> latency;
  std::atomic<double> last_arrival{wallNow()};
  std::atomic<bool> done{false};
  std::thread watchdog([&] {
    while (!done.load()) {
      if (wallNow() - last_arrival.load() > 1.5) camera.stop();
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  });
  CameraFrame frame;
  while (camera.next(frame)) {
    const double now = wallNow();
    last_arrival.store(now);
    if (frame.rgbd->time > 0) latency.push_back(now - frame.rgbd->time);  // stamp 0: warm-up frames
  }
  done.store(true);
  watchdog.join();
  return latency;
}

// Publishes warm-up frames (stamp 0) until a subscriber is matched and 0.5 s more, then `kFrames`
// frames at `rate` Hz stamped with the wall clock at the publish call.
void publish(DdsParticipant& participant, double rate) {
  DdsRgbdPublisherConfig config;
  config.depth_encoding = "16UC1";
  DdsRgbdPublisher publisher(participant, config);
  CameraIntrinsics k;
  RgbdFrame frame = testFrame(k);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (publisher.colorSubscribers() == 0 && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  for (int i = 0; i < 10; ++i) {
    frame.time = 0;  // warm-up: not counted
    publisher.publish(frame, k);
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  const auto start = std::chrono::steady_clock::now();
  for (int i = 0; i < kFrames; ++i) {
    std::this_thread::sleep_until(start + std::chrono::duration<double>(i / rate));
    frame.time = wallNow();
    publisher.publish(frame, k);
  }
}

void report(benchmark::State& state, const std::vector<double>& latency) {
  state.counters["median_ms"] = 1000 * quantile(latency, 0.5);
  state.counters["p99_ms"] = 1000 * quantile(latency, 0.99);
  state.counters["max_ms"] = 1000 * quantile(latency, 1.0);
  state.counters["arrived"] = double(latency.size()) / kFrames;
}

void BM_DdsRgbdInProcess(benchmark::State& state) {
  const double rate = double(state.range(0));
  for (auto _ : state) {
    DdsParticipant participant({kDomain, true});
    std::vector<double> latency;
    std::thread receiver([&] { latency = receive(participant); });
    publish(participant, rate);
    receiver.join();
    report(state, latency);
  }
}

void BM_DdsRgbdLoopback(benchmark::State& state) {
  const double rate = double(state.range(0));
  for (auto _ : state) {
    int fds[2];
    if (pipe(fds) != 0) state.SkipWithError("pipe");
    const pid_t child = fork();
    if (child == 0) {  // the subscriber: its latencies go back through the pipe
      close(fds[0]);
      std::vector<double> latency;
      {
        DdsParticipant participant({kDomain + 1, true});
        latency = receive(participant);
      }
      const std::size_t n = latency.size();
      [[maybe_unused]] ssize_t w = write(fds[1], &n, sizeof n);
      if (n) w = write(fds[1], latency.data(), n * sizeof(double));
      close(fds[1]);
      _exit(0);
    }
    close(fds[1]);
    {
      DdsParticipant participant({kDomain + 1, true});
      publish(participant, rate);
    }
    std::size_t n = 0;
    std::vector<double> latency;
    if (read(fds[0], &n, sizeof n) == ssize_t(sizeof n) && n <= std::size_t(kFrames)) {
      latency.resize(n);
      std::size_t got = 0;
      while (got < n * sizeof(double)) {
        const ssize_t r =
            read(fds[0], reinterpret_cast<char*>(latency.data()) + got, n * sizeof(double) - got);
        if (r <= 0) break;
        got += std::size_t(r);
      }
    }
    close(fds[0]);
    waitpid(child, nullptr, 0);
    report(state, latency);
  }
}

}  // namespace

BENCHMARK(BM_DdsRgbdInProcess)
    ->Arg(30)
    ->Arg(120)
    ->Arg(480)
    ->Iterations(1)
    ->Unit(benchmark::kSecond)
    ->UseRealTime();
BENCHMARK(BM_DdsRgbdLoopback)
    ->Arg(30)
    ->Arg(60)
    ->Arg(120)
    ->Arg(240)
    ->Arg(320)
    ->Arg(400)
    ->Arg(480)
    ->Iterations(1)
    ->Unit(benchmark::kSecond)
    ->UseRealTime();

BENCHMARK_MAIN();
