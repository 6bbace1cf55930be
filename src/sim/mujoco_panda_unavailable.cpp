// MujocoPanda in a build without MuJoCo (libmujoco-dev was not found): it says so.
#include "poseservo/core/error.hpp"
#include "poseservo/sim/mujoco_panda.hpp"

namespace poseservo {

struct MujocoPanda::Impl {};

bool mujocoAvailable() { return false; }

MujocoPanda::MujocoPanda(const robot::Modeld&, const PlantConfig&, const Eigen::VectorXd&,
                         const PlantWorld&) {
  throw InputError({"", -1, "plant.engine"},
                   "'mujoco': this build of poseservo has no MuJoCo (install libmujoco-dev and build again)");
}
MujocoPanda::~MujocoPanda() = default;
void MujocoPanda::step(const Eigen::VectorXd&) {}
Eigen::VectorXd MujocoPanda::state() const { return {}; }
double MujocoPanda::time() const { return 0.0; }
void MujocoPanda::moveObject(const SE3d&) {}
SE3d MujocoPanda::objectPose() const { return {}; }
int MujocoPanda::contactCount() const { return 0; }
double MujocoPanda::lowestArmPoint() const { return 0.0; }

}  // namespace poseservo
