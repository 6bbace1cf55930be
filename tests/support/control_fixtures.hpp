#pragma once
// Helpers for the control tests: finite differences in the tangent space of x and in u.

#include <functional>

#include <gtest/gtest.h>

#include "poseservo/control/action.hpp"
#include "poseservo/control/servo.hpp"
#include "poseservo/robot/kinematics.hpp"
#include "support/robot_fixtures.hpp"

namespace poseservo::test {

/// d f(x (+) dx) / d dx by central differences; `integrate(x, dx)` defines (+).
inline Eigen::MatrixXd tangentDifference(
    const std::function<Eigen::VectorXd(const Eigen::VectorXd&)>& f,
    const std::function<Eigen::VectorXd(const Eigen::VectorXd&, const Eigen::VectorXd&)>& integrate,
    const Eigen::VectorXd& x, int ndx, double h = 1e-6) {
  const Eigen::VectorXd f0 = f(x);
  Eigen::MatrixXd J(f0.size(), ndx);
  for (int i = 0; i < ndx; ++i) {
    const Eigen::VectorXd d = h * Eigen::VectorXd::Unit(ndx, i);
    J.col(i) = (f(integrate(x, d)) - f(integrate(x, -d))) / (2 * h);
  }
  return J;
}

inline Eigen::VectorXd plus(const Eigen::VectorXd& x, const Eigen::VectorXd& dx) { return x + dx; }

/// The servo OCP on the Panda at its ready pose.
class PandaServoFixture : public ::testing::Test {
 protected:
  robot::Modeld model = test::pandaModel();
  Eigen::VectorXd x_rest = [] {
    Eigen::VectorXd x = Eigen::VectorXd::Zero(14);
    x.head(7) << 0, -0.785, 0, -2.356, 0, 1.571, 0.785;
    return x;
  }();
  control::ServoConfig config{};
  SE3d cameraAt(const control::ServoProblem& servo, const Eigen::VectorXd& x) {
    robot::Datad data(servo.model());
    robot::forwardKinematics(servo.model(), data, x.head(7));
    return robot::updateFramePlacement(servo.model(), data, servo.cameraFrame());
  }
  /// The rest camera pose moved 5 cm and turned 10 degrees in its own frame.
  SE3d target(const control::ServoProblem& servo) {
    return cameraAt(servo, x_rest) *
           SE3d(SO3d::rotY(10.0 * 3.14159265358979 / 180), Eigen::Vector3d(0.05, 0.0, 0.03));
  }
};

}  // namespace poseservo::test
