#pragma once
// Random and edge-case inputs and finite-difference helpers for Lie-group tests.

#include <random>
#include <vector>

#include <Eigen/Core>

#include "poseservo/core/se3.hpp"

namespace poseservo::test {

inline std::mt19937& rng() {
  static std::mt19937 generator(20261214);
  return generator;
}

inline Eigen::Vector3d randomUnit() {
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::Vector3d v(n(rng()), n(rng()), n(rng()));
  return v.normalized();
}

/// Rotation vectors covering random angles and the delicate ones: 0, tiny, around the series
/// thresholds, and close to pi.
inline std::vector<Eigen::Vector3d> rotationVectorCases(int random_count = 40) {
  std::vector<Eigen::Vector3d> cases;
  const double pi = 3.14159265358979323846;
  for (double angle : {0.0, 1e-12, 1e-8, 1e-5, 9.99e-4, 1.001e-3, 0.0999, 0.1001, 0.2499, 0.2501,
                       0.4999, 0.5001, 1.0, 2.0, 3.0, pi - 1e-3, pi - 1e-6, pi - 1e-9}) {
    cases.push_back(angle * randomUnit());
  }
  cases.push_back(Eigen::Vector3d(pi - 1e-7, 0, 0));
  cases.push_back(Eigen::Vector3d(0, 0, -(pi - 1e-5)));
  std::uniform_real_distribution<double> a(0.0, pi);
  for (int i = 0; i < random_count; ++i) cases.push_back(a(rng()) * randomUnit());
  return cases;
}

inline std::vector<Eigen::Matrix<double, 6, 1>> twistCases(int random_count = 40) {
  std::vector<Eigen::Matrix<double, 6, 1>> cases;
  std::normal_distribution<double> n(0.0, 0.5);
  for (const auto& w : rotationVectorCases(random_count)) {
    Eigen::Matrix<double, 6, 1> xi;
    xi << n(rng()), n(rng()), n(rng()), w;
    cases.push_back(xi);
  }
  return cases;
}

}  // namespace poseservo::test
