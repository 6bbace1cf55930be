#include "poseservo/perception/tracker.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <optional>

#include <Eigen/Cholesky>

#include "poseservo/core/config.hpp"
#include "poseservo/core/error.hpp"

namespace poseservo {

namespace {
/// Lists read in pairs (one entry per scale or iteration) must be equally long and not empty;
/// the error points at the one the file gave (the second when it gave both).
void failUnlessSameLength(const ConfigMap& map, const char* first, std::size_t first_size, const char* second,
                          std::size_t second_size) {
  if (first_size == second_size && first_size > 0) return;
  map.fail(map.has(second) || !map.has(first) ? second : first,
           detail::concat(first, " has ", first_size, " entries and ", second, " ", second_size,
                          ": they need the same, non-zero number"));
}
}  // namespace

void readConfig(ConfigMap& map, RegionModalityConfig& c) {
  map.field("enabled", c.enabled)
      .field("histogram_bins", c.histogram_bins, Range::closed(2, 64))
      .field("histogram_learning_rate", c.histogram_learning_rate, Range::unit())
      .field("function_amplitude", c.function_amplitude, Range::positive(0.49))
      .field("function_slope", c.function_slope, Range::positive(100))
      .field("function_length", c.function_length, Range::closed(2, 64))
      .field("distribution_length", c.distribution_length, Range::closed(2, 64))
      .field("scales", c.scales, Range::closed(1, 32))
      .field("standard_deviations", c.standard_deviations, Range::positive(100))
      .field("min_continuous_distance", c.min_continuous_distance, Range::closed(0, 64))
      .field("max_pixels_per_segment", c.max_pixels_per_segment, Range::closed(1, 32))
      .field("histogram_line_length", c.histogram_line_length, Range::positive(1000))
      .field("occlusion_offset", c.occlusion_offset, Range::closed(0, 10));
  failUnlessSameLength(map, "scales", c.scales.size(), "standard_deviations", c.standard_deviations.size());
}

void readConfig(ConfigMap& map, DepthModalityConfig& c) {
  map.field("enabled", c.enabled)
      .field("considered_distances", c.considered_distances, Range::positive(10))
      .field("standard_deviations", c.standard_deviations, Range::positive(100))
      .field("stride", c.stride, Range::positive(1))
      .field("max_search_samples", c.max_search_samples, Range::closed(1, 1000))
      .field("occlusion_offset", c.occlusion_offset, Range::closed(0, 10));
  failUnlessSameLength(map, "considered_distances", c.considered_distances.size(), "standard_deviations",
                       c.standard_deviations.size());
}

void readConfig(ConfigMap& map, TrackQualityConfig& c) {
  map.field("depth_inlier_distance", c.depth_inlier_distance, Range::positive(1))
      .field("contour_inlier_distance", c.contour_inlier_distance, Range::positive(1000))
      .field("lost_threshold", c.lost_threshold, Range::unit())
      .field("learning_threshold", c.learning_threshold, Range::unit())
      .field("min_visible_fraction", c.min_visible_fraction, Range::unit());
}

void readConfig(ConfigMap& map, MotionPriorConfig& c) {
  map.field("velocity_factor", c.velocity_factor, Range::closed(0, 1.5))
      .field("max_gap", c.max_gap, Range::positive(3600))
      .field("min_motion_px", c.min_motion_px, Range::atLeast(0))
      .field("wide_search_px", c.wide_search_px, Range::atLeast(0))
      .field("wide_scale", c.wide_scale, Range::closed(1, 32))
      .field("wide_standard_deviation", c.wide_standard_deviation, Range::positive(100))
      .field("wide_considered_distance", c.wide_considered_distance, Range::positive(10))
      .field("wide_depth_standard_deviation", c.wide_depth_standard_deviation, Range::positive(100));
}

void readConfig(ConfigMap& map, TrackerConfig& c) {
  map.field("correspondence_iterations", c.correspondence_iterations, Range::closed(1, 100))
      .field("update_iterations", c.update_iterations, Range::closed(1, 100))
      .field("tikhonov_rotation", c.tikhonov_rotation, Range::atLeast(0))
      .field("tikhonov_translation", c.tikhonov_translation, Range::atLeast(0))
      .field("region", c.region)
      .field("depth", c.depth)
      .field("quality", c.quality)
      .field("motion", c.motion);
}

void checkFrame(const RgbdFrame& frame, const PinholeCamerad& camera, bool need_color, bool need_depth,
                const std::string& what) {
  require(!need_color || !frame.color.empty(), what, ": the colour image is empty");
  require(!need_depth || !frame.depth.empty(), what, ": the depth image is empty");
  if (!frame.color.empty()) {
    require(frame.color.type() == CV_8UC3, what, ": the colour image must be CV_8UC3 (BGR)");
    camera.checkImageSize(frame.color.cols, frame.color.rows, what + ": colour image");
  }
  if (!frame.depth.empty()) {
    require(frame.depth.type() == CV_32FC1, what, ": the depth image must be CV_32FC1 in metres");
    camera.checkImageSize(frame.depth.cols, frame.depth.rows, what + ": depth image");
  }
  require(std::isfinite(frame.time), what, ": the frame time is not finite");
}

namespace tracker_detail {

double contourDisplacement(const PinholeCamerad& camera, const SE3d& X_CO, const Eigen::Vector3d& p_O,
                           const Eigen::Vector2d& center, const Eigen::Vector2d& normal,
                           Eigen::Matrix<double, 6, 1>* jacobian) {
  const Eigen::Matrix3d& R = X_CO.rotationMatrix();
  Eigen::Matrix<double, 2, 3> Jp;
  const Eigen::Vector2d c = camera.project(R * p_O + X_CO.translation(), &Jp);
  if (jacobian) {
    // dp_C = R (v - p_O x w): d(delta) = a v + (p_O x a) w with a = normal^T Jp R.
    const Eigen::Vector3d a = (normal.transpose() * Jp * R).transpose();
    jacobian->head<3>() = a;
    jacobian->tail<3>() = p_O.cross(a);
  }
  return normal.dot(c - center);
}

double pointToPlaneResidual(const SE3d& X_CO, const Eigen::Vector3d& p_O, const Eigen::Vector3d& n_O,
                            const Eigen::Vector3d& q_C, Eigen::Matrix<double, 6, 1>* jacobian) {
  const Eigen::Matrix3d& R = X_CO.rotationMatrix();
  const Eigen::Vector3d r_C = R * p_O + X_CO.translation() - q_C;
  if (jacobian) {
    // The point moves by R (v - p_O x w) and the normal turns by -R (n_O x w).
    jacobian->head<3>() = n_O;
    jacobian->tail<3>() = p_O.cross(n_O) + n_O.cross(R.transpose() * r_C);
  }
  return (R * n_O).dot(r_C);
}

}  // namespace tracker_detail

namespace {

using Clock = std::chrono::steady_clock;
double msSince(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

using Vector6 = Eigen::Matrix<double, 6, 1>;
using Matrix6 = Eigen::Matrix<double, 6, 6>;

inline bool validDepth(float d) { return d > 0.f && d < 1e6f; }  // false for NaN too

// A correspondence line of the region modality, fixed during the update iterations.
struct Line {
  int point;               // contour point of the view
  Eigen::Vector2d center;  // px, projected contour point when the line was made
  Eigen::Vector2d normal;  // unit, image direction of the outward contour normal
  double mean;             // px along `normal`: expected contour location
  double weight;           // 1 / px^2
};

// A depth correspondence, fixed during the update iterations.
struct DepthPair {
  int point;
  Eigen::Vector3d q_C;  // measured point
  double weight;        // 1 / m^2
};

struct ObjectState {
  std::string name;
  std::shared_ptr<const ViewModel> model;
  SE3d X_CO;
  bool active = true;
  bool has_histograms = false;
  std::vector<float> hist_f, hist_b;  // normalised
  std::vector<float> posterior;       // per bin: p_f / (p_f + p_b)
  TrackedPose result;
  // Motion prior: the last two poses of frames that were not lost (count of them, at most 2).
  SE3d X_CO_last, X_CO_before;
  double time_last = 0, time_before = 0;
  int known_poses = 0;
  void rememberPose(const SE3d& X_CO_now, double time) {
    X_CO_before = X_CO_last, time_before = time_last;
    X_CO_last = X_CO_now, time_last = time;
    known_poses = std::min(known_poses + 1, 2);
  }
};

}  // namespace

struct Tracker::Impl {
  PinholeCamerad camera;
  TrackerConfig config;
  std::vector<ObjectState> objects;
  std::vector<TrackedPose> results;
  TrackerTiming timing;
  int bin_shift = 4, bins = 16;
  // Workspaces, reused across frames (this instance's thread only).
  std::vector<Line> lines;
  std::vector<DepthPair> pairs;
  std::vector<double> segments, distribution, step_f;
  std::vector<float> new_f, new_b;
  // Normalised ray coordinates per pixel column / row (undistorted cameras; an approximation for the
  // search only when there is distortion: the correspondence itself is unprojected exactly).
  std::vector<float> ray_x_, ray_y_;
  static constexpr int kMaxSearchSteps = 32;

