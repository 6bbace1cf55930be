#include "poseservo/render/sensor.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>

#include <opencv2/imgproc.hpp>

#include "poseservo/core/config.hpp"
#include "poseservo/core/error.hpp"

namespace poseservo {

void readConfig(ConfigMap& map, ColorSensorConfig& c) {
  map.field("exposure", c.exposure, Range::closed(0, 1000))
      .field("exposure_jitter", c.exposure_jitter, Range::closed(0, 0.9))
      .field("white_balance", c.white_balance, Range::closed(0, 10))
      .field("gamma", c.gamma, Range::positive(10))
      .field("noise_stddev", c.noise_stddev, Range::closed(0, 255))
      .field("blur_samples", c.blur_samples, Range::closed(1, 1024))
      .field("shutter_fraction", c.shutter_fraction, Range::unit());
}

void readConfig(ConfigMap& map, DepthSensorConfig& c) {
  map.field("noise_base", c.noise_base, Range::atLeast(0))
      .field("noise_quadratic", c.noise_quadratic, Range::atLeast(0))
      .field("discontinuity_threshold", c.discontinuity_threshold, Range::atLeast(0))
      .field("discontinuity_dropout", c.discontinuity_dropout, Range::unit())
      .field("grazing_angle_deg", c.grazing_angle_deg, Range::closed(0, 90))
      .field("random_dropout", c.random_dropout, Range::unit())
      .field("quantization", c.quantization, Range::atLeast(0))
      .field("min_depth", c.min_depth, Range::atLeast(0))
      .field("max_depth", c.max_depth, Range::positive(1000));
}

namespace {

// Portable normal and uniform numbers (the std distributions differ between standard libraries).
struct Noise {
  std::mt19937_64 engine;
  explicit Noise(std::uint64_t seed) : engine(seed) {}
  double uniform() { return double(engine() >> 11) * (1.0 / 9007199254740992.0); }
  double normal() {
    // Box-Muller gives two independent values per pair of uniforms: keep the second for next time.
    if (has_spare) {
      has_spare = false;
      return spare;
    }
    const double u1 = 1.0 - uniform(), u2 = uniform();  // 1 - u keeps the logarithm finite
    const double r = std::sqrt(-2.0 * std::log(u1)), angle = 2.0 * std::numbers::pi * u2;
    spare = r * std::sin(angle);
    has_spare = true;
    return r * std::cos(angle);
  }
  double spare = 0.0;
  bool has_spare = false;
};

}  // namespace

void applyColorSensor(cv::Mat& bgr, const ColorSensorConfig& c, std::uint64_t seed) {
  require(bgr.type() == CV_8UC3, "applyColorSensor: expected a CV_8UC3 image");
  require(c.exposure > 0.0 && c.gamma > 0.0 && c.noise_stddev >= 0.0,
          "applyColorSensor: exposure and gamma must be ", "positive and noise_stddev >= 0");
  require(c.exposure_jitter >= 0.0 && c.exposure_jitter < 1.0,
          "applyColorSensor: exposure_jitter must be in [0, 1), got ", c.exposure_jitter);
  require(c.white_balance[0] >= 0 && c.white_balance[1] >= 0 && c.white_balance[2] >= 0,
          "applyColorSensor: white_balance needs gains >= 0");
  Noise noise(seed);
  // Drawn only when the jitter is on, so that images without it keep their pixels.
  const double jitter = c.exposure_jitter > 0.0 ? c.exposure_jitter * (2.0 * noise.uniform() - 1.0) : 0.0;
  uchar lut[3][256];  // per channel in B, G, R order
  for (int channel = 0; channel < 3; ++channel) {
    const double gain = c.exposure * (1.0 + jitter) * c.white_balance[std::size_t(2 - channel)];
    for (int i = 0; i < 256; ++i)
      lut[channel][i] =
          cv::saturate_cast<uchar>(255.0 * std::pow(std::min(1.0, gain * i / 255.0), 1.0 / c.gamma));
  }
  for (int y = 0; y < bgr.rows; ++y) {
    auto* row = bgr.ptr<uchar>(y);
    for (int k = 0; k < 3 * bgr.cols; ++k) {
      const double value =
          lut[k % 3][row[k]] + (c.noise_stddev > 0.0 ? c.noise_stddev * noise.normal() : 0.0);
      row[k] = cv::saturate_cast<uchar>(value);
    }
  }
}

void applyDepthSensor(cv::Mat& depth, const cv::Mat& normals_C, const PinholeCamera<double>& camera,
                      const DepthSensorConfig& c, std::uint64_t seed) {
  require(depth.type() == CV_32F, "applyDepthSensor: expected a CV_32F depth image");
  camera.checkImageSize(depth.cols, depth.rows, "applyDepthSensor: depth");
  require(normals_C.empty() || (normals_C.type() == CV_32FC3 && normals_C.size() == depth.size()),
          "applyDepthSensor: normals must be CV_32FC3 of the depth image's size");
  require(c.noise_base >= 0.0 && c.noise_quadratic >= 0.0 && c.quantization >= 0.0,
          "applyDepthSensor: noise and ", "quantization must be >= 0");
  Noise noise(seed);
  const cv::Mat clean = depth.clone();
  const double cos_grazing = std::cos(c.grazing_angle_deg * std::numbers::pi / 180.0);
  const int w = depth.cols, h = depth.rows;
  for (int y = 0; y < h; ++y) {
    const float* in = clean.ptr<float>(y);
    float* out = depth.ptr<float>(y);
    for (int x = 0; x < w; ++x) {
      const double z = in[x];
      if (!(z > 0.0)) {
        out[x] = 0.f;
        continue;
      }
      // Edges: a neighbour much nearer or farther, or no surface at all.
      bool edge = false;
      const int nx[4] = {x - 1, x + 1, x, x}, ny[4] = {y, y, y - 1, y + 1};
      for (int k = 0; k < 4 && !edge; ++k) {
        if (nx[k] < 0 || nx[k] >= w || ny[k] < 0 || ny[k] >= h) continue;
        const float zn = clean.at<float>(ny[k], nx[k]);
        edge = !(zn > 0.f) || std::abs(double(zn) - z) > c.discontinuity_threshold;
      }
      bool drop = noise.uniform() < c.random_dropout;
      if (edge && noise.uniform() < c.discontinuity_dropout) drop = true;
      if (!normals_C.empty()) {
        const cv::Vec3f n = normals_C.at<cv::Vec3f>(y, x);
        const Eigen::Vector3d ray = camera.unproject(Eigen::Vector2d(x, y), 1.0).normalized();
        if (std::abs(ray.dot(Eigen::Vector3d(n[0], n[1], n[2]))) < cos_grazing) drop = true;
      }
      double value = z + (c.noise_base + c.noise_quadratic * z * z) * noise.normal();
      if (drop || value < c.min_depth || value > c.max_depth) {
        out[x] = 0.f;
        continue;
      }
      if (c.quantization > 0.0) value = std::round(value / c.quantization) * c.quantization;
      out[x] = float(value);
    }
  }
}

cv::Mat imageMotion(const cv::Mat& depth, const cv::Mat& instances, const PinholeCamera<double>& camera,
                    const std::vector<SE3d>& X_C0C) {
  require(depth.type() == CV_32F, "imageMotion: expected a CV_32F depth image");
  require(instances.empty() || (instances.type() == CV_16U && instances.size() == depth.size()),
          "imageMotion: instances must be CV_16U of the depth image's size");
  require(!X_C0C.empty(), "imageMotion: need at least the motion of label 0");
  cv::Mat motion(depth.size(), CV_32FC2, cv::Scalar::all(0));
  for (int y = 0; y < depth.rows; ++y)
    for (int x = 0; x < depth.cols; ++x) {
      const float z = depth.at<float>(y, x);
      if (!(z > 0.f)) continue;
      const std::size_t label = instances.empty() ? 0 : instances.at<std::uint16_t>(y, x);
      const SE3d& X = X_C0C[label < X_C0C.size() ? label : 0];
      const Eigen::Vector2d pixel(x, y);
      const Eigen::Vector3d p0 = X * camera.unproject(pixel, z);
      if (p0.z() <= 1e-6) continue;
      const Eigen::Vector2d d = camera.project(p0) - pixel;
      motion.at<cv::Vec2f>(y, x) = cv::Vec2f(float(d.x()), float(d.y()));
    }
  return motion;
}

cv::Mat motionBlur(const cv::Mat& bgr, const cv::Mat& motion, int samples) {
  require(bgr.type() == CV_8UC3, "motionBlur: expected a CV_8UC3 image");
  require(motion.type() == CV_32FC2 && motion.size() == bgr.size(),
          "motionBlur: motion must be CV_32FC2 of the ", "image's size");
  if (samples <= 1) return bgr.clone();
  cv::Mat sum(bgr.size(), CV_32FC3, cv::Scalar::all(0)), map(bgr.size(), CV_32FC2), sample, sample_f;
  for (int k = 0; k < samples; ++k) {
    const float s = float(k) / float(samples - 1);  // 0: open-shutter position, 1: the pixel itself
    for (int y = 0; y < bgr.rows; ++y)
      for (int x = 0; x < bgr.cols; ++x) {
        const cv::Vec2f d = motion.at<cv::Vec2f>(y, x);
        map.at<cv::Vec2f>(y, x) = cv::Vec2f(float(x) + (1.f - s) * d[0], float(y) + (1.f - s) * d[1]);
      }
    cv::remap(bgr, sample, map, cv::noArray(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
    sample.convertTo(sample_f, CV_32FC3);
    sum += sample_f;
  }
  cv::Mat out;
  sum.convertTo(out, CV_8UC3, 1.0 / samples);
  return out;
}

}  // namespace poseservo
