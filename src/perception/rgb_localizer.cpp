#include "poseservo/perception/rgb_localizer.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numbers>

#include <Eigen/Geometry>
#include <opencv2/imgproc.hpp>

#include "poseservo/core/config.hpp"
#include "poseservo/core/error.hpp"

namespace poseservo {

void readConfig(ConfigMap& map, RgbLocalizerConfig& c) {
  map.field("hue_bins", c.hue_bins)
      .field("saturation_bins", c.saturation_bins)
      .field("min_saturation", c.min_saturation)
      .field("min_blob_fraction", c.min_blob_fraction)
      .field("min_distance", c.min_distance)
      .field("max_distance", c.max_distance)
      .field("blobs_per_object", c.blobs_per_object)
      .field("view_stride", c.view_stride)
      .field("in_plane_steps", c.in_plane_steps)
      .field("refined_candidates", c.refined_candidates)
      .field("tracking_iterations", c.tracking_iterations)
      .field("min_score", c.min_score)
      .field("tracker", c.tracker);
}

namespace {

// Hue in [0, 1), saturation in [0, 1] of an RGB colour in [0, 1] (the HSV cone).
void hueSaturation(float r, float g, float b, float& hue, float& saturation) {
  const float max = std::max({r, g, b}), min = std::min({r, g, b}), range = max - min;
  saturation = max > 1e-6f ? range / max : 0.f;
  if (range < 1e-6f) return void(hue = 0.f);
  float h = max == r ? (g - b) / range : max == g ? 2.f + (b - r) / range : 4.f + (r - g) / range;
  h /= 6.f;
  hue = h < 0 ? h + 1.f : h;
}

// Camera orientation of a view: looking at the object origin from `direction` (as the view model renders).
Eigen::Matrix3d viewRotation_OV(const Eigen::Vector3d& direction) {
  const Eigen::Vector3d z = -direction.normalized();
  const Eigen::Vector3d up = std::abs(z.z()) < 0.9 ? Eigen::Vector3d::UnitZ() : Eigen::Vector3d::UnitX();
  const Eigen::Vector3d x = z.cross(up).normalized();
  Eigen::Matrix3d R;
  R << x, z.cross(x), z;
  return R;
}

}  // namespace

struct RgbLocalizer::Impl {
  struct View {
    Eigen::Matrix3d R_VO;
    double area = 0;  // silhouette area in normalised image units at the view distance
  };
  struct Object {
    int obj_id;
    std::shared_ptr<const PpfModel> model;
    std::shared_ptr<const ViewModel> view_model;
    std::vector<float> histogram;  // hue-saturation of the model's saturated colours, sums to 1
    std::vector<View> views;
    int tracker_index = -1;
  };
  PinholeCamerad camera;
  RgbLocalizerConfig config;
  std::vector<Object> objects;
  Tracker tracker;
  double last_ms = 0;

  static TrackerConfig regionOnly(TrackerConfig c) {
    c.depth.enabled = false;
    c.region.enabled = true;
    return c;
  }
  Impl(const PinholeCamerad& cam, const RgbLocalizerConfig& c)
      : camera(cam), config(c), tracker(cam, regionOnly(c.tracker)) {}

  int bin(float hue, float saturation) const {
    const int h = std::min(config.hue_bins - 1, int(hue * float(config.hue_bins)));
    const int s = std::min(config.saturation_bins - 1, int(saturation * float(config.saturation_bins)));
    return h * config.saturation_bins + s;
  }