  Impl(const PinholeCamerad& cam, const TrackerConfig& c) : camera(cam), config(c) {
    const auto& r = c.region;
    require(
        r.histogram_bins >= 2 && r.histogram_bins <= 64 && (r.histogram_bins & (r.histogram_bins - 1)) == 0,
        "TrackerConfig.region.histogram_bins must be a power of two in [2, 64], got ", r.histogram_bins);
    require(!r.scales.empty() && r.scales.size() == r.standard_deviations.size(),
            "TrackerConfig.region: scales and standard_deviations need the same, non-zero length");
    for (int s : r.scales) require(s >= 1 && s <= 32, "TrackerConfig.region.scales must be in [1, 32]");
    require(r.max_pixels_per_segment >= 1, "TrackerConfig.region.max_pixels_per_segment must be >= 1");
    require(r.function_length >= 2 && r.distribution_length >= 2,
            "TrackerConfig.region: function_length and distribution_length must be >= 2");
    require(r.histogram_learning_rate > 0 && r.histogram_learning_rate <= 1,
            "TrackerConfig.region.histogram_learning_rate must be in (0, 1]");
    const auto& d = c.depth;
    require(
        !d.considered_distances.empty() && d.considered_distances.size() == d.standard_deviations.size(),
        "TrackerConfig.depth: considered_distances and standard_deviations need the same, non-zero length");
    require(d.stride > 0 && d.max_search_samples >= 1,
            "TrackerConfig.depth: stride > 0 and max_search_samples >= 1");
    require(c.correspondence_iterations >= 1 && c.update_iterations >= 1,
            "TrackerConfig: correspondence_iterations and update_iterations must be >= 1");
    require(c.tikhonov_rotation >= 0 && c.tikhonov_translation >= 0,
            "TrackerConfig: Tikhonov weights must be >= 0");
    require(r.enabled || d.enabled, "TrackerConfig: enable the region or the depth modality (or both)");
    const auto& mp = c.motion;
    require(mp.velocity_factor >= 0 && mp.velocity_factor <= 1.5,
            "TrackerConfig.motion.velocity_factor must be in [0, 1.5], got ", mp.velocity_factor);
    require(mp.max_gap > 0 && mp.min_motion_px >= 0 && mp.wide_search_px >= 0 && mp.wide_scale >= 1 &&
                mp.wide_scale <= 32 && mp.wide_standard_deviation > 0 && mp.wide_considered_distance > 0 &&
                mp.wide_depth_standard_deviation > 0,
            "TrackerConfig.motion: max_gap, the wide standard deviations and distance must be > 0, "
            "min_motion_px and wide_search_px >= 0, wide_scale in [1, 32]");
    bins = r.histogram_bins;
    for (int u = 0; u < camera.width(); ++u) ray_x_.push_back(float((u - camera.cx()) / camera.fx()));
    for (int v = 0; v < camera.height(); ++v) ray_y_.push_back(float((v - camera.cy()) / camera.fy()));
    bin_shift = 8 - int(std::lround(std::log2(bins)));
    const int M = r.function_length + r.distribution_length - 1;
    segments.resize(std::size_t(M));
    distribution.resize(std::size_t(r.distribution_length));
    step_f.resize(std::size_t(r.function_length));
    for (int j = 0; j < r.function_length; ++j) {
      const double x = j - 0.5 * (r.function_length - 1);
      step_f[std::size_t(j)] = 0.5 - r.function_amplitude * std::tanh(x / (2.0 * r.function_slope));
    }
  }

