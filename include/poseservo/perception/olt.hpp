#pragma once
/// OLT: the asynchronous localizer + tracker with time-delay correction (the paper's scheme).
/// The main tracker follows every frame; a worker localizes one frame k0 at a time, then a
/// corrector (a second tracker instance) re-tracks the buffered frames k0+1..j until it has caught
/// up with the stream, and the main tracker is re-initialised from it before frame j+1. The
/// correction is matched to the stream by frame index (never by queue order).
///
/// Threads (real time, `start()`): the caller's thread runs `processFrame` (main tracker); one
/// worker runs localizer + corrector. They share only an SpscRingBuffer of frames (main -> worker,
/// overwrite-oldest: the worker may lose old frames, never block the main thread), a LatestValue
/// slot of corrections (worker -> main) and an atomic acknowledgement. Virtual time
/// (`runOltVirtual`): the same main and corrector code, scheduled by modelled costs, deterministic.
#include <atomic>
#include <cmath>
#include <cstdint>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "poseservo/core/latest_value.hpp"
#include "poseservo/core/ring_buffer.hpp"
#include "poseservo/perception/localizer.hpp"
#include "poseservo/perception/tracker.hpp"

namespace poseservo {

class ConfigMap;

struct OltConfig {
  int frame_history = 256;            ///< frames the worker keeps for catching up (oldest dropped)
  int max_catch_up_frames = 90;       ///< the corrector gives up (and the localizer restarts) beyond this
  double max_catch_up_seconds = 1.0;  ///< ... or after this long catching up
  /// m between the model middles (bounding-box centres) of a detection and a track of its object:
  /// a detection corrects the nearest track within this
  double association_distance = 0.1;
  int max_misses = 3;  ///< localizer answers without a lost track before it is dropped
  double min_detection_score = 0.0;
  bool reset_histograms = true;  ///< re-learn colour histograms at the corrected pose (else keep them)
  /// false: a correction lost by the main tracker's score on the corrected frame and by the
  /// corrector's own leaves a good track alone and gives a lost one only its pose (no new
  /// histograms); another replaces a track when the track is lost, or when, both scored on the
  /// corrected frame by the main tracker (Tracker::evaluate), the correction's quality or depth
  /// support beats the track's by `replace_margin`; a correction turned more than
  /// `max_replace_rotation` from the track must beat it by twice that, and replaces only a track
  /// whose quality is below `turn_quality` (a near-symmetric flip of the localizer beats a good
  /// track that is slightly off, and must not turn the object round); it then gives the track
  /// only its position when the correction does not beat that pose (its position, the track's
  /// rotation) on the frame: the frame cannot tell the two apart, and the smaller change wins;
  /// true: always (the paper's OLT).
  bool always_reinitialize = false;
  double replace_margin = 0.05;
  double max_replace_rotation = 0.35;  ///< rad
  double turn_quality = 0.8;           ///< a turned correction replaces only a track scored below this
  /// ... unless the localizer scored it at least this and the frame does not refute it (its
  /// quality there within replace_margin of the track's): the frame's colour and depth cannot tell
  /// a cylinder's label turned round from the right pose, a localizer with calibrated scores can
  /// (PpfLocalizer: 0.9). Above 1 (the default): never, for a localizer whose score means little.
  double trust_localizer_score = 2.0;
  bool refine_localization = true;  ///< the corrector first tracks the localized frame itself
  double localizer_timeout = 5.0;   ///< s: a slower answer is discarded as stale
};
void readConfig(ConfigMap& map, OltConfig& config);

enum class PoseSource { tracked, corrected, localized };
const char* poseSourceName(PoseSource source);

struct OltPose {
  int track_id = 0;
  int obj_id = 0;
  SE3d X_CO;
  double quality = 0.0;
  bool lost = true;
  PoseSource source = PoseSource::tracked;
  double latency = 0.0;  ///< s from processFrame's start to this output (modelled in virtual time)
};

struct OltOutput {
  std::uint64_t frame_index = 0;
  double time = 0.0;
  std::vector<OltPose> poses;  ///< active tracks; empty until the first localization lands
  double tracker_seconds = 0;  ///< spent in the main tracker's track()
  double total_seconds = 0;    ///< processFrame from start to publication (real time)
  bool corrected = false;      ///< a correction was applied before this frame
};

struct OltStats {
  long frames = 0;
  long localizer_calls = 0, localizer_failures = 0, localizer_timeouts = 0, localizer_empty = 0;
  long corrections_applied = 0, corrections_stale = 0, corrector_gave_up = 0, frames_dropped = 0;
  long tracks_replaced = 0, tracks_kept = 0;  ///< matched tracks re-initialised / kept (better quality)
};

/// A tracker that does not move poses (for OLT-NoTracker): same interface as Tracker.
class IdentityTracker {
 public:
  static constexpr bool judges_poses = false;  ///< OLT's arbitration: its scores mean nothing
  int addObject(const std::string& name, std::shared_ptr<const ViewModel> model);
  int objectCount() const { return int(poses_.size()); }
  void initialize(int object, const SE3d& X_CO, const RgbdFrame&) { setPose(object, X_CO); }
  void setPose(int object, const SE3d& X_CO);
  void setActive(int, bool) {}
  const std::vector<TrackedPose>& track(const RgbdFrame&) { return poses_; }
  /// Without a tracker nothing judges a pose: every pose scores 0 (lost), so corrections always win.
  TrackedPose evaluate(int, const SE3d& X_CO, const RgbdFrame&) const { return {X_CO, 0.0, true, 0, 0, 0}; }
  const std::vector<TrackedPose>& poses() const { return poses_; }

