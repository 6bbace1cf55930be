// MujocoRenderer in a build without MuJoCo or EGL: it says so.
#include "poseservo/core/error.hpp"
#include "poseservo/sim/mujoco_camera.hpp"

namespace poseservo {

struct MujocoRenderer::Impl {};

MujocoRenderer::MujocoRenderer(const PinholeCamerad&, const std::vector<const TriangleMesh*>&,
                               const MujocoRendererConfig&, const BackgroundPlane*) {
  throw Error(
      "MujocoRenderer: this build of poseservo has no MuJoCo or no EGL (install libmujoco-dev and "
      "libegl-dev, and build again)");
}
MujocoRenderer::~MujocoRenderer() = default;
void MujocoRenderer::render(const SE3d&, const std::vector<SE3d>&, cv::Mat&, cv::Mat&) {}

}  // namespace poseservo