  std::vector<Detection> detect(const RgbdFrame& frame) {
    const auto start = std::chrono::steady_clock::now();
    checkFrame(frame, camera, true, false, "RgbLocalizer: frame");
    std::vector<Detection> detections;
    if (objects.empty()) return detections;
    // Segmentation at half resolution.
    cv::Mat small;
    cv::resize(frame.color, small, cv::Size(), 0.5, 0.5, cv::INTER_AREA);
    const int bins = config.hue_bins * config.saturation_bins;
    std::vector<int> pixel_bin(std::size_t(small.total()), -1);
    std::vector<float> image_histogram(std::size_t(bins), 0.f);
    float saturated = 0;
    for (int v = 0; v < small.rows; ++v)
      for (int u = 0; u < small.cols; ++u) {
        const cv::Vec3b bgr = small.at<cv::Vec3b>(v, u);
        float hue, saturation;
        hueSaturation(bgr[2] / 255.f, bgr[1] / 255.f, bgr[0] / 255.f, hue, saturation);
        if (saturation < float(config.min_saturation) || std::max({bgr[0], bgr[1], bgr[2]}) < 25) continue;
        const int b = bin(hue, saturation);
        pixel_bin[std::size_t(v * small.cols + u)] = b;
        image_histogram[std::size_t(b)] += 1.f, saturated += 1.f;
      }
    if (saturated > 0)
      for (float& h : image_histogram) h /= saturated;
    RgbdFrame color_only{frame.time, frame.color, cv::Mat()};
    const double fxfy = camera.fx() * camera.fy();

    for (const auto& object : objects) {
      cv::Mat mask(small.size(), CV_8U, cv::Scalar(0));
      for (std::size_t i = 0; i < pixel_bin.size(); ++i) {
        const int b = pixel_bin[i];
        if (b < 0) continue;
        const float m = object.histogram[std::size_t(b)], o = image_histogram[std::size_t(b)];
        if (m > 0 && m / (m + o) > 0.5f) mask.data[i] = 255;
      }
      cv::morphologyEx(mask, mask, cv::MORPH_CLOSE, cv::getStructuringElement(cv::MORPH_ELLIPSE, {7, 7}));
      cv::Mat labels, stats, centroids;
      const int count = cv::connectedComponentsWithStats(mask, labels, stats, centroids, 8, CV_32S);
      std::vector<std::pair<int, int>> blobs;  // (area, label)
      for (int l = 1; l < count; ++l) blobs.push_back({stats.at<int>(l, cv::CC_STAT_AREA), l});
      std::sort(blobs.rbegin(), blobs.rend());
      double min_view_area = 1e9;
      for (const auto& v : object.views) min_view_area = std::min(min_view_area, v.area);
      const double radius = object.view_model->config().sphere_radius;
      const double min_area_px =
          config.min_blob_fraction * min_view_area * fxfy * std::pow(radius / config.max_distance, 2);

      struct Candidate {
        SE3d X_CO;
        double score;
      };
      std::vector<Candidate> candidates;
      for (std::size_t k = 0; k < blobs.size() && int(k) < config.blobs_per_object; ++k) {
        const double area_px = 4.0 * blobs[k].first;  // full resolution
        if (area_px < min_area_px) break;
        const Eigen::Vector2d centre(2.0 * centroids.at<double>(blobs[k].second, 0) + 0.5,
                                     2.0 * centroids.at<double>(blobs[k].second, 1) + 0.5);
        const Eigen::Vector3d ray = camera.unproject(centre, 1.0).normalized();
        const Eigen::Matrix3d R_ray =
            Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitZ(), ray).toRotationMatrix();
        for (const auto& view : object.views) {
          const double z = std::clamp(radius * std::sqrt(view.area * fxfy / area_px), config.min_distance,
                                      config.max_distance);
          for (int step = 0; step < config.in_plane_steps; ++step) {
            const double roll = 2 * std::numbers::pi * step / config.in_plane_steps;
            const Eigen::Matrix3d R =
                R_ray * Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitZ()).toRotationMatrix() * view.R_VO;
            const SE3d X_CO(SO3d::projectFromMatrix(R), camera.unproject(centre, z));
            candidates.push_back(
                {X_CO, ppf_detail::colorAgreement(*object.model, camera, X_CO, color_only, 0.0, 6)});
          }
        }
      }
      if (candidates.empty()) continue;
      const std::size_t keep =
          std::min(candidates.size(), std::size_t(std::max(1, config.refined_candidates)));
      std::partial_sort(candidates.begin(), candidates.begin() + std::ptrdiff_t(keep), candidates.end(),
                        [](const Candidate& a, const Candidate& b) { return a.score > b.score; });
      Candidate best{SE3d(), -1};
      for (int i = 0; i < tracker.objectCount(); ++i) tracker.setActive(i, i == object.tracker_index);
      for (std::size_t k = 0; k < keep; ++k) {
        tracker.initialize(object.tracker_index, candidates[k].X_CO, color_only);
        for (int it = 0; it < config.tracking_iterations; ++it) tracker.track(color_only);
        const TrackedPose& tracked = tracker.poses()[std::size_t(object.tracker_index)];
        const double agreement =
            ppf_detail::colorAgreement(*object.model, camera, tracked.X_CO, color_only, 0.0);
        const double score = std::max(0.0, agreement) * tracked.region_support;
        if (score > best.score) best = {tracked.X_CO, score};
      }
      if (best.score >= config.min_score && best.X_CO.allFinite())
        detections.push_back({object.obj_id, best.X_CO, best.score});
    }
    last_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    return detections;
  }
};