  int bin(const cv::Vec3b& bgr) const {
    return ((bgr[2] >> bin_shift) * bins + (bgr[1] >> bin_shift)) * bins + (bgr[0] >> bin_shift);
  }

  const SparseView& viewOf(const ObjectState& o) const {
    const Eigen::Vector3d camera_in_O = -(o.X_CO.rotationMatrix().transpose() * o.X_CO.translation());
    if (!(camera_in_O.norm() > 1e-9)) return o.model->views().front();
    return o.model->views()[o.model->closestView(camera_in_O)];
  }

  // Measured depth just inside the contour (the smallest of three pixels), or 0.
  static float depthInside(const cv::Mat& depth, const Eigen::Vector2d& c, const Eigen::Vector2d& n) {
    float best = 0.f;
    for (int k = 1; k <= 3; ++k) {
      const int u = int(c.x() - k * n.x() + 0.5), v = int(c.y() - k * n.y() + 0.5);
      if (u < 0 || v < 0 || u >= depth.cols || v >= depth.rows) continue;
      const float d = depth.ptr<float>(v)[u];
      if (validDepth(d) && (best == 0.f || d < best)) best = d;
    }
    return best;
  }

  // Region correspondence lines at `scale` for the current pose; returns the number of contour
  // points that were inside the image and unoccluded.
  int makeLines(const ObjectState& o, const SparseView& view, const RgbdFrame& frame, int scale,
                double sigma) {
    const auto& r = config.region;
    const int F = r.function_length, D = r.distribution_length, M = F + D - 1;
    const double half_length = 0.5 * M * scale;
    const Eigen::Matrix3d R = o.X_CO.rotationMatrix();
    const Eigen::Vector3d& t = o.X_CO.translation();
    int usable = 0;
    lines.clear();
    for (int k = 0; k < int(view.contour.size()); ++k) {
      const ContourPoint& cp = view.contour[std::size_t(k)];
      const Eigen::Vector3d p_C = R * cp.p_O.cast<double>() + t;
      if (p_C.z() < 0.01) continue;
      Eigen::Matrix<double, 2, 3> J;
      const Eigen::Vector2d c = camera.project(p_C, &J);
      Eigen::Vector2d n = J * (R * cp.normal_O.cast<double>());
      const double n_norm = n.norm();
      if (!(n_norm > 1e-9)) continue;
      n /= n_norm;
      const Eigen::Vector2d a = c - (half_length + 1) * n, b = c + (half_length + 1) * n;
      if (!camera.isInImage(a) || !camera.isInImage(b)) continue;
      if (!frame.depth.empty()) {
        const float d = depthInside(frame.depth, c, n);
        if (d > 0.f && double(d) < p_C.z() - r.occlusion_offset) continue;
      }
      ++usable;
      const double px_per_m = camera.fx() / p_C.z();
      const double need = r.min_continuous_distance * scale;
      if (double(cp.foreground_distance) * px_per_m < need ||
          double(cp.background_distance) * px_per_m < need)
        continue;
      // Segment posteriors: product of pixel posteriors over each segment of `scale` pixels.
      // Pixel centres along the line, in float: (x, y) + s (nx, ny) rounded, s = t0, t0 + 1, ...
      const float t0 = float(-half_length + 0.5);
      const float x0 = float(c.x()) + 0.5f + t0 * float(n.x()), y0 = float(c.y()) + 0.5f + t0 * float(n.y());
      const float nx = float(n.x()), ny = float(n.y());
      const uchar* image = frame.color.data;
      const std::size_t step = frame.color.step[0];
      const float* posterior = o.posterior.data();
      // At coarse scales every `skip`-th pixel of a segment stands for its neighbours (the colour
      // image is the memory-bound part of tracking); its posterior counts `skip` times.
      const int skip = std::max(1, (scale + r.max_pixels_per_segment - 1) / r.max_pixels_per_segment);
      for (int m = 0; m < M; ++m) {
        float pf = 1.f, pb = 1.f;
        for (int i = 0; i < scale; i += skip) {
          const float sample = float(m * scale + i);
          const int u = int(x0 + sample * nx), v = int(y0 + sample * ny);
          const uchar* bgr = image + std::size_t(v) * step + 3 * std::size_t(u);
          const float p = posterior[((bgr[2] >> bin_shift) * bins + (bgr[1] >> bin_shift)) * bins +
                                    (bgr[0] >> bin_shift)];
          pf *= p, pb *= 1.f - p;
        }
        const float pf_read = pf, pb_read = pb;
        for (int repeat = 1; repeat < skip; ++repeat) pf *= pf_read, pb *= pb_read;
        segments[std::size_t(m)] = double(pf / (pf + pb));
      }
      // Distribution of the contour location over D candidates (products: 8 factors >= 0.07 each).
      double total = 0.0;
      for (int d = 0; d < D; ++d) {
        double p = 1.0;
        for (int j = 0; j < F; ++j) {
          const double ps = segments[std::size_t(d + j)], hf = step_f[std::size_t(j)];
          p *= hf * ps + (1.0 - hf) * (1.0 - ps);
        }
        distribution[std::size_t(d)] = p, total += p;
      }
      if (!(total > 0.0)) continue;
      double mean = 0.0, second = 0.0;
      for (int d = 0; d < D; ++d) {
        const double x = d - 0.5 * (D - 1), p = distribution[std::size_t(d)] / total;
        mean += p * x, second += p * x * x;
      }
      const double variance = std::max(0.0, second - mean * mean) + 1.0 / 12.0;
      lines.push_back({k, c, n, mean * scale, 1.0 / (sigma * sigma + variance * scale * scale)});
    }
    return usable;
  }