 private:
  std::vector<TrackedPose> poses_;
};

/// A frame in the stream.
struct IndexedFrame {
  std::uint64_t index = 0;
  std::shared_ptr<const RgbdFrame> frame;
};

/// The corrector's result: poses at frame `frame_index` (caught up from `localized_index`).
struct Correction {
  std::uint64_t serial = 0;  ///< 0 = none yet
  std::uint64_t localized_index = 0, frame_index = 0;
  std::vector<Detection> detections;     ///< score = the corrector's tracking quality
  std::vector<double> localizer_scores;  ///< the localizer's score of each detection (empty: unknown)
};

/// Models by object id (the view models of the objects a localizer may report).
using ViewModelLookup = std::function<std::shared_ptr<const ViewModel>(int obj_id)>;

/// Main-thread side: the main tracker and its tracks.
template <class TrackerT>
class OltMain {
 public:
  OltMain(TrackerT tracker, ViewModelLookup models, OltConfig config);
  /// Applies `c` (poses at the frame before `frame`): re-initialises, adds and drops tracks.
  void applyCorrection(const Correction& c, const RgbdFrame& corrected_frame);
  /// Tracks `frame` with every active track.
  void track(const IndexedFrame& frame, double latency_offset, OltOutput& out);
  TrackerT& tracker() { return tracker_; }
  long replaced() const { return replaced_; }
  long kept() const { return kept_; }

 private:
  /// What a track takes from a correction: a pose, and whether it learns its histograms afresh there.
  struct Replacement {
    SE3d X_CO;
    bool relearn = true;
  };
  /// The arbitration of applyCorrection: what the track at `object` takes from detection `d` (the
  /// detection's pose, or its position with the track's rotation), or none to keep the track.
  std::optional<Replacement> arbitrate(int object, const Detection& d, double localizer_score,
                                       const RgbdFrame& corrected_frame);
  /// The track a detection corrects: the unmatched active track of its object whose middle is
  /// nearest the detection's, within association_distance; else a dropped track of that object
  /// (re-acquisition); -1: a new track.
  int associate(const Detection& d, const std::vector<bool>& matched);
  struct Track {
    int obj_id = 0, misses = 0;
    bool active = true;
    PoseSource next_source = PoseSource::localized;
  };
  TrackerT tracker_;
  ViewModelLookup models_;
  OltConfig config_;
  std::vector<Track> tracks_;               // by tracker object index
  std::map<int, Eigen::Vector3d> centers_;  // by object id: the middle of its model, in O
  long replaced_ = 0, kept_ = 0;
};

/// Worker side: initialises a fresh tracker from detections at frame k0 and re-tracks later frames.
template <class TrackerT>
class OltCorrector {
 public:
  OltCorrector(std::function<TrackerT()> factory, ViewModelLookup models, bool refine = true);
  void start(const std::vector<Detection>& detections, const IndexedFrame& localized);
  void track(const IndexedFrame& frame);
  Correction result() const;
  std::uint64_t frameIndex() const { return frame_index_; }
  std::uint64_t localizedIndex() const { return localized_index_; }

 private:
  std::function<TrackerT()> factory_;
  ViewModelLookup models_;
  bool refine_ = true;
  std::optional<TrackerT> tracker_;
  std::vector<Detection> detections_;
  std::vector<double> localizer_scores_;
  std::uint64_t localized_index_ = 0, frame_index_ = 0;
};

/// Real-time OLT scheduler over a localizer (any LocalizerLike, called from the worker thread)
/// and a tracker type (Tracker or IdentityTracker).
template <class LocalizerT, class TrackerT>
class OltScheduler {
 public:
  OltScheduler(LocalizerT& localizer, std::function<TrackerT()> factory, ViewModelLookup models,
               OltConfig config = {});
  ~OltScheduler();
  OltScheduler(const OltScheduler&) = delete;
  OltScheduler& operator=(const OltScheduler&) = delete;

