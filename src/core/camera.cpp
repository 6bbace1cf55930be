#include "poseservo/core/camera.hpp"

#include "poseservo/core/config.hpp"

namespace poseservo {

template class PinholeCamera<double>;
template class PinholeCamera<float>;

void readConfig(ConfigMap& map, CameraIntrinsics& c) {
  map.field("width", c.width)
      .field("height", c.height)
      .field("fx", c.fx)
      .field("fy", c.fy)
      .field("cx", c.cx)
      .field("cy", c.cy)
      .field("distortion", c.distortion);
}

}  // namespace poseservo
