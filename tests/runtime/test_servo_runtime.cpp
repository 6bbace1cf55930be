// The closed loop as a library: the estimate gate by hand; the threaded ServoRuntime over the
// simulated Panda and a small rendered hand camera (run under TSan in CI); a driver that misses
// deadlines and a camera that stalls and delivers an out-of-order stamp: the arm goes to the safe
// hold and back, and the 1 kHz callback never waits.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <string>
#include <thread>

#include "poseservo/core/error.hpp"
#include "poseservo/core/thread_scheduling.hpp"
#include "poseservo/runtime/estimate_gate.hpp"
#include "poseservo/runtime/servo_runtime.hpp"
#include "poseservo/sim/hand_camera.hpp"
#include "poseservo/sim/simulated_robot.hpp"
#include "support/robot_fixtures.hpp"

namespace poseservo {
namespace {

TEST(EstimateGate, HoldsOffAFlipUntilItPersistsAndPassesSmallMotion) {
  EstimateGate gate;  // 0.1 m, 0.5 rad, 0.5 s
  const SE3d X_BO = SE3d::fromTranslation({0.5, 0, 0.2});
  EXPECT_TRUE(gate.filter(0.0, X_BO).translation().isApprox(X_BO.translation()));
  const SE3d moved = SE3d::fromTranslation({0.53, 0, 0.2});  // 3 cm: plausible
  EXPECT_NEAR(gate.filter(0.1, moved).translation().x(), 0.53, 1e-12);
  // A 180 deg flip: held off (the last accepted pose is returned) ...
  const SE3d flipped = moved * SE3d(SO3d::rotZ(M_PI), Eigen::Vector3d::Zero());
  bool held = false;
  EXPECT_LT((gate.filter(0.2, flipped, &held).rotation().log()).norm(), 1e-9);
  EXPECT_TRUE(held);
  EXPECT_LT((gate.filter(0.55, flipped, &held).rotation().log()).norm(), 1e-9);
  EXPECT_TRUE(held);
  // ... until it has lasted hold_off after the last accepted estimate (t = 0.1 + 0.5).
  EXPECT_NEAR(gate.filter(0.61, flipped, &held).rotation().log().norm(), M_PI, 1e-9);
  EXPECT_FALSE(held);
  EXPECT_EQ(gate.heldCount(), 2);
  // A 20 cm jump after a reset is accepted at once.
  gate.reset();
  EXPECT_NEAR(gate.filter(0.7, SE3d::fromTranslation({0.8, 0, 0.2})).translation().x(), 0.8, 1e-12);
  EXPECT_THROW(EstimateGate(EstimateGateConfig{0.0, 0.5, 0.5}), InvalidArgument);
}

// A driver that cannot serve `pause` seconds of periods once, at robot time `at`: the pause is
// outside the runtime's callback, as a late real-time thread's would be.
class LateDriver final : public RobotInterface {
 public:
  LateDriver(RobotInterface& inner, double at, double pause) : inner_(inner), at_(at), pause_(pause) {}
  int dof() const override { return inner_.dof(); }
  double period() const override { return inner_.period(); }
  void control(const ControlCallback& callback) override {
    inner_.control([&](const RobotState& s, Eigen::VectorXd& tau) {
      if (!paused_ && s.time >= at_) {
        paused_ = true;
        std::this_thread::sleep_for(std::chrono::duration<double>(pause_));
      }
      return callback(s, tau);
    });
  }
  void stop() override { inner_.stop(); }

 private:
  RobotInterface& inner_;
  double at_, pause_;
  bool paused_ = false;
};

// A camera that delivers nothing for frames captured in [stall_from, stall_to) and hands one
// frame over with a stamp 0.2 s in the past.
class FaultyCamera final : public CameraSource {
 public:
  FaultyCamera(CameraSource& inner, double stall_from, double stall_to, int out_of_order_frame)
      : inner_(inner), from_(stall_from), to_(stall_to), bad_(out_of_order_frame) {}
  CameraIntrinsics intrinsics() const override { return inner_.intrinsics(); }
  bool hasDepth() const override { return inner_.hasDepth(); }
  bool next(CameraFrame& frame) override {
    while (inner_.next(frame)) {
      const double t = frame.rgbd->time;
      if (t >= from_ && t < to_) continue;
      if (count_++ == bad_) {
        auto old = std::make_shared<RgbdFrame>(*frame.rgbd);
        old->time = t - 0.2;
        frame.rgbd = old;
      }
      return true;
    }
    return false;
  }
  void stop() override { inner_.stop(); }

