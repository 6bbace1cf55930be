// The simulated Panda and the closed loop in virtual time: the plant holds still on its own
// gravity torque and stops at joint limits; the servo settles after a step of the desired view
// within the torque limits; the watchdog holds the arm when the MPC stalls or the track is lost.
#include <cmath>

#include "poseservo/core/error.hpp"
#include "poseservo/robot/dynamics.hpp"
#include "poseservo/sim/panda_servo.hpp"
#include "support/robot_fixtures.hpp"

namespace poseservo {
namespace {

TEST(SimulatedPanda, HoldsStillOnItsGravityTorqueAndFallsWithout) {
  const robot::Modeld model = test::pandaModel();
  PlantConfig config;
  config.mass_scale = 1.1;
  SimulatedPanda plant(model, config, pandaReadyPose());
  robot::Datad data(plant.model());
  for (int k = 0; k < 500; ++k)
    plant.step(robot::computeGeneralizedGravity(plant.model(), data, plant.state().head(7)));
  EXPECT_LT((plant.state().head(7) - pandaReadyPose()).norm(), 1e-6);
  EXPECT_NEAR(plant.time(), 0.5, 1e-9);
  // The controller's model (masses 1/1.1 of the plant's) does not hold it: the model error is real.
  SimulatedPanda wrong(model, config, pandaReadyPose());
  robot::Datad nominal(model);
  for (int k = 0; k < 500; ++k)
    wrong.step(robot::computeGeneralizedGravity(model, nominal, wrong.state().head(7)));
  EXPECT_GT((wrong.state().head(7) - pandaReadyPose()).norm(), 1e-3);
  // No torque: it falls, but never through a joint limit.
  SimulatedPanda falling(model, config, pandaReadyPose());
  for (int k = 0; k < 2000; ++k) {
    falling.step(Eigen::VectorXd::Zero(7));
    const Eigen::VectorXd q = falling.state().head(7);
    ASSERT_TRUE((q.array() >= model.lower_position_limit.array()).all());
    ASSERT_TRUE((q.array() <= model.upper_position_limit.array()).all());
  }
  EXPECT_THROW(falling.step(Eigen::VectorXd::Constant(7, std::nan(""))), InvalidArgument);
  // Torques beyond the limits are saturated.
  falling.step(Eigen::VectorXd::Constant(7, 1e4));
  EXPECT_TRUE(falling.appliedTorque().isApprox(model.effort_limit));
}

TEST(ServoVirtual, SettlesAfterAStepOfTheDesiredViewWithinTorqueLimits) {
  const robot::Modeld model = test::pandaModel();
  ServoRunConfig config;
  config.duration = 3.0;
  config.target_step_deg = 10.0;
  const ServoRunResult r = runServoVirtual(model, config);
  EXPECT_LT(r.final_rotation_error, 1.0 * M_PI / 180.0);
  EXPECT_LT(r.final_position_error, 0.02);  // 2 % mass error: a small gravity sag remains
  EXPECT_GE(r.settling_time, 0.0);
  EXPECT_LT(r.settling_time, 2.5);
  EXPECT_LE(r.max_torque_ratio, 1.0 + 1e-12);
  EXPECT_EQ(r.watchdog_trips, 0);
  EXPECT_EQ(r.mpc_failures, 0);
  // Deterministic: the same run again gives the same samples.
  const ServoRunResult again = runServoVirtual(model, config);
  ASSERT_EQ(again.samples.size(), r.samples.size());
  EXPECT_EQ(again.samples.back().q, r.samples.back().q);
}

TEST(ServoVirtual, WatchdogHoldsTheArmWhenTheMpcStallsOrTheTrackIsLost) {
  const robot::Modeld model = test::pandaModel();
  ServoRunConfig clean_config;
  clean_config.duration = 3.0;
  clean_config.scene.object.motion = "drift";
  const ServoRunResult clean = runServoVirtual(model, clean_config);
  EXPECT_EQ(clean.watchdog_trips, 0);
  for (int fault = 0; fault < 2; ++fault) {
    ServoRunConfig config = clean_config;
    if (fault == 0) {
      config.mpc_stall_from = 1.0, config.mpc_stall_to = 1.4;
    } else {
      config.track_lost_from = 1.0, config.track_lost_to = 1.4;
    }
    const ServoRunResult r = runServoVirtual(model, config);
    EXPECT_EQ(r.watchdog_trips, 1) << fault;
    bool held = false;
    for (const ServoSample& s : r.samples) {
      if (s.t > 1.1 && s.t < 1.4) {
        held = held || s.mode == TorqueLaw::Mode::safe_hold;
        EXPECT_EQ(s.mode, TorqueLaw::Mode::safe_hold) << fault << " at " << s.t;
      }
      if (s.t > 1.6) {
        EXPECT_EQ(s.mode, TorqueLaw::Mode::mpc) << fault << " at " << s.t;
      }
      EXPECT_LE(s.max_torque_ratio, 1.0 + 1e-12);
    }
    EXPECT_TRUE(held) << fault;
    // Back on the drifting object: as close as without the fault.
    EXPECT_LT(r.final_position_error, clean.final_position_error + 0.005) << fault;
  }
}

TEST(ServoVirtual, ClosesTheLoopThroughTheCameraAndOltDeterministically) {
  const robot::Modeld model = test::pandaModel();
  ServoRunConfig config;
  config.scene.perception = true;
  config.scene.view_model.sphere_subdivisions = 2;  // 162 views: quick to build
  config.scene.view_model.image_size = 240;
  config.duration = 2.5;
  config.target_step_deg = 10.0;
  config.target_step_time = 0.5;  // after the first localization (0.25 s) has landed
  const ServoRunResult r = runServoVirtual(model, config);
  EXPECT_EQ(r.frames, 76);      // 30 Hz over 2.5 s, both ends
  EXPECT_LE(r.lost_frames, 9);  // before the first localization lands
  EXPECT_LT(r.samples.back().estimate_error, 0.005);
  EXPECT_LT(r.final_rotation_error, 1.5 * M_PI / 180.0);
  EXPECT_LT(r.final_position_error, 0.025);
  EXPECT_LE(r.max_torque_ratio, 1.0 + 1e-12);
  EXPECT_EQ(r.watchdog_trips, 0);
  // The same run gives the same arm motion (rendering, tracking and OLT included).
  config.duration = 0.8;
  const ServoRunResult a = runServoVirtual(model, config), b = runServoVirtual(model, config);
  ASSERT_EQ(a.samples.size(), b.samples.size());
  EXPECT_EQ(a.samples.back().q, b.samples.back().q);
  EXPECT_EQ(a.samples.back().estimate_error, b.samples.back().estimate_error);
}

/// The camera error's maximum over [from, duration] of a run.
double maxPositionError(const ServoRunResult& r, double from) {
  double worst = 0;
  for (const ServoSample& s : r.samples)
    if (s.t >= from) worst = std::max(worst, s.position_error);
  return worst;
}

TEST(ServoVirtual, FollowsAnObjectAtConstantVelocityWithoutLag) {
  const robot::Modeld model = test::pandaModel();
  ServoRunConfig config;
  config.duration = 5.0;
  config.scene.object.motion = "linear", config.scene.object.amplitude = 0.1;
  config.scene.object.period = 5.0;  // 2 cm/s along base x
  const ServoRunResult r = runServoVirtual(model, config);
  EXPECT_LT(maxPositionError(r, 3.0), 0.002) << r.position_error_median;
  EXPECT_EQ(r.watchdog_trips, 0);
  // Without the prediction and the integral the arm trails the object by centimetres.
  config.target.motion.predict = false, config.target.integral.gain = 0.0;
  const ServoRunResult lagging = runServoVirtual(model, config);
  EXPECT_GT(lagging.position_error_median, 0.01);
}

// The MPC at 500 Hz on the same 10 ms knots follows the object as closely as at 100 Hz (its warm
// start shifts one knot every fifth step; shifting a knot every step, as before, passes as well:
// the step's iteration corrects the guess).
TEST(ServoVirtual, FollowsAtFiveHundredHertzAsAtOneHundred) {
  const robot::Modeld model = test::pandaModel();
  ServoRunConfig config;
  config.duration = 5.0;
  config.scene.object.motion = "linear", config.scene.object.amplitude = 0.1;
  config.scene.object.period = 5.0;
  const ServoRunResult at100 = runServoVirtual(model, config);
  config.controller.mpc_rate = 500.0;
  const ServoRunResult at500 = runServoVirtual(model, config);
  EXPECT_EQ(at500.mpc_failures, 0);
  EXPECT_EQ(at500.watchdog_trips, 0);
  EXPECT_LT(maxPositionError(at500, 3.0), 0.002) << at500.position_error_median;
  EXPECT_LT(at500.position_error_median, at100.position_error_median + 0.0005)
      << "100 Hz: " << at100.position_error_median;
  EXPECT_LE(at500.max_torque_ratio, 1.0 + 1e-12);
}

TEST(ServoVirtual, RejectsAConstantTorqueDisturbance) {
  const robot::Modeld model = test::pandaModel();
  ServoRunConfig config;
  config.duration = 7.0;
  config.scene.object.motion = "still";
  // Only the disturbance differs from the controller's model (no mass error, no friction).
  config.plant.mass_scale = 1.0, config.plant.coulomb_friction = 0.0;
  config.plant.disturbance =
      (Eigen::VectorXd(7) << 0.15, -0.6, 0.15, 0.45, -0.15, 0.3, 0.1).finished();  // N m
  const ServoRunResult r = runServoVirtual(model, config);
  EXPECT_LT(maxPositionError(r, 5.0), 0.001);
  EXPECT_LT(r.final_rotation_error, 0.002);
  // The same disturbance without the integral: a steady offset.
  config.target.integral.gain = 0.0;
  EXPECT_GT(runServoVirtual(model, config).final_position_error, 0.01);
  config.plant.disturbance = Eigen::VectorXd::Zero(3);
  EXPECT_THROW(runServoVirtual(model, config), InvalidArgument);
}

}  // namespace
}  // namespace poseservo
