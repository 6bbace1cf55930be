#include "poseservo/core/camera.hpp"

#include "poseservo/core/config.hpp"

namespace poseservo {

template class PinholeCamera<double>;
template class PinholeCamera<float>;

void readConfig(ConfigMap& map, CameraIntrinsics& c) {
  map.field("width", c.width, Range::closed(1, 16384))
      .field("height", c.height, Range::closed(1, 16384))
      .field("fx", c.fx, Range::positive(1000000.0))
      .field("fy", c.fy, Range::positive(1000000.0))
      .field("cx", c.cx, Range::closed(-100000.0, 100000.0))
      .field("cy", c.cy, Range::closed(-100000.0, 100000.0))
      .field("distortion", c.distortion);
}

}  // namespace poseservo