  void addLineTerms(const ObjectState& o, const SparseView& view, Matrix6& H, Vector6& g) const {
    const Eigen::Matrix3d R = o.X_CO.rotationMatrix();
    const Eigen::Vector3d& t = o.X_CO.translation();
    for (const Line& line : lines) {
      const Eigen::Vector3d p_O = view.contour[std::size_t(line.point)].p_O.cast<double>();
      if ((R * p_O + t).z() < 0.01) continue;
      Vector6 J;
      const double e =
          tracker_detail::contourDisplacement(camera, o.X_CO, p_O, line.center, line.normal, &J) - line.mean;
      H.noalias() += line.weight * J * J.transpose();
      g.noalias() -= line.weight * e * J;
    }
  }

  // Depth correspondences for the current pose; returns the number of front-facing points inside
  // the image with unoccluded measurements.
  int makePairs(const ObjectState& o, const SparseView& view, const RgbdFrame& frame, double radius,
                double sigma) {
    const auto& dc = config.depth;
    const Eigen::Matrix3d R = o.X_CO.rotationMatrix();
    const Eigen::Vector3d& t = o.X_CO.translation();
    const double fx = camera.fx(), fy = camera.fy(), cx = camera.cx(), cy = camera.cy();
    const bool distorted = camera.hasDistortion();
    const cv::Mat& depth = frame.depth;
    int usable = 0;
    pairs.clear();
    for (int k = 0; k < int(view.surface.size()); ++k) {
      const SurfacePoint& sp = view.surface[std::size_t(k)];
      const Eigen::Vector3d p_C = R * sp.p_O.cast<double>() + t;
      if (p_C.z() < 0.01 || (R * sp.normal_O.cast<double>()).dot(p_C) > 0.0) continue;
      const Eigen::Vector2d px = camera.project(p_C);
      const int u0 = int(px.x() + 0.5), v0 = int(px.y() + 0.5);
      if (px.x() < -0.5 || px.y() < -0.5 || u0 >= depth.cols || v0 >= depth.rows) continue;
      const float d0 = depth.ptr<float>(v0)[u0];
      if (validDepth(d0) && double(d0) < p_C.z() - dc.occlusion_offset) continue;
      ++usable;
      const double r_px = radius * fx / p_C.z();
      const double stride_px =
          std::max({1.0, dc.stride * fx / p_C.z(), 2.0 * r_px / std::max(1, dc.max_search_samples - 1)});
      const int steps = std::min(int(r_px / stride_px), kMaxSearchSteps);
      int offsets[2 * kMaxSearchSteps + 1];
      for (int i = -steps; i <= steps; ++i)
        offsets[i + steps] = i < 0 ? -int(-i * stride_px + 0.5) : int(i * stride_px + 0.5);
      float best = float(radius * radius);
      int best_u = -1, best_v = -1;
      const float px_x = float(p_C.x()), px_y = float(p_C.y()), px_z = float(p_C.z());
      for (int j = 0; j <= 2 * steps; ++j) {
        const int v = v0 + offsets[j];
        if (v < 0 || v >= depth.rows) continue;
        const float* row = depth.ptr<float>(v);
        const float ray_y = ray_y_[std::size_t(v)];
        for (int i = 0; i <= 2 * steps; ++i) {
          const int u = u0 + offsets[i];
          if (u < 0 || u >= depth.cols) continue;
          const float d = row[u];
          if (!validDepth(d)) continue;
          const float ex = ray_x_[std::size_t(u)] * d - px_x, ey = ray_y * d - px_y, ez = d - px_z;
          const float dist2 = ex * ex + ey * ey + ez * ez;
          if (dist2 < best) best = dist2, best_u = u, best_v = v;
        }
      }
      const bool found = best_u >= 0;
      Eigen::Vector3d best_q;
      if (found) {
        const double d = double(depth.ptr<float>(best_v)[best_u]);
        best_q = distorted ? camera.unproject(Eigen::Vector2d(best_u, best_v), d)
                           : Eigen::Vector3d((best_u - cx) / fx * d, (best_v - cy) / fy * d, d);
      }
      if (found) pairs.push_back({k, best_q, 1.0 / (sigma * sigma * p_C.z() * p_C.z())});
    }
    return usable;
  }

