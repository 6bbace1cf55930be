#pragma once
/// RGB-only localizer, the weaker mode for cameras without depth: the object's colours segment
/// the image (hue-saturation histograms of the model's texture against the whole image), each
/// blob gives a viewing ray and, with the silhouette area of each view of the object, a distance;
/// orientations from the view sphere and in-plane turns are ranked by how well the model's colours
/// correlate with the image, and the best few are refined by region (colour-contour) tracking.
/// Without depth the distance is only as good as the segmentation: expect centimetres of depth
/// error and rotations confused between similar-looking sides (docs/LOCALIZER.md).
#include <memory>
#include <vector>

#include "poseservo/core/camera.hpp"
#include "poseservo/perception/localizer.hpp"
#include "poseservo/perception/ppf_localizer.hpp"
#include "poseservo/perception/tracker.hpp"
#include "poseservo/perception/view_model.hpp"

namespace poseservo {

class ConfigMap;

/// readConfig keys = field names.
struct RgbLocalizerConfig {
  int hue_bins = 18, saturation_bins = 8;
  double min_saturation = 0.15;                    ///< greyer pixels carry no hue and are never the object
  double min_blob_fraction = 0.1;                  ///< blob area / expected silhouette area at max_distance
  double min_distance = 0.25, max_distance = 1.5;  ///< m, distances considered
  int blobs_per_object = 2;
  int view_stride = 8;  ///< every n-th view of the view model is a candidate orientation
  int in_plane_steps = 12;
  int refined_candidates = 4;  ///< best orientations refined by tracking
  int tracking_iterations = 3;
  double min_score = 0.5;
  TrackerConfig tracker{};  ///< its depth modality is switched off
};
void readConfig(ConfigMap& map, RgbLocalizerConfig& config);

class RgbLocalizer {
 public:
  explicit RgbLocalizer(const PinholeCamerad& camera, const RgbLocalizerConfig& config = {});
  ~RgbLocalizer();
  RgbLocalizer(RgbLocalizer&&) noexcept;
  RgbLocalizer& operator=(RgbLocalizer&&) noexcept;

  /// `model` supplies the colour points, `view_model` the views and silhouettes.
  void addObject(int obj_id, std::shared_ptr<const PpfModel> model,
                 std::shared_ptr<const ViewModel> view_model);
  /// At most one detection per object (the best blob). Throws InvalidArgument for an empty or
  /// mis-sized colour image; ignores depth.
  std::vector<Detection> detect(const RgbdFrame& frame);
  std::vector<Detection> localize(const LocalizerInput& input);
  double lastMilliseconds() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace poseservo
