// The servo OCP's per-knot references: every knot's costs get their own pose, twist and
// joint-velocity reference; a target moving at constant velocity is followed more closely with
// them than with its current pose on every knot.
#include <cmath>
#include <cstdio>

#include <gtest/gtest.h>

#include "poseservo/control/riccati_feedback.hpp"
#include "poseservo/control/servo.hpp"
#include "poseservo/core/error.hpp"
#include "poseservo/robot/dynamics.hpp"
#include "support/control_fixtures.hpp"

namespace poseservo::control {
namespace {

using Eigen::VectorXd;
using PandaServo = test::PandaServoFixture;
using Twist = robot::Vector6<double>;

CostSum<double>& knotCosts(ActionModel<double>& m) {
  return static_cast<IntegratedActionModelEuler<double>&>(m).differential().costs();
}

TEST_F(PandaServo, EveryKnotGetsItsOwnPoseTwistAndJointVelocityReference) {
  config.velocity_weight = 2.0;
  ServoProblem servo(model, config, x_rest);
  const int T = servo.problem().T();
  const SE3d X0 = cameraAt(servo, x_rest);
  Twist V;
  V << 0.03, -0.01, 0.02, 0.0, 0.05, -0.1;  // m/s, rad/s in the camera's axes
  CameraReference reference;
  for (int k = 0; k <= T; ++k)
    reference.X_BC.push_back(X0 * SE3d::exp(V * (k * config.dt))), reference.V_C.push_back(V * (1.0 + k));
  const VectorXd q = x_rest.head(7);
  servo.setCameraReference(reference, &q);
  // The camera Jacobian at q maps each knot's joint-velocity reference to its twist.
  robot::Datad data(servo.model());
  robot::computeJointJacobians(servo.model(), data, q);
  Eigen::Matrix<double, 6, Eigen::Dynamic> J(6, 7);
  J.setZero();
  robot::frameJacobian(servo.model(), data, servo.cameraFrame(), robot::ReferenceFrame::local, J);
  for (int k = 0; k <= T; ++k) {
    CostSum<double>& costs = knotCosts(k < T ? servo.problem().running(k) : servo.problem().terminal());
    EXPECT_TRUE(costs.get<FramePlacementCost<double>>("camera_placement")
                    .reference()
                    .translation()
                    .isApprox(reference.X_BC[std::size_t(k)].translation(), 1e-12))
        << k;
    EXPECT_TRUE(costs.get<FrameVelocityCost<double>>("camera_velocity").reference().isApprox(V * (1.0 + k)));
    const VectorXd& x_ref = costs.get<StateCost<double>>("state_regularization").reference();
    EXPECT_TRUE(x_ref.head(7).isApprox(q));  // the posture reference stays the rest pose
    EXPECT_LT((J * x_ref.tail(7) - V * (1.0 + k)).norm(), 1e-3 * (1.0 + k) * V.norm()) << k;
  }
  EXPECT_TRUE(servo.cameraTarget().translation().isApprox(X0.translation()));
  // A still target: one pose, no twist, no joint velocity.
  servo.setCameraTarget(X0);
  EXPECT_EQ(
      knotCosts(servo.problem().running(5)).get<FrameVelocityCost<double>>("camera_velocity").reference(),
      Twist::Zero());
  // Counts other than 1 or T + 1, and non-finite entries, are refused.
  CameraReference two{{X0, X0}, {Twist::Zero()}};
  EXPECT_THROW(servo.setCameraReference(two), InvalidArgument);
  CameraReference bad{{X0}, {Twist::Constant(std::nan(""))}};
  EXPECT_THROW(servo.setCameraReference(bad), InvalidArgument);
  MpcController mpc(servo);
  EXPECT_EQ(mpc.step(Timestamp{}, x_rest, bad), MpcStatus::invalid_input);
  // Without the velocity term there is no such cost to update.
  config.velocity_weight = 0.0;
  ServoProblem plain(model, config, x_rest);
  EXPECT_THROW(knotCosts(plain.problem().running(0)).term("camera_velocity"), InvalidArgument);
  plain.setCameraReference(reference, &q);
}

class ServoFollowing : public test::PandaServoFixture {
 protected:
  /// The camera error after 1.5 s of MPC + Riccati feedback on the nominal arm following a target
  /// that moves at 4 cm/s along base x; per-knot references or the current pose on every knot.
  double followingError(bool per_knot);
};

double ServoFollowing::followingError(bool per_knot) {
  config.placement_weight = 100.0;  // the runtime's default (servoDefaults)
  ServoProblem servo(model, config, x_rest);
  MpcController mpc(servo, {}, 1);
  RiccatiFeedback<double> feedback(servo.model().effort_limit, std::chrono::milliseconds(50));
  const robot::Modeld& plant = servo.model();
  robot::Datad plant_data(plant);
  const SE3d X0 = cameraAt(servo, x_rest);
  const Eigen::Vector3d velocity(0.04, 0.0, 0.0);
  auto target = [&](double t) { return SE3d::fromTranslation(velocity * t) * X0; };
  VectorXd x = x_rest, tau(7);
  const int T = servo.problem().T();
  for (int ms = 0; ms < 1500; ++ms) {
    const double t = ms * 1e-3;
    if (ms % 10 == 0) {
      CameraReference reference = CameraReference::still(target(t));
      if (per_knot) {
        reference.X_BC.clear(), reference.V_C.clear();
        for (int k = 0; k <= T; ++k) {
          const SE3d X = target(t + k * config.dt);
          Twist V;
          V << X.rotationMatrix().transpose() * velocity, Eigen::Vector3d::Zero();
          reference.X_BC.push_back(X), reference.V_C.push_back(V);
        }
      }
      EXPECT_EQ(mpc.step(Timestamp::fromSeconds(t), x, reference), MpcStatus::ok);
    }
    feedback.evaluate(mpc.command(), x, Timestamp::fromSeconds(t), tau);
    const VectorXd a = robot::aba(plant, plant_data, x.head(7), x.tail(7),
                                  VectorXd(tau - plant.damping.cwiseProduct(x.tail(7))));
    x.tail(7) += 1e-3 * a;
    x.head(7) += 1e-3 * x.tail(7);
  }
  return (cameraAt(servo, x).translation() - target(1.5).translation()).norm();
}

TEST_F(ServoFollowing, PerKnotReferencesFollowAMovingTargetWithoutTheLag) {
  const double still = followingError(false);
  const double per_knot = followingError(true);
  // Holding the current pose over the horizon lags by centimetres at 4 cm/s.
  EXPECT_GT(still, 0.01) << still;
  EXPECT_LT(per_knot, 0.25 * still) << per_knot << " vs " << still;
  EXPECT_LT(per_knot, 0.0035) << per_knot << " (still: " << still << ")";
  std::printf("following at 4 cm/s: %.2f mm with per-knot references, %.2f mm without\n", 1000 * per_knot,
              1000 * still);
}

}  // namespace
}  // namespace poseservo::control