  void addDepthTerms(const ObjectState& o, const SparseView& view, Matrix6& H, Vector6& g) const {
    for (const DepthPair& pair : pairs) {
      const SurfacePoint& sp = view.surface[std::size_t(pair.point)];
      Vector6 J;
      const double e = tracker_detail::pointToPlaneResidual(o.X_CO, sp.p_O.cast<double>(),
                                                            sp.normal_O.cast<double>(), pair.q_C, &J);
      H.noalias() += pair.weight * J * J.transpose();
      g.noalias() -= pair.weight * e * J;
    }
  }

  // At the final pose: collects the colours inside and outside the contour (for learnHistograms)
  // and measures region support, the fraction of usable lines whose inside is mostly foreground
  // and outside mostly background. Returns {support, usable lines, lines in all}.
  std::array<double, 3> regionPass(const ObjectState& o, const SparseView& view, const RgbdFrame& frame) {
    const auto& r = config.region;
    const Eigen::Matrix3d R = o.X_CO.rotationMatrix();
    const Eigen::Vector3d& t = o.X_CO.translation();
    const std::size_t n_bins = std::size_t(bins) * bins * bins;
    new_f.assign(n_bins, 0.f), new_b.assign(n_bins, 0.f);
    int usable = 0, agree = 0;
    for (const ContourPoint& cp : view.contour) {
      const Eigen::Vector3d p_C = R * cp.p_O.cast<double>() + t;
      if (p_C.z() < 0.01) continue;
      Eigen::Matrix<double, 2, 3> J;
      const Eigen::Vector2d c = camera.project(p_C, &J);
      Eigen::Vector2d n = J * (R * cp.normal_O.cast<double>());
      if (!(n.norm() > 1e-9)) continue;
      n.normalize();
      const double px_per_m = camera.fx() / p_C.z();
      const int inside = int(std::min(r.histogram_line_length, double(cp.foreground_distance) * px_per_m));
      const int outside = int(std::min(r.histogram_line_length, double(cp.background_distance) * px_per_m));
      if (inside < 2 || outside < 2) continue;
      if (!camera.isInImage(c - double(inside) * n) || !camera.isInImage(c + double(outside) * n)) continue;
      if (!frame.depth.empty()) {
        const float d = depthInside(frame.depth, c, n);
        if (d > 0.f && double(d) < p_C.z() - r.occlusion_offset) continue;
      }
      ++usable;
      double sum_in = 0, sum_out = 0;
      for (int s = 1; s <= inside; ++s) {
        const cv::Vec3b& bgr =
            frame.color.ptr<cv::Vec3b>(int(c.y() - s * n.y() + 0.5))[int(c.x() - s * n.x() + 0.5)];
        const int b = bin(bgr);
        if (o.has_histograms) sum_in += double(o.posterior[std::size_t(b)]);
        new_f[std::size_t(b)] += 1.f;
      }
      for (int s = 1; s <= outside; ++s) {
        const cv::Vec3b& bgr =
            frame.color.ptr<cv::Vec3b>(int(c.y() + s * n.y() + 0.5))[int(c.x() + s * n.x() + 0.5)];
        const int b = bin(bgr);
        if (o.has_histograms) sum_out += double(o.posterior[std::size_t(b)]);
        new_b[std::size_t(b)] += 1.f;
      }
      if (sum_in / inside > 0.5 && sum_out / outside < 0.5) ++agree;
    }
    return {usable > 0 ? double(agree) / usable : 0.0, double(usable), double(view.contour.size())};
  }

  // Blends the histograms regionPass() collected into the object's (all of them at rate 1).
  void learnHistograms(ObjectState& o, double rate) {
    const std::size_t n_bins = new_f.size();
    float total_f = 0, total_b = 0;
    for (std::size_t i = 0; i < n_bins; ++i) total_f += new_f[i], total_b += new_b[i];
    if (!(total_f > 0 && total_b > 0)) return;
    const float a = o.has_histograms ? float(rate) : 1.f;
    o.hist_f.resize(n_bins, 0.f), o.hist_b.resize(n_bins, 0.f), o.posterior.resize(n_bins);
    for (std::size_t i = 0; i < n_bins; ++i) {
      o.hist_f[i] = (1 - a) * o.hist_f[i] + a * new_f[i] / total_f;
      o.hist_b[i] = (1 - a) * o.hist_b[i] + a * new_b[i] / total_b;
      // Unseen colours are undecided; the clamp keeps one pixel from vetoing a segment.
      const float pf = o.hist_f[i] + 1e-6f, pb = o.hist_b[i] + 1e-6f;
      o.posterior[i] = std::clamp(pf / (pf + pb), 0.01f, 0.99f);
    }
    o.has_histograms = true;
  }

