#include "poseservo/perception/olt.hpp"

#include "poseservo/core/config.hpp"

namespace poseservo {

void readConfig(ConfigMap& map, OltConfig& c) {
  map.field("frame_history", c.frame_history, Range::closed(1, 100000))
      .field("max_catch_up_frames", c.max_catch_up_frames, Range::closed(0, 100000))
      .field("max_catch_up_seconds", c.max_catch_up_seconds, Range::atLeast(0))
      .field("association_distance", c.association_distance, Range::positive(100))
      .field("max_misses", c.max_misses, Range::closed(0, 1000000))
      .field("min_detection_score", c.min_detection_score, Range::unit())
      .field("reset_histograms", c.reset_histograms)
      .field("always_reinitialize", c.always_reinitialize)
      .field("replace_margin", c.replace_margin, Range::closed(0, 1))
      .field("max_replace_rotation", c.max_replace_rotation, Range::closed(0, 3.2))
      .field("turn_quality", c.turn_quality, Range::closed(0, 1))
      .field("trust_localizer_score", c.trust_localizer_score, Range::atLeast(0))
      .field("refine_localization", c.refine_localization)
      .field("localizer_timeout", c.localizer_timeout, Range::positive(3600));
}

const char* poseSourceName(PoseSource source) {
  switch (source) {
    case PoseSource::tracked:
      return "tracked";
    case PoseSource::corrected:
      return "corrected";
    case PoseSource::localized:
      return "localized";
  }
  return "?";
}

int IdentityTracker::addObject(const std::string& name, std::shared_ptr<const ViewModel> model) {
  require(model != nullptr, "IdentityTracker::addObject(", name, "): no model");
  poses_.emplace_back();
  return int(poses_.size() - 1);
}

void IdentityTracker::setPose(int object, const SE3d& X_CO) {
  require(object >= 0 && object < objectCount(), "IdentityTracker: no object ", object);
  X_CO.requireFinite("IdentityTracker::setPose: X_CO");
  poses_[std::size_t(object)] = {X_CO, 1.0, false, 0.0, 0.0, 1.0};
}

// The two trackers every user has; other tracker types instantiate the templates themselves.
template class OltMain<Tracker>;
template class OltMain<IdentityTracker>;
template class OltCorrector<Tracker>;
template class OltCorrector<IdentityTracker>;
template class OltScheduler<Localizer, Tracker>;
template class OltScheduler<ReplayLocalizer, Tracker>;
template class OltVirtual<Tracker>;
template class OltVirtual<IdentityTracker>;
template std::vector<OltOutput> runOltVirtual<Tracker>(
    const std::vector<std::shared_ptr<const RgbdFrame>>&,
    const std::function<std::vector<Detection>(std::uint64_t)>&, const std::function<Tracker()>&,
    const ViewModelLookup&, const OltConfig&, const VirtualTimeCosts&, OltStats*);
template std::vector<OltOutput> runOltVirtual<IdentityTracker>(
    const std::vector<std::shared_ptr<const RgbdFrame>>&,
    const std::function<std::vector<Detection>(std::uint64_t)>&, const std::function<IdentityTracker()>&,
    const ViewModelLookup&, const OltConfig&, const VirtualTimeCosts&, OltStats*);

}  // namespace poseservo
