#pragma once
/// Pinhole camera with OpenCV intrinsics and optional OpenCV distortion (k1, k2, p1, p2, k3).
/// Camera optical frame C: x right, y down, z forward. Pixel (0, 0) is the centre of the top-left
/// pixel, as in OpenCV.

#include <array>
#include <string>

#include <Eigen/Core>

namespace poseservo {

class ConfigMap;

/// Plain intrinsics record (what a calibration file or BOP's cam_K holds).
struct CameraIntrinsics {
  int width = 640;
  int height = 480;
  double fx = 600.0;
  double fy = 600.0;
  double cx = 319.5;
  double cy = 239.5;
  /// OpenCV order: k1, k2, p1, p2, k3. All zero = no distortion.
  std::array<double, 5> distortion{};
};

/// YAML keys: width, height, fx, fy, cx, cy, distortion ([k1, k2, p1, p2, k3]).
void readConfig(ConfigMap& map, CameraIntrinsics& intrinsics);

template <class Scalar_>
class PinholeCamera {
 public:
  using Scalar = Scalar_;
  using Vector2 = Eigen::Matrix<Scalar, 2, 1>;
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  using Matrix3 = Eigen::Matrix<Scalar, 3, 3>;
  using Matrix2 = Eigen::Matrix<Scalar, 2, 2>;
  using Matrix23 = Eigen::Matrix<Scalar, 2, 3>;

  /// Validates: width, height > 0; fx, fy > 0 and finite; cx, cy, distortion finite.
  /// Throws InvalidArgument naming the bad field.
  explicit PinholeCamera(const CameraIntrinsics& intrinsics);
  /// From a 3x3 camera matrix K = [fx 0 cx; 0 fy cy; 0 0 1].
  static PinholeCamera fromK(const Matrix3& K, int width, int height,
                             const std::array<double, 5>& distortion = {});

  /// Pixel of a point p_C in the camera frame. Precondition: p_C.z() > 0.
  Vector2 project(const Vector3& p_C) const;
  /// Pixel and its 2x3 Jacobian d(pixel)/d(p_C). Precondition: p_C.z() > 0.
  Vector2 project(const Vector3& p_C, Matrix23* jacobian) const;
  /// Projects if p_C is in front of the camera (z > min_depth); returns false otherwise.
  bool tryProject(const Vector3& p_C, Vector2& pixel, Scalar min_depth = Scalar(1e-6)) const;

  /// The point at depth z (along the optical axis) seen at `pixel`. Inverts distortion.
  Vector3 unproject(const Vector2& pixel, Scalar depth) const;
  /// Undistorted normalised coordinates (x/z, y/z) of the ray through `pixel`.
  Vector2 normalizedRay(const Vector2& pixel) const;

  /// Applies the distortion model to normalised coordinates; optionally its 2x2 Jacobian.
  Vector2 distort(const Vector2& normalized, Matrix2* jacobian = nullptr) const;
  /// Inverts distort() by Newton iterations (converges for the usual lens models inside the image).
  Vector2 undistort(const Vector2& distorted) const;

  /// True if the pixel lies inside the image, at least `margin` pixels from the border.
  bool isInImage(const Vector2& pixel, Scalar margin = Scalar(0)) const;
  /// Throws InvalidArgument ("<what> is 320x240 but the camera is 640x480") on a size mismatch.
  void checkImageSize(int width, int height, const std::string& what) const;

  /// The camera for an image resampled by `factor` (0.5 = half resolution), pixel-centre exact.
  PinholeCamera scaled(Scalar factor) const;

  Matrix3 K() const;
  const CameraIntrinsics& intrinsics() const { return intrinsics_; }
  int width() const { return intrinsics_.width; }
  int height() const { return intrinsics_.height; }
  Scalar fx() const { return fx_; }
  Scalar fy() const { return fy_; }
  Scalar cx() const { return cx_; }
  Scalar cy() const { return cy_; }
  bool hasDistortion() const { return has_distortion_; }

 private:
  CameraIntrinsics intrinsics_;
  Scalar fx_, fy_, cx_, cy_;
  Scalar k1_, k2_, p1_, p2_, k3_;
  bool has_distortion_;
};

using PinholeCamerad = PinholeCamera<double>;

extern template class PinholeCamera<double>;
extern template class PinholeCamera<float>;

}  // namespace poseservo

#include "poseservo/core/camera.hxx"