  // Depth support at the final pose: of the front-facing points with an unoccluded measurement,
  // the fraction whose measured depth is within the inlier distance. Returns {support, usable, front}.
  std::array<double, 3> depthPass(const ObjectState& o, const SparseView& view, const RgbdFrame& frame,
                                  double inlier_distance) const {
    const Eigen::Matrix3d R = o.X_CO.rotationMatrix();
    const Eigen::Vector3d& t = o.X_CO.translation();
    int front = 0, usable = 0, agree = 0;
    for (const SurfacePoint& sp : view.surface) {
      const Eigen::Vector3d p_C = R * sp.p_O.cast<double>() + t;
      if (p_C.z() < 0.01 || (R * sp.normal_O.cast<double>()).dot(p_C) > 0.0) continue;
      ++front;
      const Eigen::Vector2d px = camera.project(p_C);
      const int u = int(px.x() + 0.5), v = int(px.y() + 0.5);
      if (px.x() < -0.5 || px.y() < -0.5 || u >= frame.depth.cols || v >= frame.depth.rows) continue;
      const float d = frame.depth.ptr<float>(v)[u];
      if (!validDepth(d) || double(d) < p_C.z() - config.depth.occlusion_offset) continue;
      ++usable;
      if (std::abs(double(d) - p_C.z()) < inlier_distance) ++agree;
    }
    return {usable > 0 ? double(agree) / usable : 0.0, double(usable), double(std::max(front, 1))};
  }

  // One correspondence iteration: lines and depth pairs at the given scale / window, then the
  // Newton updates. Returns false when nothing was measured.
  bool correspondenceIteration(ObjectState& o, const RgbdFrame& frame, bool use_region, bool use_depth,
                               int scale, double line_sigma, double depth_radius, double depth_sigma) {
    const SparseView& view = viewOf(o);
    auto start = Clock::now();
    lines.clear(), pairs.clear();
    if (use_region) makeLines(o, view, frame, scale, line_sigma);
    timing.region_ms += msSince(start);
    start = Clock::now();
    if (use_depth) makePairs(o, view, frame, depth_radius, depth_sigma);
    timing.depth_ms += msSince(start);
    if (lines.empty() && pairs.empty()) return false;
    for (int update = 0; update < config.update_iterations; ++update) {
      Matrix6 H = Matrix6::Zero();
      Vector6 g = Vector6::Zero();
      start = Clock::now();
      addLineTerms(o, view, H, g);
      timing.region_ms += msSince(start);
      start = Clock::now();
      addDepthTerms(o, view, H, g);
      timing.depth_ms += msSince(start);
      start = Clock::now();
      H.diagonal().head<3>().array() += config.tikhonov_translation;
      H.diagonal().tail<3>().array() += config.tikhonov_rotation;
      const Vector6 theta = H.ldlt().solve(g);
      if (theta.allFinite() && theta.tail<3>().norm() < 1.0) o.X_CO = o.X_CO * SE3d::exp(theta);
      timing.solve_ms += msSince(start);
    }
    return true;
  }

  // The pose a track's last inter-frame motion predicts (MotionPriorConfig), or nothing.
  std::optional<SE3d> predict(const ObjectState& o, double time) const {
    const MotionPriorConfig& mp = config.motion;
    if (o.known_poses < 2 || mp.velocity_factor <= 0) return std::nullopt;
    double ratio = 1.0;
    const double gap = time - o.time_last, last_gap = o.time_last - o.time_before;
    if (gap > 0 && last_gap > 0) {
      if (gap > mp.max_gap) return std::nullopt;
      ratio = std::min(gap / last_gap, 3.0);
    }
    const Vector6 xi = (o.X_CO_last * o.X_CO_before.inverse()).log();
    const SE3d X_CO_predicted = SE3d::exp(mp.velocity_factor * ratio * xi) * o.X_CO;
    if (!X_CO_predicted.allFinite() || X_CO_predicted.translation().z() < 0.05) return std::nullopt;
    return X_CO_predicted;
  }

  // Largest image motion (px) of the view's contour points between two poses.
  double imageMotion(const ObjectState& o, const SE3d& X_CO_a, const SE3d& X_CO_b) const {
    double largest = 0.0;
    for (const ContourPoint& cp : viewOf(o).contour) {
      const Eigen::Vector3d p_O = cp.p_O.cast<double>();
      const Eigen::Vector3d a = X_CO_a * p_O, b = X_CO_b * p_O;
      if (a.z() < 0.01 || b.z() < 0.01) continue;
      largest = std::max(largest, (camera.project(a) - camera.project(b)).norm());
    }
    return largest;
  }

  // How well the frame agrees with the model at the object's current pose, loosely (a start pose
  // is expected to be some way off): region support times depth support within 3x the inlier
  // distance.
  double startScore(ObjectState& o, const RgbdFrame& frame, bool use_region, bool use_depth) {
    const SparseView& view = viewOf(o);
    const double depth =
        use_depth ? depthPass(o, view, frame, 3.0 * config.quality.depth_inlier_distance)[0] : 1.0;
    const double region = use_region ? regionPass(o, view, frame)[0] : 1.0;
    return region * depth;
  }

