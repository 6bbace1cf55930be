#include "poseservo/perception/tracker.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <optional>

#include <Eigen/Cholesky>

#include "poseservo/core/config.hpp"
#include "poseservo/core/error.hpp"
#include "tracker_impl.hpp"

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
      .field("min_support", c.min_support, Range::unit())
      .field("learning_threshold", c.learning_threshold, Range::unit())
      .field("min_visible_fraction", c.min_visible_fraction, Range::unit());
}

void readConfig(ConfigMap& map, MotionPriorConfig& c) {
  map.field("velocity_factor", c.velocity_factor, Range::closed(0, 1.5))
      .field("max_gap", c.max_gap, Range::positive(3600))
      .field("min_motion_px", c.min_motion_px, Range::atLeast(0))
      .field("min_quality", c.min_quality, Range::unit())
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

Tracker::Impl::Impl(const PinholeCamerad& cam, const TrackerConfig& c) : camera(cam), config(c) {
  const auto& r = c.region;
  require(r.histogram_bins >= 2 && r.histogram_bins <= 64 && (r.histogram_bins & (r.histogram_bins - 1)) == 0,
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
  require(!d.considered_distances.empty() && d.considered_distances.size() == d.standard_deviations.size(),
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

// One correspondence iteration: lines and depth pairs at the given scale / window, then the
// Newton updates. Returns false when nothing was measured.
bool Tracker::Impl::correspondenceIteration(ObjectState& o, const RgbdFrame& frame, bool use_region,
                                            bool use_depth, int scale, double line_sigma, double depth_radius,
                                            double depth_sigma) {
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
std::optional<SE3d> Tracker::Impl::predict(const ObjectState& o, double time) const {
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
double Tracker::Impl::imageMotion(const ObjectState& o, const SE3d& X_CO_a, const SE3d& X_CO_b) const {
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
double Tracker::Impl::startScore(ObjectState& o, const RgbdFrame& frame, bool use_region, bool use_depth) {
  const SparseView& view = viewOf(o);
  const double depth =
      use_depth ? depthPass(o, view, frame, 3.0 * config.quality.depth_inlier_distance)[0] : 1.0;
  const double region = use_region ? regionPass(o, view, frame, /*collect_colours=*/false)[0] : 1.0;
  return region * depth;
}

// Picks the start of the frame's iterations: the last pose or the motion prior's prediction,
// whichever the frame agrees with more. Returns the image motion (px) between the two: how
// uncertain the start is, whichever was chosen (0 without a prediction).
double Tracker::Impl::chooseStart(ObjectState& o, const RgbdFrame& frame, bool use_region, bool use_depth) {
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

void Tracker::Impl::trackObject(ObjectState& o, const RgbdFrame& frame, bool use_region, bool use_depth) {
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
  // A track that may be lost predicts nothing; the lost flag is stricter than this (a flagged
  // track often still follows the object, and dropping its prediction would lose it).
  if (quality < config.motion.min_quality)
    o.known_poses = 0;
  else
    o.rememberPose(o.X_CO, frame.time);
  timing.quality_ms += msSince(start);
}

// The quality score of the object at its current pose (TrackQualityConfig); the colours
// regionPass collects stay in new_f / new_b for learnHistograms.
TrackedPose Tracker::Impl::score(const ObjectState& o, const RgbdFrame& frame, bool use_region,
                                 bool use_depth) {
  TrackedPose out;
  out.X_CO = o.X_CO;
  const SparseView& view = viewOf(o);
  double visible = 1.0;
  if (use_depth) {
    const auto depth_stats = depthPass(o, view, frame, config.quality.depth_inlier_distance);
    out.depth_support = depth_stats[0];
    visible = depth_stats[1] / depth_stats[2];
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
  out.lost = out.quality < config.quality.lost_threshold ||
             (use_region && use_depth &&
              std::min(out.region_support, out.depth_support) < config.quality.min_support);
  return out;
}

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
  const Impl::Usable use = m.usable(o, frame);
  if (!use.region && !use.depth) return Impl::unjudged(X_CO);
  const SE3d X_CO_kept = o.X_CO;
  o.X_CO = X_CO;
  const TrackedPose result = m.score(o, frame, use.region, use.depth);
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
    const Impl::Usable use = m.usable(o, frame);
    if (!use.region && !use.depth)
      o.result = Impl::unjudged(o.X_CO);
    else
      m.trackObject(o, frame, use.region, use.depth);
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
