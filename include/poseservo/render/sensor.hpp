#pragma once
/// Seeded models of an RGB-D sensor applied to rendered images: colour noise, exposure, gamma and
/// motion blur along the image-space motion; depth noise growing with distance squared, dropouts
/// at depth discontinuities and grazing angles, quantisation. Invalid depth is 0.
#include <array>
#include <cstdint>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "poseservo/core/camera.hpp"
#include "poseservo/core/se3.hpp"

namespace poseservo {

class ConfigMap;

/// Colour camera model; readConfig keys = field names.
struct ColorSensorConfig {
  double exposure = 1.0;  ///< gain on the rendered intensity
  /// Per frame the gain is exposure (1 + j u), u uniform in [-1, 1] (auto-exposure hunting).
  double exposure_jitter = 0.0;
  /// R, G, B gains on top of the exposure (a colour cast).
  std::array<double, 3> white_balance{1.0, 1.0, 1.0};
  double gamma = 1.0;             ///< out = 255 (gain in / 255)^(1 / gamma)
  double noise_stddev = 2.0;      ///< Gaussian noise per channel, 8-bit levels
  int blur_samples = 8;           ///< samples along the motion (<= 1: no blur)
  double shutter_fraction = 0.5;  ///< exposure time / frame period: part of the frame's motion smeared
};
void readConfig(ConfigMap& map, ColorSensorConfig& config);

/// Depth camera model (structured light / time of flight alike); readConfig keys = field names.
struct DepthSensorConfig {
  double noise_base = 0.0005;             ///< m, standard deviation at zero distance
  double noise_quadratic = 0.0015;        ///< m / m^2: sigma(z) = noise_base + noise_quadratic z^2
  double discontinuity_threshold = 0.02;  ///< m, depth jump to a 4-neighbour that marks an edge
  double discontinuity_dropout = 0.6;     ///< probability that an edge pixel reads 0
  double grazing_angle_deg = 78.0;        ///< surfaces seen more obliquely read 0
  double random_dropout = 0.002;          ///< probability that any pixel reads 0
  double quantization = 0.0001;           ///< m, depth step (0.1 mm as BOP's YCB-V PNGs); 0: none
  double min_depth = 0.1;                 ///< m, closer reads 0
  double max_depth = 6.0;                 ///< m, farther reads 0
};
void readConfig(ConfigMap& map, DepthSensorConfig& config);

/// Applies exposure (with its per-frame jitter drawn from `seed`), white balance, gamma, then noise
/// to a CV_8UC3 image in place. Same seed, same pixels.
void applyColorSensor(cv::Mat& bgr, const ColorSensorConfig& config, std::uint64_t seed);

/// Applies dropouts, noise, range limits and quantisation to a CV_32F depth image (metres) in
/// place. `normals_C` (CV_32FC3, camera frame) enables the grazing-angle dropout; may be empty.
void applyDepthSensor(cv::Mat& depth, const cv::Mat& normals_C, const PinholeCamera<double>& camera,
                      const DepthSensorConfig& config, std::uint64_t seed);

/// Image-space motion (CV_32FC2, pixels) of every rendered surface point during the exposure:
/// pixel of label l (the instance image value; 0 = background and plane) moves from
/// project(X_C0C[l] * p_C) to its current pixel, where X_C0C[l] maps a point of that surface from
/// the camera frame at shutter close to the one at shutter open. Labels past the list, and pixels
/// without depth, use X_C0C[0].
cv::Mat imageMotion(const cv::Mat& depth, const cv::Mat& instances, const PinholeCamera<double>& camera,
                    const std::vector<SE3d>& X_C0C);

/// Averages `samples` copies of the image taken along each pixel's motion (from the open-shutter
/// position to the pixel itself): blur along the image-space motion.
cv::Mat motionBlur(const cv::Mat& bgr, const cv::Mat& motion, int samples);

}  // namespace poseservo
