#include "poseservo/runtime/video_camera.hpp"

#include <chrono>
#include <cmath>
#include <thread>

#include <opencv2/videoio.hpp>

#include "poseservo/core/error.hpp"
#include "poseservo/core/stoppable_sleep.hpp"

namespace poseservo {

VideoCaptureCamera::VideoCaptureCamera(VideoCaptureCameraConfig config)
    : config_(std::move(config)), capture_(std::make_unique<cv::VideoCapture>()) {
  name_ = config_.device >= 0 ? "camera device " + std::to_string(config_.device) : config_.file;
  require(config_.device >= 0 || !config_.file.empty(), "VideoCaptureCamera: give a device index or a file");
  require(config_.intrinsics.width > 0 && config_.intrinsics.height > 0 && config_.intrinsics.fx > 0 &&
              config_.intrinsics.fy > 0,
          "VideoCaptureCamera: the intrinsics need a positive size and focal lengths");
  const bool opened = config_.device >= 0 ? capture_->open(config_.device, config_.backend)
                                          : capture_->open(config_.file, config_.backend);
  if (!opened) throw InputError({name_, -1, {}}, "cannot be opened by OpenCV's VideoCapture");
  if (config_.device >= 0) {
    capture_->set(cv::CAP_PROP_FRAME_WIDTH, config_.intrinsics.width);
    capture_->set(cv::CAP_PROP_FRAME_HEIGHT, config_.intrinsics.height);
  }
  fps_ = config_.file_fps > 0 ? config_.file_fps : capture_->get(cv::CAP_PROP_FPS);
  if (!(fps_ > 0 && fps_ < 10000)) fps_ = 30.0;
}

VideoCaptureCamera::~VideoCaptureCamera() = default;

bool VideoCaptureCamera::next(CameraFrame& frame) {
  if (stop_.load()) return false;
  auto rgbd = std::make_shared<RgbdFrame>();
  if (!capture_->read(rgbd->color) || rgbd->color.empty()) return false;  // end of the file or device gone
  const std::int64_t now = steadyNanoseconds();
  if (start_ns_ < 0) start_ns_ = now;
  if (rgbd->color.cols != config_.intrinsics.width || rgbd->color.rows != config_.intrinsics.height)
    throw InputError({name_, -1, {}}, "delivers " + std::to_string(rgbd->color.cols) + "x" +
                                          std::to_string(rgbd->color.rows) + " frames, the intrinsics say " +
                                          std::to_string(config_.intrinsics.width) + "x" +
                                          std::to_string(config_.intrinsics.height));
  if (rgbd->color.type() != CV_8UC3)
    throw InputError({name_, -1, {}}, "delivers frames that are not 8-bit BGR");
  double stamp;
  if (config_.device >= 0) {
    const double ms =
        capture_->get(cv::CAP_PROP_POS_MSEC);  // the driver's capture time where the backend has it
    stamp = ms > 0 ? 1e-3 * ms : 1e-9 * double(now - start_ns_);
  } else {
    stamp = double(index_) / fps_;
    if (config_.pace_file) {
      if (!sleepUntilOrStopped(start_ns_ + std::int64_t(1e9 * stamp), stop_)) return false;
    }
  }
  ++index_;
  rgbd->time = stamp + config_.clock_offset;
  frame.rgbd = std::move(rgbd);
  frame.ground_truth.clear();
  return true;
}

}  // namespace poseservo
