#pragma once
// Helpers for the control tests: finite differences in the tangent space of x and in u.

#include <functional>

#include "poseservo/control/action.hpp"
#include "support/robot_fixtures.hpp"

namespace poseservo::test {

/// d f(x (+) dx) / d dx by central differences; `integrate(x, dx)` defines (+).
inline Eigen::MatrixXd tangentDifference(const std::function<Eigen::VectorXd(const Eigen::VectorXd&)>& f,
                                         const std::function<Eigen::VectorXd(const Eigen::VectorXd&,
                                                                             const Eigen::VectorXd&)>& integrate,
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

}  // namespace poseservo::test