  // Picks the start of the frame's iterations: the last pose or the motion prior's prediction,
  // whichever the frame agrees with more. Returns the image motion (px) between the two: how
  // uncertain the start is, whichever was chosen (0 without a prediction).
  double chooseStart(ObjectState& o, const RgbdFrame& frame, bool use_region, bool use_depth) {
    const std::optional<SE3d> predicted = predict(o, frame.time);
    if (!predicted) return 0.0;
    const SE3d X_CO_last = o.X_CO;
    const double motion_px = imageMotion(o, X_CO_last, *predicted);
    if (motion_px < config.motion.min_motion_px) return motion_px;
    const double last_score = startScore(o, frame, use_region, use_depth);
    o.X_CO = *predicted;
    const double predicted_score = startScore(o, frame, use_region, use_depth);
    if (predicted_score < last_score) o.X_CO = X_CO_last;
    return motion_px;
  }

  // Silhouette support at the final pose, from depth alone (it holds under blur, exposure and
  // colour casts): of the contour points with measurements on both sides, the fraction where the
  // depth just inside agrees with the model (within the occlusion offset) and the depth just
  // outside lies behind it by more than that or is missing. Returns {support, judged lines}.
  std::array<double, 2> silhouettePass(const ObjectState& o, const SparseView& view,
                                       const RgbdFrame& frame) const {
    const Eigen::Matrix3d R = o.X_CO.rotationMatrix();
    const Eigen::Vector3d& t = o.X_CO.translation();
    const double offset = config.depth.occlusion_offset, step_px = 4.0;
    const cv::Mat& depth = frame.depth;
    int judged = 0, agree = 0;
    for (const ContourPoint& cp : view.contour) {
      const Eigen::Vector3d p_C = R * cp.p_O.cast<double>() + t;
      if (p_C.z() < 0.01) continue;
      Eigen::Matrix<double, 2, 3> J;
      const Eigen::Vector2d c = camera.project(p_C, &J);
      Eigen::Vector2d n = J * (R * cp.normal_O.cast<double>());
      if (!(n.norm() > 1e-9)) continue;
      n.normalize();
      const Eigen::Vector2d in = c - step_px * n, out = c + step_px * n;
      if (!camera.isInImage(in) || !camera.isInImage(out)) continue;
      const float d_in = depth.ptr<float>(int(in.y() + 0.5))[int(in.x() + 0.5)];
      const float d_out = depth.ptr<float>(int(out.y() + 0.5))[int(out.x() + 0.5)];
      if (!validDepth(d_in)) continue;
      if (double(d_in) < p_C.z() - offset) continue;  // occluded: says nothing about the pose
      ++judged;
      const bool inside_agrees = std::abs(double(d_in) - p_C.z()) < offset;
      const bool outside_behind = !validDepth(d_out) || double(d_out) > p_C.z() + offset;
      if (inside_agrees && outside_behind) ++agree;
    }
    return {judged > 0 ? double(agree) / judged : 0.0, double(judged)};
  }

  void trackObject(ObjectState& o, const RgbdFrame& frame, bool use_region, bool use_depth) {
    const auto& rc = config.region;
    const auto& dc = config.depth;
    const MotionPriorConfig& mp = config.motion;
    TrackedPose& out = o.result;
    const double predicted_px = chooseStart(o, frame, use_region, use_depth);
    if (predicted_px > mp.wide_search_px)
      correspondenceIteration(o, frame, use_region, use_depth, mp.wide_scale, mp.wide_standard_deviation,
                              mp.wide_considered_distance, mp.wide_depth_standard_deviation);
    for (int iteration = 0; iteration < config.correspondence_iterations; ++iteration) {
      const std::size_t s = std::min<std::size_t>(std::size_t(iteration), rc.scales.size() - 1);
      const std::size_t d = std::min<std::size_t>(std::size_t(iteration), dc.considered_distances.size() - 1);
      if (!correspondenceIteration(o, frame, use_region, use_depth, rc.scales[s], rc.standard_deviations[s],
                                   dc.considered_distances[d], dc.standard_deviations[d]))
        break;
    }
    // Quality at the final pose; histograms learn only from frames that look right.
    const auto start = Clock::now();
    out = score(o, frame, use_region, use_depth);
    const double quality = out.quality;
    // A track that drifts off keeps a middling score while the histograms learn its wrong
    // surroundings; learning only from confident frames keeps them from following it.
    if (use_region && quality >= config.quality.learning_threshold)
      learnHistograms(o, rc.histogram_learning_rate);
    if (out.lost)
      o.known_poses = 0;  // a lost track's motion predicts nothing
    else
      o.rememberPose(o.X_CO, frame.time);
    timing.quality_ms += msSince(start);
  }