  /// Starts / stops the worker thread (stop joins it; the destructor stops).
  void start();
  void stop();
  /// Main thread, once per camera frame: applies a correction that is for the previous frame,
  /// tracks this one, publishes the output (also in `latest()`). Never waits for the worker.
  const OltOutput& processFrame(std::shared_ptr<const RgbdFrame> frame);
  /// The newest output, for a consumer on another thread (single reader).
  LatestValue<OltOutput>& latest() { return latest_; }
  /// Counters; call from the main thread (or after stop()).
  OltStats stats() const;

 private:
  void workerLoop();
  bool drain(std::deque<IndexedFrame>& frames);
  LocalizerT& localizer_;
  OltConfig config_;
  OltMain<TrackerT> main_;
  OltCorrector<TrackerT> corrector_;
  SpscRingBuffer<IndexedFrame> history_;
  LatestValue<Correction> corrections_;
  LatestValue<OltOutput> latest_;
  std::atomic<std::uint64_t> acknowledged_{0};
  std::atomic<bool> running_{false};
  std::thread worker_;
  std::uint64_t next_index_ = 0, last_serial_ = 0;
  std::shared_ptr<const RgbdFrame> previous_frame_;
  OltOutput output_;
  // Counters: written by one thread each, read by stats().
  std::atomic<long> frames_{0}, applied_{0}, stale_{0}, dropped_{0};
  std::atomic<long> calls_{0}, failures_{0}, timeouts_{0}, empty_{0}, gave_up_{0};
};

/// Modelled durations for virtual time (s).
struct VirtualTimeCosts {
  double localizer = 0.25;         ///< per localization
  double corrector_frame = 0.002;  ///< per frame re-tracked by the corrector
  double tracker_frame = 0.001;    ///< main tracker, per frame (output latency)
};

/// Deterministic OLT in virtual time, frame by frame (for closed loops that make their frames as
/// they go): frames arrive at their `time`; the localizer starts on the first frame and again as
/// soon as the corrector is done, each answer taking costs.localizer; the corrector re-tracks the
/// frames that have arrived at costs.corrector_frame each. One thread; no wall clock.
template <class TrackerT>
class OltVirtual {
 public:
  OltVirtual(std::function<std::vector<Detection>(std::uint64_t)> localize, std::function<TrackerT()> factory,
             ViewModelLookup models, OltConfig config, VirtualTimeCosts costs);
  /// Frames in time order; the frame's index in the stream is the number of frames before it.
  const OltOutput& processFrame(std::shared_ptr<const RgbdFrame> frame);
  const OltStats& stats() const;

 private:
  enum class Worker { waiting, localizing, catching_up, published };
  void advance(double until);
  const std::shared_ptr<const RgbdFrame>& frame(std::uint64_t index) const;
  std::function<std::vector<Detection>(std::uint64_t)> localize_;
  OltConfig config_;
  VirtualTimeCosts costs_;
  OltMain<TrackerT> main_;
  OltCorrector<TrackerT> corrector_;
  std::deque<std::shared_ptr<const RgbdFrame>> frames_;  // the last frame_history frames
  std::uint64_t first_index_ = 0, job_ = 0;
  Worker worker_ = Worker::waiting;
  double job_start_ = 0, answer_at_ = 0, clock_ = 0;
  Correction pending_;
  OltStats stats_;
  OltOutput output_;
};

/// Deterministic OLT over a recorded stream: frames arrive at their `time`; the localizer starts
/// on frame 0 and again as soon as the corrector is done, each answer taking costs.localizer; the
/// corrector re-tracks the frames that have arrived at costs.corrector_frame each.
template <class TrackerT>
std::vector<OltOutput> runOltVirtual(const std::vector<std::shared_ptr<const RgbdFrame>>& frames,
                                     const std::function<std::vector<Detection>(std::uint64_t)>& localize,
                                     const std::function<TrackerT()>& factory, const ViewModelLookup& models,
                                     const OltConfig& config, const VirtualTimeCosts& costs,
                                     OltStats* stats = nullptr);

}  // namespace poseservo

#include "poseservo/perception/olt.hxx"

namespace poseservo {
extern template class OltMain<Tracker>;
extern template class OltMain<IdentityTracker>;
extern template class OltCorrector<Tracker>;
extern template class OltCorrector<IdentityTracker>;
extern template class OltScheduler<Localizer, Tracker>;
extern template class OltScheduler<ReplayLocalizer, Tracker>;
extern template class OltVirtual<Tracker>;
extern template class OltVirtual<IdentityTracker>;
}  // namespace poseservo
