// Uses a template (SE3), an explicitly instantiated class (PinholeCamera) and compiled code
// (config reading, errors) from the installed library.
#include <cmath>
#include <iostream>

#include <poseservo/core/camera.hpp>
#include <poseservo/core/config.hpp>
#include <poseservo/core/se3.hpp>

int main() {
  using namespace poseservo;
  const SE3d X_CO(SO3d::rotZ(0.3), Eigen::Vector3d(0.05, -0.02, 0.8));
  const auto intrinsics = loadConfigFromString<CameraIntrinsics>("fx: 500\nfy: 500\n");
  const PinholeCamerad camera(intrinsics);
  const Eigen::Vector2d uv = camera.project(X_CO * Eigen::Vector3d::Zero());
  const double expected_u = 319.5 + 500 * 0.05 / 0.8;
  if (std::abs(uv.x() - expected_u) > 1e-9) {
    std::cerr << "wrong projection: " << uv.transpose() << "\n";
    return 1;
  }
  try {
    loadConfigFromString<CameraIntrinsics>("fxx: 1\n", "consumer.yaml");
    return 1;
  } catch (const InputError& e) {
    std::cout << "consumer OK (" << e.what() << ")\n";
  }
  return 0;
}
