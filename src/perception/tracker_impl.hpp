#pragma once
// Private to the tracker's sources: the per-object state, the correspondence types and the
// implementation class, shared by tracker.cpp (configuration, motion prior, optimisation, quality,
// public API) and tracker_modalities.cpp (region and depth correspondences and supports).
#include <algorithm>
#include <array>
#include <chrono>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "poseservo/perception/tracker.hpp"

namespace poseservo {
namespace tracker_internal {

using Clock = std::chrono::steady_clock;
inline double msSince(Clock::time_point start) {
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

// A region line placed on the image, before its pixels are read.
struct LineStart {
  int point;             // contour point of the view
  Eigen::Vector2d c, n;  // px, projected contour point; unit image normal
  float x0, y0, nx, ny;  // px, first pixel centre (+ 0.5 for rounding) and the step along the line
};

// A depth correspondence, fixed during the update iterations.
struct DepthPair {
  int point;
  Eigen::Vector3d q_C;  // measured point
  double weight;        // 1 / m^2
};

// Where the depth modality searches for a model point's correspondence: the pixel grid
// (v0 + offsets[j], u0 + offsets[i]), i, j in [0, 2 steps], around its projection.
struct SearchWindow {
  static constexpr int kMaxSteps = (tracker_detail::kMaxWindowSamples - 1) / 2;
  int point;                                   // surface point of the view
  int u0, v0;                                  // px, the projection rounded
  int steps;                                   // grid samples on each side of the centre
  std::array<int, 2 * kMaxSteps + 1> offsets;  // px, ascending
  Eigen::Vector3d p_C;  // m, the model point in the camera frame (searched for in float)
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

}  // namespace tracker_internal

using namespace tracker_internal;

struct Tracker::Impl {
  PinholeCamerad camera;
  TrackerConfig config;
  std::vector<ObjectState> objects;
  std::vector<TrackedPose> results;
  TrackerTiming timing;
  int bin_shift = 4, bins = 16;
  // Workspaces, reused across frames (this instance's thread only).
  std::vector<Line> lines;
  std::vector<LineStart> line_starts;
  std::vector<DepthPair> pairs;
  std::vector<SearchWindow> windows;
  std::vector<double> segments, distribution, step_f;
  std::vector<float> new_f, new_b;
  // Normalised ray coordinates per pixel column / row (undistorted cameras; an approximation for the
  // search only when there is distortion: the correspondence itself is unprojected exactly).
  std::vector<float> ray_x_, ray_y_;

  Impl(const PinholeCamerad& cam, const TrackerConfig& c);

  int bin(const cv::Vec3b& bgr) const {
    return ((bgr[2] >> bin_shift) * bins + (bgr[1] >> bin_shift)) * bins + (bgr[0] >> bin_shift);
  }

  const SparseView& viewOf(const ObjectState& o) const {
    const Eigen::Vector3d camera_in_O = -(o.X_CO.rotationMatrix().transpose() * o.X_CO.translation());
    if (!(camera_in_O.norm() > 1e-9)) return o.model->views().front();
    return o.model->views()[o.model->closestView(camera_in_O)];
  }

  // The modalities that can judge `o` in `frame`: the region one needs colour and learnt histograms.
  struct Usable {
    bool region = false, depth = false;
  };
  Usable usable(const ObjectState& o, const RgbdFrame& frame) const {
    return {config.region.enabled && !frame.color.empty() && o.has_histograms,
            config.depth.enabled && !frame.depth.empty()};
  }
  // What is said of a pose that no modality can judge: quality 0, lost.
  static TrackedPose unjudged(const SE3d& X_CO) { return {X_CO, 0.0, true, 0, 0, 0}; }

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
                double sigma);

  // makeLines' steps: placing every line (into `line_starts`), then one line's segment
  // posteriors (into `segments`).
  int placeLines(const ObjectState& o, const SparseView& view, const RgbdFrame& frame, int scale);
  void segmentPosteriors(const ObjectState& o, const LineStart& start, const RgbdFrame& frame, int scale,
                         int skip);

  void addLineTerms(const ObjectState& o, const SparseView& view, Matrix6& H, Vector6& g) const;

  // Depth correspondences for the current pose; returns the number of front-facing points inside
  // the image with unoccluded measurements.
  int makePairs(const ObjectState& o, const SparseView& view, const RgbdFrame& frame, double radius,
                double sigma);

  // makePairs' first step: every point's search window (into `windows`); returns their number.
  int sizeSearchWindows(const ObjectState& o, const SparseView& view, const RgbdFrame& frame, double radius);

  void addDepthTerms(const ObjectState& o, const SparseView& view, Matrix6& H, Vector6& g) const;

  // At the final pose: collects the colours inside and outside the contour (for learnHistograms)
  // and measures region support, the fraction of usable lines whose inside is mostly foreground
  // and outside mostly background. Returns {support, usable lines, lines in all}.
  // collect_colours = false: the support only (a start pose's score; new_f / new_b untouched).
  std::array<double, 3> regionPass(const ObjectState& o, const SparseView& view, const RgbdFrame& frame,
                                   bool collect_colours = true);

  // Blends the histograms regionPass() collected into the object's (all of them at rate 1).
  void learnHistograms(ObjectState& o, double rate);

  // Depth support at the final pose: of the front-facing points with an unoccluded measurement,
  // the fraction whose measured depth is within the inlier distance. Returns {support, usable, front}.
  std::array<double, 3> depthPass(const ObjectState& o, const SparseView& view, const RgbdFrame& frame,
                                  double inlier_distance) const;

  // One correspondence iteration: lines and depth pairs at the given scale / window, then the
  // Newton updates. Returns false when nothing was measured.
  bool correspondenceIteration(ObjectState& o, const RgbdFrame& frame, bool use_region, bool use_depth,
                               int scale, double line_sigma, double depth_radius, double depth_sigma);

  // The pose a track's last inter-frame motion predicts (MotionPriorConfig), or nothing.
  std::optional<SE3d> predict(const ObjectState& o, double time) const;

  // Largest image motion (px) of the view's contour points between two poses.
  double imageMotion(const ObjectState& o, const SE3d& X_CO_a, const SE3d& X_CO_b) const;

  // How well the frame agrees with the model at the object's current pose, loosely (a start pose
  // is expected to be some way off): region support times depth support within 3x the inlier
  // distance.
  double startScore(ObjectState& o, const RgbdFrame& frame, bool use_region, bool use_depth);

  // Picks the start of the frame's iterations: the last pose or the motion prior's prediction,
  // whichever the frame agrees with more. Returns the image motion (px) between the two: how
  // uncertain the start is, whichever was chosen (0 without a prediction).
  double chooseStart(ObjectState& o, const RgbdFrame& frame, bool use_region, bool use_depth);

  void trackObject(ObjectState& o, const RgbdFrame& frame, bool use_region, bool use_depth);

  // The quality score of the object at its current pose (TrackQualityConfig); the colours
  // regionPass collects stay in new_f / new_b for learnHistograms.
  TrackedPose score(const ObjectState& o, const RgbdFrame& frame, bool use_region, bool use_depth);
};

}  // namespace poseservo
