#pragma once
/// The contract of a camera for the servo loop: it delivers `RgbdFrame`s stamped with the capture
/// time from the device (never the arrival time), on the robot's clock (`RobotState::time`). A
/// colour-only camera leaves depth empty (the tracker then runs on colour alone). Implementations:
/// `RenderedHandCamera` (sim/), `BopSceneCamera` (a recorded BOP scene folder) and
/// `VideoCaptureCamera` (OpenCV VideoCapture: a device index or a video file), both in runtime/.
#include <memory>
#include <vector>

#include "poseservo/core/camera.hpp"
#include "poseservo/perception/localizer.hpp"
#include "poseservo/perception/rgbd_frame.hpp"

namespace poseservo {

struct CameraFrame {
  std::shared_ptr<const RgbdFrame> rgbd;  ///< rgbd->time: capture time, s
  /// The true X_CO of each object when the source knows it (simulation, annotated recordings);
  /// empty for a real camera. Used for logging errors and by replaying localizers only.
  std::vector<Detection> ground_truth;
};

class CameraSource {
 public:
  virtual ~CameraSource() = default;
  /// The intrinsics of every frame (image size included).
  virtual CameraIntrinsics intrinsics() const = 0;
  virtual bool hasDepth() const = 0;
  /// Blocks until the next frame and fills `frame`; false when the stream has ended or stop()
  /// was called. May throw on a device error (the message names the device).
  virtual bool next(CameraFrame& frame) = 0;
  /// From any thread: a blocked or later next() returns false within ~0.1 s.
  virtual void stop() = 0;
};

}  // namespace poseservo
