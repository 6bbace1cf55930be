// The MPC step allocates nothing once warm: every heap allocation (malloc, calloc, realloc, and
// operator new through them) is counted while MpcController::step runs on a moving target, and
// there must be none. A 1 kHz / 100 Hz control process that allocates can stall in the
// allocator's locks behind the perception threads. The count replaces glibc's malloc by
// interposition, which the sanitizers' own allocators forbid: skipped under them.
#include <gtest/gtest.h>

#include <atomic>
#include <cstddef>

#include "poseservo/control/servo.hpp"
#include "support/robot_fixtures.hpp"

#ifndef POSESERVO_UNDER_SANITIZER
extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);
}
namespace {
std::atomic<bool> counting{false};
std::atomic<long> allocations{0};
void count() {
  if (counting.load(std::memory_order_relaxed)) allocations.fetch_add(1, std::memory_order_relaxed);
}
}  // namespace
extern "C" {
void* malloc(std::size_t n) {
  count();
  return __libc_malloc(n);
}
void* calloc(std::size_t n, std::size_t size) {
  count();
  return __libc_calloc(n, size);
}
void* realloc(void* p, std::size_t n) {
  count();
  return __libc_realloc(p, n);
}
}
#endif

namespace poseservo::control {
namespace {

TEST(MpcAllocations, AWarmStepOnAMovingTargetAllocatesNothing) {
#ifdef POSESERVO_UNDER_SANITIZER
  GTEST_SKIP() << "the sanitizers' allocators cannot be interposed";
#else
  const robot::Modeld model = test::pandaModel();
  Eigen::VectorXd x0 = Eigen::VectorXd::Zero(14);
  x0.head(7) << 0, -0.785, 0, -2.356, 0, 1.571, 0.785;
  ServoConfig config;
  config.knots = 30;
  ServoProblem servo(model, config, x0);
  MpcController mpc(servo, {}, 1);
  const SE3d X_BC0 = servo.cameraTarget();
  // A target sliding sideways at 5 cm/s and turning: per-knot poses and twists.
  CameraReference reference;
  auto fill = [&](double now) {
    reference.X_BC.resize(std::size_t(config.knots + 1));
    reference.V_C.resize(std::size_t(config.knots + 1));
    for (int k = 0; k <= config.knots; ++k) {
      const double t = now + config.dt * k;
      reference.X_BC[std::size_t(k)] =
          X_BC0 * SE3d(SO3d::rotZ(0.2 * t), Eigen::Vector3d(0.05 * t, 0.01, 0.0));
      reference.V_C[std::size_t(k)] << 0.05, 0, 0, 0, 0, 0.2;
    }
  };
  Eigen::VectorXd x = x0;
  long worst = 0, total = 0;
  for (int i = 0; i < 40; ++i) {
    const double now = 0.01 * i;
    fill(now);  // the reference is the caller's; the step is measured
    x(0) = x0(0) + 1e-3 * std::sin(now);
    allocations.store(0);
    counting.store(true);
    const MpcStatus status = mpc.step(Timestamp::fromSeconds(now), x, reference);
    counting.store(false);
    ASSERT_EQ(status, MpcStatus::ok) << i;
    if (i >= 3) {  // after the cold start and the first warm steps
      worst = std::max(worst, allocations.load());
      total += allocations.load();
    }
  }
  EXPECT_EQ(worst, 0) << total << " allocations in 37 warm steps";
  EXPECT_TRUE(mpc.command().K0.allFinite());
#endif
}

}  // namespace
}  // namespace poseservo::control
