#pragma once
/// Localizers: find known objects in one frame, slowly and without a prior. The OLT scheduler is
/// templated on any type with `std::vector<Detection> localize(const LocalizerInput&)`; the
/// abstract `Localizer` is the run-time-polymorphic form (plug-ins). `ReplayLocalizer` stands in
/// for a learned one: it returns the ground truth corrupted by recorded errors of a real
/// localizer (CosyPose on YCB-Video) and misses detections as often as it did.
#include <array>
#include <concepts>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "poseservo/core/se3.hpp"
#include "poseservo/perception/rgbd_frame.hpp"

namespace poseservo {

class ConfigMap;

/// One object found in a frame.
struct Detection {
  int obj_id = 0;
  SE3d X_CO;
  double score = 1.0;  ///< higher = more confident
};

/// Prior knowledge a localization may use (a tracker's last pose, a detector's box): the PPF
/// localizer looks only around it and tries the pose; a plug-in passes it to its server.
struct LocalizerHint {
  int obj_id = 0;
  std::optional<std::array<int, 4>> box;  ///< x, y, width, height in pixels
  std::optional<SE3d> X_CO;               ///< initial pose
};

/// What a localizer is given: the frame and where it sits in the stream.
struct LocalizerInput {
  std::uint64_t frame_index = 0;
  std::shared_ptr<const RgbdFrame> frame;
};

template <class L>
concept LocalizerLike = requires(L& localizer, const LocalizerInput& input) {
  { localizer.localize(input) } -> std::convertible_to<std::vector<Detection>>;
};

/// Run-time interface for localizers chosen at run time (an out-of-process plug-in, say).
class Localizer {
 public:
  virtual ~Localizer() = default;
  /// May throw; may take long. Detections with non-finite poses are dropped by the caller.
  virtual std::vector<Detection> localize(const LocalizerInput& input) = 0;
};

/// Any LocalizerLike (PpfLocalizer, RgbLocalizer, ReplayLocalizer, your own) behind the run-time
/// interface, for the components that take a `Localizer&` (ServoRuntime). Holds a reference.
template <LocalizerLike L>
class LocalizerRef final : public Localizer {
 public:
  explicit LocalizerRef(L& localizer) : localizer_(localizer) {}
  std::vector<Detection> localize(const LocalizerInput& input) override { return localizer_.localize(input); }

 private:
  L& localizer_;
};

/// Body-frame errors E = X_CO_gt^-1 X_CO_est of a real localizer, and how often it found nothing.
struct PoseErrorSamples {
  std::vector<SE3d> errors;
  double miss_rate = 0.0;
  std::string source;
};

/// Reads ground_truth/ and cosypose/ of `../shared/data/ycbv_keyframe_poses` (lines
/// `qw qx qy qz tx ty tz`, zeros = a miss). Tracks of YCB-Video objects with symmetries (ids 1, 13,
/// 16, 18, 19, 20, 21) are skipped unless `keep_symmetric`: their "errors" are mostly symmetry flips
/// that would be real errors on another object. Throws InputError naming the file and line.
PoseErrorSamples readKeyframeErrors(const std::string& dir, bool keep_symmetric = false);

/// Isotropic Gaussian errors (rotation angle and translation per axis), for when no recording is there.
PoseErrorSamples gaussianErrors(double rotation_sigma_rad, double translation_sigma_m, double miss_rate,
                                int count, std::uint64_t seed);

/// The errors a replayed localizer draws from: CosyPose's on YCB-Video when the reference data
/// (`sharedDataPath("ycbv_keyframe_poses")`) is there, else Gaussian errors of CosyPose's size
/// (2.9 deg / 7.1 mm mean, 1.5 % misses). `source` in the result says which.
PoseErrorSamples defaultLocalizerErrors();

struct ReplayLocalizerConfig {
  double latency = 0.25;  ///< s; a real-time run sleeps this long per call (virtual time models it)
  int seed = 1;
};
void readConfig(ConfigMap& map, ReplayLocalizerConfig& config);

/// Ground truth per frame index, corrupted by errors drawn from `samples` (deterministic for a seed).
/// Thread-safe: one thread may add ground truth while the localizer thread answers.
class ReplayLocalizer {
 public:
  ReplayLocalizer(PoseErrorSamples samples, ReplayLocalizerConfig config = {});
  void setGroundTruth(std::uint64_t frame_index, std::vector<Detection> truth);
  /// Real time: sleeps `latency`, then answers. Frames without ground truth give no detection.
  std::vector<Detection> localize(const LocalizerInput& input);
  /// The answer without the sleep (virtual time).
  std::vector<Detection> answer(std::uint64_t frame_index);
  const ReplayLocalizerConfig& config() const { return config_; }

 private:
  PoseErrorSamples samples_;
  ReplayLocalizerConfig config_;
  std::mutex mutex_;  // guards truth_
  std::map<std::uint64_t, std::vector<Detection>> truth_;
};

}  // namespace poseservo
