#pragma once
/// A colour camera through OpenCV's VideoCapture: a device (index, e.g. a USB webcam at /dev/video0)
/// or a video file, for the colour-only tracker. A device's frames are stamped with the driver's
/// capture time (CAP_PROP_POS_MSEC where the backend gives it, else the time the grab returned),
/// converted to the robot's clock by `clock_offset`; a file's with its position in the video.
/// The intrinsics come from the config (calibrate the camera: OpenCV's calibrateCamera) with the
/// image size the device delivers.
#include <atomic>
#include <memory>
#include <string>

#include "poseservo/runtime/camera_source.hpp"

namespace cv {
class VideoCapture;
}

namespace poseservo {

struct VideoCaptureCameraConfig {
  int device = -1;                ///< camera index; -1: open `file`
  std::string file;               ///< a video file (or any OpenCV capture URL)
  CameraIntrinsics intrinsics{};  ///< width/height checked against the frames
  double clock_offset = 0.0;      ///< s added to each stamp (device clock → robot clock)
  double file_fps = 0.0;          ///< > 0: pace a file at this rate (a file's own rate when 0 and pace_file)
  bool pace_file = true;          ///< play a file in real time (else as fast as asked)
  int backend = 0;  ///< OpenCV apiPreference: 0 = any (V4L2, GStreamer, FFmpeg...); e.g. cv::CAP_V4L2
};

class VideoCaptureCamera final : public CameraSource {
 public:
  /// Opens the device or file; throws InputError naming it when it cannot be opened or delivers
  /// frames of another size than the intrinsics.
  explicit VideoCaptureCamera(VideoCaptureCameraConfig config);
  ~VideoCaptureCamera() override;
  CameraIntrinsics intrinsics() const override { return config_.intrinsics; }
  bool hasDepth() const override { return false; }
  bool next(CameraFrame& frame) override;
  void stop() override { stop_.store(true); }

 private:
  VideoCaptureCameraConfig config_;
  std::unique_ptr<cv::VideoCapture> capture_;
  std::atomic<bool> stop_{false};
  double fps_ = 0.0;
  long index_ = 0;
  std::int64_t start_ns_ = -1;
  std::string name_;
};

}  // namespace poseservo
