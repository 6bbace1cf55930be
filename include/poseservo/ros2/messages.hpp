#pragma once
/// ROS 2 messages as poseservo reads and writes them, without ROS and without DDS: views of
/// sensor_msgs/Image and CameraInfo, and the conversions between them and `RgbdFrame`,
/// `CameraIntrinsics` and poses (SE3d). The DDS transport (ros2/dds.hpp) fills the views from the wire;
/// everything that can be wrong with a sample is found here and named in a problem string (empty =
/// accepted), so a bad sample is a status, never a crash.
///
/// Conventions (REP 103/104/118, sensor_msgs):
/// - Image rows are `step` bytes apart, `data.size() == step * height`, `step >= width * bytes per
///   pixel`; is_bigendian describes multi-byte pixels.
/// - Colour: rgb8, bgr8 (also rgba8, bgra8, mono8). Depth: 16UC1 in mm (0 = no measurement),
///   32FC1 in m (0 or NaN = none). poseservo holds BGR colour and depth in metres (CV_32FC1).
/// - CameraInfo: K = [fx 0 cx; 0 fy cy; 0 0 1] row-major for the raw image, D its distortion
///   (plumb_bob: k1 k2 p1 p2 k3; rational_polynomial: k1 k2 p1 p2 k3 k4 k5 k6), P = [K' | t] for
///   the rectified image.
#include <array>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>

#include <opencv2/core.hpp>

#include "poseservo/core/camera.hpp"
#include "poseservo/core/se3.hpp"

namespace poseservo::ros2 {

/// The DDS topic of a ROS 2 topic name: "/camera/color/image_raw" and "camera/color/image_raw"
/// become "rt/camera/color/image_raw" (names are taken as absolute). Throws InvalidArgument naming
/// `what` and the name when it is not a ROS 2 name: tokens of letters, digits and '_' split by
/// single '/', not starting with a digit, no trailing '/'.
std::string ddsTopicName(std::string_view ros_name, std::string_view what);

/// builtin_interfaces/Time.
struct Stamp {
  std::int32_t sec = 0;
  std::uint32_t nanosec = 0;
};
double toSeconds(const Stamp& stamp);
/// Rounds to the nearest nanosecond (a round trip moves a time by at most 0.5 ns; times that are
/// whole nanoseconds and exact doubles, such as k / 32 s, come back bit for bit). Throws InvalidArgument for
/// a time that is not finite, negative or past 2^31 s.
Stamp toStamp(double seconds);

/// sensor_msgs/Image without the header's frame id; `data` is borrowed.
struct ImageView {
  Stamp stamp;
  std::uint32_t height = 0;
  std::uint32_t width = 0;
  std::string_view encoding;
  std::uint8_t is_bigendian = 0;
  std::uint32_t step = 0;
  std::span<const std::uint8_t> data;
};

/// Bytes per pixel of a supported encoding; 0 for one poseservo does not read.
int bytesPerPixel(std::string_view encoding);

/// Checks the layout (sizes, step, data length) and the encoding; "" when `image` can be read as
/// colour (`depth` false) or depth.
std::string checkImage(const ImageView& image, bool depth);

/// Colour image to CV_8UC3 BGR (a copy). Returns the problem, "" on success.
std::string decodeColor(const ImageView& image, cv::Mat& bgr);
/// Depth image to CV_32FC1 metres (a copy; 16UC1 millimetres are scaled, 0 stays 0).
std::string decodeDepth(const ImageView& image, cv::Mat& depth_m);

/// An image message's layout for a continuous OpenCV image: bgr8 for CV_8UC3, 32FC1 for CV_32FC1
/// (metres, bit for bit), 16UC1 for CV_16UC1 (millimetres). `data` points into `image`, which must
/// outlive the view. Throws InvalidArgument for another type or a non-continuous image.
ImageView viewOf(const cv::Mat& image, const Stamp& stamp);
/// Depth in metres (CV_32FC1) as 16UC1 millimetres, rounded; 0 for no measurement and for
/// depths beyond 65.535 m.
cv::Mat depthToMillimetres(const cv::Mat& depth_m);

/// sensor_msgs/CameraInfo (roi and binning kept to be checked).
struct CameraInfoView {
  Stamp stamp;
  std::uint32_t height = 0;
  std::uint32_t width = 0;
  std::string_view distortion_model;
  std::span<const double> d;
  std::array<double, 9> k{};
  std::array<double, 9> r{};
  std::array<double, 12> p{};
  std::uint32_t binning_x = 0;
  std::uint32_t binning_y = 0;
  std::array<std::uint32_t, 4> roi{};  ///< x_offset, y_offset, height, width (all 0 = full image)
};

/// What the camera model of poseservo makes of a CameraInfo.
struct CameraModelFromInfo {
  CameraIntrinsics intrinsics;  ///< the camera of the images poseservo sees
  /// The raw image's rational_polynomial coefficients (k1 k2 p1 p2 k3 k4 k5 k6) when k4..k6 are
  /// not all zero: the images must be undistorted to `intrinsics` (no distortion) first. Empty
  /// when the images are used as they come.
  std::array<double, 8> undistort_from{};
  bool needs_undistortion = false;
};

/// Reads the intrinsics from K and D (`rectified` false: the raw image) or from P without
/// distortion (`rectified` true: an image_rect topic). plumb_bob and rational_polynomial with
/// k4..k6 zero map onto the 5-coefficient model; rational_polynomial otherwise asks for
/// undistortion; "" and "none" with an empty D mean no distortion. Returns the problem naming the
/// field and its value ("" on success): unknown model, wrong D length, non-finite or
/// non-positive focal lengths, binning or a region of interest.
std::string cameraModelFromInfo(const CameraInfoView& info, bool rectified, CameraModelFromInfo& model);

/// The CameraInfo of a poseservo camera: plumb_bob, K, D, R = identity, P = [K | 0].
struct CameraInfoData {
  std::array<double, 9> k{};
  std::array<double, 9> r{};
  std::array<double, 12> p{};
  std::array<double, 5> d{};
};
CameraInfoData cameraInfoOf(const CameraIntrinsics& intrinsics);

/// geometry_msgs/Pose (and Transform): position and unit quaternion x, y, z, w.
struct PoseFields {
  std::array<double, 3> position{};
  std::array<double, 4> orientation{0, 0, 0, 1};  ///< x, y, z, w
};
PoseFields poseFields(const SE3d& X_AB);
/// Throws InvalidArgument when a field is not finite or the quaternion is far from unit (|q| not
/// within 1e-3 of 1); a nearly unit quaternion is normalised.
SE3d poseFromFields(const PoseFields& fields);

}  // namespace poseservo::ros2
