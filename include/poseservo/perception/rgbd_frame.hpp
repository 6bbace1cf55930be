#pragma once
/// One camera frame as perception sees it: a timestamp, a colour image and a depth image.
#include <string>

#include <opencv2/core.hpp>

#include "poseservo/core/camera.hpp"

namespace poseservo {

struct RgbdFrame {
  double time = 0.0;  ///< s, capture time
  cv::Mat color;      ///< CV_8UC3, BGR (OpenCV order); may be empty in depth-only use
  cv::Mat depth;      ///< CV_32FC1, metres along the optical axis; 0 or NaN = no measurement; may be empty
};

/// Throws InvalidArgument naming `what` when a non-empty image has the wrong type or a size other
/// than the camera's; `need_color` / `need_depth` also reject empty images.
void checkFrame(const RgbdFrame& frame, const PinholeCamerad& camera, bool need_color, bool need_depth,
                const std::string& what);

}  // namespace poseservo
