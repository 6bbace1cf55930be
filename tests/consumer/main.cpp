// Uses a template (SE3), an explicitly instantiated class (PinholeCamera) and compiled code
// (config reading, errors) from the installed library.
#include <cmath>
#include <cstdlib>
#include <string>
#include <iostream>

#include <poseservo/core/camera.hpp>
#include <poseservo/core/config.hpp>
#include <poseservo/core/data_path.hpp>
#include <poseservo/core/se3.hpp>
#include <poseservo/robot/derivatives.hpp>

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
    std::cout << "config error as expected (" << e.what() << ")\n";
  }
  // The installed data/ (found through POSESERVO_DATA_DIR) and the robot algorithms.
  robot::BuildOptions options;
  options.locked_joints = {{"panda_finger_joint1", 0.0}, {"panda_finger_joint2", 0.0}};
  const std::string urdf = dataPath("panda.urdf");
  const char* installed = std::getenv("POSESERVO_DATA_DIR");
  if (!installed || urdf.rfind(installed, 0) != 0) {
    std::cerr << "panda.urdf was not found in the installed data directory: " << urdf << "\n";
    return 1;
  }
  const robot::Modeld panda = robot::buildModelFromUrdf(urdf, options);
  robot::Datad data(panda);
  const Eigen::VectorXd q = Eigen::VectorXd::Zero(panda.nq);
  const Eigen::VectorXd g = robot::computeGeneralizedGravity(panda, data, q);
  if (panda.nv != 7 || std::abs(g(0)) > 1e-9 || !(std::abs(g(1)) > 0.1)) {
    std::cerr << "unexpected Panda gravity: " << g.transpose() << "\n";
    return 1;
  }
  std::cout << "consumer OK, Panda gravity at zero: " << g.transpose() << "\n";
  return 0;
}
