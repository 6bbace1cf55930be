#pragma once
/// Region + depth 6D object tracking (the ICG family): sparse view models, colour-histogram
/// correspondence lines along the projected contour (region modality), point-to-plane
/// correspondences against the measured depth (depth modality), and regularised Newton steps in
/// the object's body frame, X_CO <- X_CO exp(theta). Adds what the reference tracker lacks: a
/// tracking quality score in [0, 1] and a lost flag per object and frame.
///
/// One Tracker instance is one thread's tracker: it owns all of its mutable state (poses,
/// histograms, workspaces). View models are immutable and shared between instances, so a main
/// tracker and a time-delay corrector can run at once on two threads.
#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "poseservo/core/camera.hpp"
#include "poseservo/core/se3.hpp"
#include "poseservo/perception/rgbd_frame.hpp"
#include "poseservo/perception/view_model.hpp"

namespace poseservo {

class ConfigMap;

/// Colour-histogram correspondence lines. Defaults: the reference tracker's (algorithms.md, sec. 1).
struct RegionModalityConfig {
  bool enabled = true;
  int histogram_bins = 16;                                   ///< per RGB channel (a power of two <= 64)
  double histogram_learning_rate = 0.2;                      ///< blend of the new frame's histograms
  double function_amplitude = 0.43;                          ///< smoothed step 0.5 -/+ a tanh(x / 2s)
  double function_slope = 0.5;                               ///< segments
  int function_length = 8;                                   ///< segments the step is evaluated on
  int distribution_length = 12;                              ///< candidate contour locations per line
  std::vector<int> scales{6, 4, 2, 1};                       ///< px per segment, coarse to fine
  std::vector<double> standard_deviations{15, 5, 3.5, 1.5};  ///< px, per scale
  double min_continuous_distance = 3.0;  ///< segments of object / background a line needs on each side
  int max_pixels_per_segment = 3;        ///< pixels read per segment (evenly spread); >= the scale = all
  double histogram_line_length = 20.0;   ///< px sampled on each side of the contour for histograms
  double occlusion_offset = 0.03;        ///< m, measured depth this far in front of the model = occluded
};
void readConfig(ConfigMap& map, RegionModalityConfig& config);

/// Point-to-plane correspondences with the measured depth.
struct DepthModalityConfig {
  bool enabled = true;
  std::vector<double> considered_distances{0.05, 0.02, 0.01};  ///< m, per correspondence iteration
  std::vector<double> standard_deviations{0.05, 0.03, 0.02};   ///< m, residual weight 1 / (sigma z)^2
  double stride = 0.005;                                       ///< m between searched pixels
  int max_search_samples = 11;  ///< per window axis: coarser strides for far-reaching windows
  double occlusion_offset = 0.03;
};
void readConfig(ConfigMap& map, DepthModalityConfig& config);

/// When a track counts as lost, and how the quality score is made. quality = sqrt(region support x
/// depth support) in RGB-D (the one support in RGB-only or depth-only), 0 when less than
/// min_visible_fraction is visible; lost = quality < lost_threshold or, in RGB-D, either support
/// < min_support (a track that one modality contradicts: a look-alike surface, a slipped contour).
struct TrackQualityConfig {
  double depth_inlier_distance = 0.01;   ///< m, |measured - model depth| of a supporting point
  double contour_inlier_distance = 3.0;  ///< px, final-scale contour location error of a supporting line
  double lost_threshold = 0.5;           ///< quality below this = lost
  double min_support = 0.3;  ///< RGB-D: region or depth support below this = lost, whatever the quality
  double learning_threshold = 0.35;   ///< histograms learn only from frames of this quality or more
  double min_visible_fraction = 0.1;  ///< of model points / lines inside the image and unoccluded
};
void readConfig(ConfigMap& map, TrackQualityConfig& config);

/// Constant-velocity motion prior and a wider first search for fast motion. Before a frame, a
/// track whose last two frames scored at least min_quality gets a predicted start, its last inter-frame
/// motion in the camera frame applied again: X_CO <- exp(f r log(X_CO X_CO,prev^-1)) X_CO
/// (f = velocity_factor, r = ratio of the frame gaps when the frames carry times, else 1). When
/// the prediction moves the view's contour by at least min_motion_px, the frame scores both starts
/// (region support x depth support within 3x the inlier distance) and the iterations begin at the
/// better one; when the two starts are more than wide_search_px apart, one correspondence
/// iteration at wide_scale / wide_considered_distance runs before the usual ones.
struct MotionPriorConfig {
  double velocity_factor = 1.0;  ///< [0, 1.5]; 0 = no prediction
  double max_gap = 0.5;          ///< s: a longer gap between frames (when timed) drops the prediction
  double min_motion_px = 8.0;    ///< px: a smaller predicted contour motion is not applied (it adds noise)
  double min_quality = 0.35;     ///< a frame of lower quality predicts nothing (its track may be lost)
  double wide_search_px = 20.0;  ///< px between the two starts that trigger the wide first iteration
  int wide_scale = 10;           ///< px per segment of the wide region iteration
  double wide_standard_deviation = 25.0;  ///< px, its weight (as region.standard_deviations)
  double wide_considered_distance = 0.1;  ///< m, its depth search window (as depth.considered_distances)
  double wide_depth_standard_deviation = 0.08;  ///< m, its depth weight
};
void readConfig(ConfigMap& map, MotionPriorConfig& config);

struct TrackerConfig {
  int correspondence_iterations = 4;
  int update_iterations = 2;              ///< Newton steps per correspondence iteration
  double tikhonov_rotation = 1000.0;      ///< lr
  double tikhonov_translation = 30000.0;  ///< lt
  RegionModalityConfig region{};
  DepthModalityConfig depth{};
  TrackQualityConfig quality{};
  MotionPriorConfig motion{};
};
void readConfig(ConfigMap& map, TrackerConfig& config);

/// What the tracker says about one object after a frame.
struct TrackedPose {
  SE3d X_CO;                    ///< pose of the object O in the camera C
  double quality = 0.0;         ///< [0, 1]: agreement of the frame with the model at X_CO
  bool lost = true;             ///< quality below threshold, out of view or nothing usable measured
  double region_support = 0;    ///< [0, 1] fraction of contour lines that agree (0 when not used)
  double depth_support = 0;     ///< [0, 1] fraction of surface points that agree (0 when not used)
  double visible_fraction = 0;  ///< of the view's points: inside the image and not occluded
};

/// Wall time of the last track() call per part, in ms (all objects together).
struct TrackerTiming {
  double region_ms = 0, depth_ms = 0, solve_ms = 0, histogram_ms = 0, quality_ms = 0, total_ms = 0;
};

class Tracker {
 public:
  explicit Tracker(const PinholeCamerad& camera, const TrackerConfig& config = {});
  ~Tracker();
  Tracker(Tracker&&) noexcept;
  Tracker& operator=(Tracker&&) noexcept;