 private:
  CameraSource& inner_;
  double from_, to_;
  int bad_, count_ = 0;
};

ServoSceneConfig smallScene() {
  ServoSceneConfig c;
  c.camera.width = 160, c.camera.height = 120, c.camera.fx = c.camera.fy = 150;
  c.camera.cx = 79.5, c.camera.cy = 59.5;
  c.view_model.sphere_subdivisions = 2, c.view_model.contour_points = 80, c.view_model.surface_points = 80;
  c.view_model.image_size = 160;
  c.localizer_latency = 0.1;
  c.localizer_errors = "";  // CosyPose-sized errors (from the shared data when present)
  // Built once, then shared by the tests of this run (the cache is written atomically).
  c.view_model_cache = ::testing::TempDir() + "/poseservo_runtime_test_box.psvm";
  return c;
}

struct Rig {
  robot::Modeld model = test::pandaModel();
  Eigen::VectorXd q0 = pandaReadyPose();
  ServoRuntimeConfig config = [] {
    ServoRuntimeConfig c;
#ifdef POSESERVO_UNDER_SANITIZER
    // An instrumented MPC step is ~10x slower: at SCHED_FIFO it would take a core from the
    // camera and the tracker for most of every period.
    c.mpc_priority = 0;
#endif
    return c;
  }();
  ServoScene scene{model, config.controller.ocp.camera_frame, q0, smallScene()};
  SimulatedRobot robot{model, PlantConfig{}, q0};
  RenderedHandCamera camera{scene, model, config.controller.ocp.camera_frame, robot.truth(), {15.0}};