  // The quality score of the object at its current pose (TrackQualityConfig); the colours
  // regionPass collects stay in new_f / new_b for learnHistograms.
  TrackedPose score(const ObjectState& o, const RgbdFrame& frame, bool use_region, bool use_depth) {
    TrackedPose out;
    out.X_CO = o.X_CO;
    const SparseView& view = viewOf(o);
    double visible = 1.0;
    if (use_depth) {
      const auto depth_stats = depthPass(o, view, frame, config.quality.depth_inlier_distance);
      out.depth_support = depth_stats[0];
      visible = depth_stats[1] / depth_stats[2];
      out.silhouette_support = silhouettePass(o, view, frame)[0];
    }
    if (use_region) {
      const auto region_stats = regionPass(o, view, frame);
      out.region_support = region_stats[0];
      if (!use_depth) visible = region_stats[1] / std::max(1.0, region_stats[2]);
    }
    out.quality = use_region && use_depth ? std::sqrt(out.region_support * out.depth_support)
                  : use_region            ? out.region_support
                                          : out.depth_support;
    out.visible_fraction = visible;
    if (visible < config.quality.min_visible_fraction) out.quality = 0.0;
    out.lost = out.quality < config.quality.lost_threshold;
    return out;
  }
};

Tracker::Tracker(const PinholeCamerad& camera, const TrackerConfig& config)
    : impl_(std::make_unique<Impl>(camera, config)) {}
Tracker::~Tracker() = default;
Tracker::Tracker(Tracker&&) noexcept = default;
Tracker& Tracker::operator=(Tracker&&) noexcept = default;

int Tracker::addObject(const std::string& name, std::shared_ptr<const ViewModel> model) {
  require(model != nullptr && !model->views().empty(), "Tracker::addObject(", name, "): empty view model");
  ObjectState o;
  o.name = name;
  o.model = std::move(model);
  impl_->objects.push_back(std::move(o));
  impl_->results.emplace_back();
  return int(impl_->objects.size() - 1);
}

int Tracker::objectCount() const { return int(impl_->objects.size()); }

const std::string& Tracker::name(int object) const {
  require(object >= 0 && object < objectCount(), "Tracker: no object ", object);
  return impl_->objects[std::size_t(object)].name;
}

void Tracker::initialize(int object, const SE3d& X_CO, const RgbdFrame& frame) {
  setPose(object, X_CO);
  ObjectState& o = impl_->objects[std::size_t(object)];
  checkFrame(frame, impl_->camera, false, false, "Tracker::initialize(" + o.name + ")");
  o.has_histograms = false;
  o.known_poses = 0;
  o.rememberPose(X_CO, frame.time);
  if (impl_->config.region.enabled && !frame.color.empty())
    impl_->regionPass(o, impl_->viewOf(o), frame), impl_->learnHistograms(o, 1.0);
}

void Tracker::setPose(int object, const SE3d& X_CO) {
  require(object >= 0 && object < objectCount(), "Tracker: no object ", object);
  X_CO.requireFinite("Tracker::setPose: X_CO");
  ObjectState& o = impl_->objects[std::size_t(object)];
  o.X_CO = X_CO;
  o.result.X_CO = X_CO;
  o.known_poses = 0;  // the motion prior starts afresh from a pose set from outside
  impl_->results[std::size_t(object)] = o.result;
}

void Tracker::copyHistograms(int object, const Tracker& from, int from_object) {
  require(object >= 0 && object < objectCount(), "Tracker: no object ", object);
  require(from_object >= 0 && from_object < from.objectCount(), "Tracker::copyHistograms: no object ",
          from_object);
  require(from.impl_->bins == impl_->bins, "Tracker::copyHistograms: different histogram bins");
  ObjectState& o = impl_->objects[std::size_t(object)];
  const ObjectState& f = from.impl_->objects[std::size_t(from_object)];
  o.hist_f = f.hist_f, o.hist_b = f.hist_b, o.posterior = f.posterior, o.has_histograms = f.has_histograms;
}

void Tracker::setActive(int object, bool active) {
  require(object >= 0 && object < objectCount(), "Tracker: no object ", object);
  impl_->objects[std::size_t(object)].active = active;
}

TrackedPose Tracker::evaluate(int object, const SE3d& X_CO, const RgbdFrame& frame) {
  Impl& m = *impl_;
  require(object >= 0 && object < objectCount(), "Tracker::evaluate: no object ", object);
  X_CO.requireFinite("Tracker::evaluate: X_CO");
  checkFrame(frame, m.camera, false, false, "Tracker::evaluate");
  ObjectState& o = m.objects[std::size_t(object)];
  const bool use_region = m.config.region.enabled && !frame.color.empty() && o.has_histograms;
  const bool use_depth = m.config.depth.enabled && !frame.depth.empty();
  if (!use_region && !use_depth) return {X_CO, 0.0, true, 0, 0, 0, 0};
  const SE3d X_CO_kept = o.X_CO;
  o.X_CO = X_CO;
  const TrackedPose result = m.score(o, frame, use_region, use_depth);
  o.X_CO = X_CO_kept;
  return result;
}

const std::vector<TrackedPose>& Tracker::track(const RgbdFrame& frame) {
  Impl& m = *impl_;
  const auto start = Clock::now();
  m.timing = {};
  checkFrame(frame, m.camera, false, false, "Tracker::track");
  const bool have_color = !frame.color.empty(), have_depth = !frame.depth.empty();
  require(!m.config.region.enabled || m.config.depth.enabled || have_color,
          "Tracker::track: RGB-only tracking needs a colour image");
  require(!m.config.depth.enabled || m.config.region.enabled || have_depth,
          "Tracker::track: depth-only tracking needs a depth image");
  for (std::size_t i = 0; i < m.objects.size(); ++i) {
    ObjectState& o = m.objects[i];
    if (!o.active) continue;
    const bool use_region = m.config.region.enabled && have_color && o.has_histograms;
    const bool use_depth = m.config.depth.enabled && have_depth;
    if (!use_region && !use_depth) {
      o.result = {o.X_CO, 0.0, true, 0, 0, 0, 0};
    } else {
      m.trackObject(o, frame, use_region, use_depth);
    }
    m.results[i] = o.result;
  }
  m.timing.total_ms = msSince(start);
  return m.results;
}

const std::vector<TrackedPose>& Tracker::poses() const { return impl_->results; }
const TrackerTiming& Tracker::timing() const { return impl_->timing; }
const TrackerConfig& Tracker::config() const { return impl_->config; }
const PinholeCamerad& Tracker::camera() const { return impl_->camera; }

}  // namespace poseservo