  /// Adds an object (one instance; add the same model again for another instance). Returns its index.
  int addObject(const std::string& name, std::shared_ptr<const ViewModel> model);
  int objectCount() const;
  const std::string& name(int object) const;

  /// Sets the pose and learns the colour histograms afresh from `frame` at that pose (if it has colour).
  void initialize(int object, const SE3d& X_CO, const RgbdFrame& frame);
  /// Sets the pose and keeps the histograms (a corrector's result handed to the main tracker).
  void setPose(int object, const SE3d& X_CO);
  /// Copies another tracker's colour histograms of `object` (the same object index there).
  void copyHistograms(int object, const Tracker& from, int from_object);
  /// Disables / enables tracking of one object (a disabled one keeps its pose and is skipped).
  void setActive(int object, bool active);

  /// Scores `X_CO` for `object` on `frame` as track() scores its result (supports, quality, lost)
  /// with this tracker's histograms, without moving the object or learning: two candidate poses
  /// judged on the same frame by the same measure (OLT's arbitration between a track and a correction).
  TrackedPose evaluate(int object, const SE3d& X_CO, const RgbdFrame& frame);
  /// Tracks every active object in the frame. Throws InvalidArgument on images that do not match
  /// the camera or a mode (RGB-only, depth-only) whose image is missing; never returns a NaN pose.
  const std::vector<TrackedPose>& track(const RgbdFrame& frame);
  /// The latest result per object.
  const std::vector<TrackedPose>& poses() const;
  const TrackerTiming& timing() const;
  const TrackerConfig& config() const;
  const PinholeCamerad& camera() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// The residuals the modalities linearise, exposed for tests. Derivatives are with respect to the
/// body twist theta = [v; w] of X_CO <- X_CO exp(theta), at theta = 0.
namespace tracker_detail {
/// Displacement (px) along the unit image direction `normal` of the projected point p_O from `center`.
double contourDisplacement(const PinholeCamerad& camera, const SE3d& X_CO, const Eigen::Vector3d& p_O,
                           const Eigen::Vector2d& center, const Eigen::Vector2d& normal,
                           Eigen::Matrix<double, 6, 1>* jacobian);
/// Signed distance (m) of the measured point q_C from the model plane through p_O with normal n_O.
double pointToPlaneResidual(const SE3d& X_CO, const Eigen::Vector3d& p_O, const Eigen::Vector3d& n_O,
                            const Eigen::Vector3d& q_C, Eigen::Matrix<double, 6, 1>* jacobian);
/// Most grid samples per axis of a depth search window.
constexpr int kMaxWindowSamples = 65;
/// The depth modality's correspondence search: of the pixels (u0 + offsets[i], v0 + offsets[j]),
/// i, j < count (offsets ascending, count <= kMaxWindowSamples; pixels outside the image and
/// invalid depths are skipped), the one whose point (ray_x[u] d, ray_y[v] d, d) is nearest to p_C
/// (m, camera frame) and closer than `radius` (m); the first in row-major (j, i) order among equal
/// distances. ray_x / ray_y: normalised image coordinates per column / row. Returns {u, v}, or
/// {-1, -1} when no pixel qualifies. Reads only the pixels that can win: a point on the ray
/// through (u, v) is at least p's distance from the plane of row v's rays,
/// (ry z - y)^2 / (1 + ry^2), and likewise from column u's; rows and columns whose bound exceeds
/// the best distance so far are skipped.
std::pair<int, int> nearestDepthPixel(const cv::Mat& depth, const float* ray_x, const float* ray_y, int u0,
                                      int v0, const int* offsets, int count, const Eigen::Vector3f& p_C,
                                      double radius);
}  // namespace tracker_detail

}  // namespace poseservo