  ServoRuntimeResult run(RobotInterface& driver, CameraSource& source, double seconds) {
    config.duration = seconds;
    ServoRuntime runtime(model, q0, scene.X_OC0(), driver, source, scene.localizer(), scene.viewModels(),
                         config);
    runtime.setBeforeTracking([this](std::uint64_t k, const CameraFrame& f) {
      scene.observe(k, f.rgbd->time, f.ground_truth.front().X_CO);
    });
    return runtime.run();
  }
};

TEST(ServoRuntime, ClosesTheLoopOnThreadsAndJoinsCleanly) {
  Rig rig;
  const ServoRuntimeResult r = rig.run(rig.robot, rig.camera, 1.5);
  ASSERT_TRUE(r.error.empty()) << r.error;
  EXPECT_FALSE(r.stopped);
  EXPECT_NEAR(r.duration, 1.5, 2e-3);
  EXPECT_EQ(r.ticks, 1501);  // t = 0, 1 ms, ..., 1.5 s
  EXPECT_EQ(r.control.size(), 151u);
  EXPECT_GE(r.perception.size(), 3u);  // 15 Hz for 1.5 s, fewer when the machine is slow (sanitizers)
  EXPECT_GE(r.olt.localizer_calls, 1);
  // Once a localization has landed, the target is tracked near the truth and the MPC servos.
  int tracked = 0;
  for (const PerceptionSample& p : r.perception)
    if (p.source >= 0 && p.has_truth) {
      ++tracked;
      EXPECT_LT((p.X_CO_true.inverse() * p.X_CO).translation().norm(), 0.03) << "at " << p.t_capture;
    }
  EXPECT_GE(tracked, 1);
  EXPECT_GE(r.mpc_steps, 1);
  EXPECT_EQ(r.mpc_failures, 0);
  EXPECT_LT(r.max_torque_ratio, 1.0 + 1e-12);
  for (const ControlSample& c : r.control) ASSERT_TRUE(c.q.allFinite() && c.tau.allFinite()) << c.t;
}

// The robot and MPC threads on one CPU, the camera, tracker and localizer on another (where the
// machine has two); the MPC thread gets SCHED_FIFO exactly when the process may have it.
TEST(ServoRuntime, PinsItsThreadsAndReportsTheMpcsPriority) {
  const std::vector<int> cpus = currentThreadCpus();
  ASSERT_FALSE(cpus.empty());
  bool may_be_realtime = false;
  std::thread([&] { may_be_realtime = setRealtimePriority(70); }).join();
  Rig rig;
  rig.config.control_cpus = {cpus.back()};
  rig.config.perception_cpus = {cpus.front()};
  rig.config.mpc_priority = 70;
  const ServoRuntimeResult r = rig.run(rig.robot, rig.camera, 1.0);
  ASSERT_TRUE(r.error.empty()) << r.error;
  EXPECT_TRUE(r.pinned);
  EXPECT_EQ(r.mpc_realtime, may_be_realtime);
  EXPECT_GE(r.mpc_steps, 1);
  // A CPU the machine does not have: the run goes on unpinned and says so.
  Rig other;
  other.config.control_cpus = {1000};
  other.config.mpc_priority = 0;
  const ServoRuntimeResult unpinned = other.run(other.robot, other.camera, 0.3);
  ASSERT_TRUE(unpinned.error.empty()) << unpinned.error;
  EXPECT_FALSE(unpinned.pinned);
  EXPECT_FALSE(unpinned.mpc_realtime);
}

TEST(ServoRuntime, LateDriverAndStalledCameraGoToTheSafeHoldAndBackWithoutBlocking) {
  Rig rig;
  rig.config.estimate_timeout = 0.25;
  rig.config.controller.startup_blend = 0.2;
#ifdef POSESERVO_UNDER_SANITIZER
  // On a loaded, instrumented build the first localization lands later, and after the stall the
  // tracker catches up later (a TSan run under ctest -j2 had no MPC period 1.0-1.6 s after it).
  const double shift = 1.0, recovery = 2.6;
#else
  const double shift = 0.0, recovery = 1.6;
#endif
  const double stall = 1.6 + shift;
  LateDriver driver(rig.robot, 0.6, 0.03);
  FaultyCamera camera(rig.camera, stall, stall + 0.5, 5);
  const ServoRuntimeResult r = rig.run(driver, camera, stall + recovery);
  ASSERT_TRUE(r.error.empty()) << r.error;
  EXPECT_GE(r.missed_deadlines, 5);
  EXPECT_EQ(r.frames_out_of_order, 1);
  // The stall: the estimate ages past 0.25 s, so the arm holds; after it the MPC takes over again.
  bool held_in_stall = false, mpc_before = false, mpc_after = false;
  std::string modes;  // the mode changes, for a failure's message
  for (std::size_t i = 0; i < r.control.size(); ++i) {
    const ControlSample& c = r.control[i];
    if (i == 0 || c.mode != r.control[i - 1].mode)
      modes += " " + std::to_string(int(c.mode)) + "@" + std::to_string(c.t);
    if (c.t > stall + 0.3 && c.t < stall + 0.5 && c.mode == TorqueLaw::Mode::safe_hold) held_in_stall = true;
    if (c.t < stall && c.mode == TorqueLaw::Mode::mpc) mpc_before = true;
    if (c.t > stall + 1.0 && c.mode == TorqueLaw::Mode::mpc) mpc_after = true;
  }
  EXPECT_TRUE(mpc_before);
  EXPECT_TRUE(held_in_stall);
  EXPECT_TRUE(mpc_after) << "mode (0 startup, 1 mpc, 2 hold) changes:" << modes << "; " << r.perception.size()
                         << " perception samples, the last at "
                         << (r.perception.empty() ? -1.0 : r.perception.back().t_capture);
  EXPECT_GE(r.stale_estimate_ticks, 50);
  // The callback never waited for the stalled camera or the slow threads.
  const float slowest = *std::max_element(r.callback_seconds.begin(), r.callback_seconds.end());
#ifdef POSESERVO_UNDER_SANITIZER
  EXPECT_LT(slowest, 0.05f);  // sanitizers slow every call ~10x
#else
  EXPECT_LT(slowest, 0.005f);
#endif
}

TEST(ServoRuntime, StopFromAnotherThreadEndsTheRunAndKeepsTheLogs) {
  Rig rig;
  rig.config.duration = 0;  // until stopped
  ServoRuntime runtime(rig.model, rig.q0, rig.scene.X_OC0(), rig.robot, rig.camera, rig.scene.localizer(),
                       rig.scene.viewModels(), rig.config);
  runtime.start();
  while (runtime.robotTime() < 0.3) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  runtime.stop();
  const ServoRuntimeResult r = runtime.wait();
  EXPECT_TRUE(r.stopped);
  EXPECT_GE(r.ticks, 300);
  EXPECT_EQ(r.control.size(), std::size_t((r.ticks + 9) / 10));
}

TEST(ServoRuntime, RejectsAModelThatDoesNotMatchTheRobot) {
  Rig rig;
  EXPECT_THROW(ServoRuntime(rig.model, Eigen::VectorXd::Zero(3), rig.scene.X_OC0(), rig.robot, rig.camera,
                            rig.scene.localizer(), rig.scene.viewModels()),
               InvalidArgument);
}

}  // namespace
}  // namespace poseservo