RgbLocalizer::RgbLocalizer(const PinholeCamerad& camera, const RgbLocalizerConfig& config)
    : impl_(std::make_unique<Impl>(camera, config)) {
  require(
      config.hue_bins >= 2 && config.saturation_bins >= 1 && config.view_stride >= 1 &&
          config.in_plane_steps >= 1,
      "RgbLocalizerConfig: hue_bins >= 2, saturation_bins, view_stride and in_plane_steps >= 1 are required");
  require(config.min_distance > 0 && config.max_distance > config.min_distance,
          "RgbLocalizerConfig: 0 < min_distance < max_distance is required");
}
RgbLocalizer::~RgbLocalizer() = default;
RgbLocalizer::RgbLocalizer(RgbLocalizer&&) noexcept = default;
RgbLocalizer& RgbLocalizer::operator=(RgbLocalizer&&) noexcept = default;

void RgbLocalizer::addObject(int obj_id, std::shared_ptr<const PpfModel> model,
                             std::shared_ptr<const ViewModel> view_model) {
  require(model && view_model && !view_model->views().empty(), "RgbLocalizer::addObject: object ", obj_id,
          " needs a PPF model (its colours) and a non-empty view model");
  Impl::Object object{obj_id, std::move(model), view_model, {}, {}, -1};
  const int bins = impl_->config.hue_bins * impl_->config.saturation_bins;
  object.histogram.assign(std::size_t(bins), 0.f);
  float total = 0;
  for (const auto& cp : object.model->colorPoints()) {
    float hue, saturation;
    hueSaturation(cp.rgb.x(), cp.rgb.y(), cp.rgb.z(), hue, saturation);
    if (saturation < float(impl_->config.min_saturation)) continue;
    object.histogram[std::size_t(impl_->bin(hue, saturation))] += 1.f, total += 1.f;
  }
  require(total > 20, "RgbLocalizer::addObject: object ", obj_id,
          " has almost no saturated colour; the RGB-only mode cannot segment it");
  for (float& h : object.histogram) h /= total;
  // Per view the silhouette area from its contour points (in order around the outline).
  const double radius = view_model->config().sphere_radius;
  const auto& views = view_model->views();
  for (std::size_t i = 0; i < views.size(); i += std::size_t(impl_->config.view_stride)) {
    const Eigen::Vector3d d = views[i].direction_O.cast<double>();
    const Eigen::Matrix3d R_OV = viewRotation_OV(d);
    Impl::View view{R_OV.transpose(), 0};
    const auto& contour = views[i].contour;
    std::vector<Eigen::Vector2d> outline;
    for (const auto& c : contour) {
      const Eigen::Vector3d p_V = R_OV.transpose() * (c.p_O.cast<double>() - radius * d);
      if (p_V.z() > 1e-6) outline.push_back(p_V.head<2>() / p_V.z());
    }
    if (outline.size() < 3) continue;
    Eigen::Vector2d mean = Eigen::Vector2d::Zero();
    for (const auto& p : outline) mean += p;
    mean /= double(outline.size());
    std::sort(outline.begin(), outline.end(), [&](const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
      return std::atan2(a.y() - mean.y(), a.x() - mean.x()) < std::atan2(b.y() - mean.y(), b.x() - mean.x());
    });
    for (std::size_t k = 0; k < outline.size(); ++k) {
      const auto& a = outline[k];
      const auto& b = outline[(k + 1) % outline.size()];
      view.area += 0.5 * (a.x() * b.y() - b.x() * a.y());
    }
    view.area = std::abs(view.area);
    if (view.area > 0) object.views.push_back(view);
  }
  object.tracker_index = impl_->tracker.addObject(std::to_string(obj_id), std::move(view_model));
  impl_->objects.push_back(std::move(object));
}

std::vector<Detection> RgbLocalizer::detect(const RgbdFrame& frame) { return impl_->detect(frame); }

std::vector<Detection> RgbLocalizer::localize(const LocalizerInput& input) {
  require(input.frame != nullptr, "RgbLocalizer::localize: no frame");
  return impl_->detect(*input.frame);
}

double RgbLocalizer::lastMilliseconds() const { return impl_->last_ms; }

}  // namespace poseservo
