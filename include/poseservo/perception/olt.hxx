#pragma once
// Template bodies of olt.hpp.
#include <algorithm>
#include <chrono>
#include <optional>

#include <Eigen/Geometry>

#include "poseservo/core/error.hpp"
#include "poseservo/core/log.hpp"
#include "poseservo/perception/view_model.hpp"

namespace poseservo {

namespace olt_detail {
inline bool usable(const Detection& d, double min_score) {
  return d.X_CO.allFinite() && std::isfinite(d.score) && d.score >= min_score;
}
inline double seconds(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}
/// Middle of the bounding box of the surface points of every 8th view, in O: the point by which
/// OLT matches detections to tracks (an object's origin may lie far from its middle, and a flip
/// about the middle moves the origin by up to the object's size).
inline Eigen::Vector3d modelCenter(const ViewModel& model) {
  Eigen::AlignedBox3f box;
  const auto& views = model.views();
  for (std::size_t v = 0; v < views.size(); v += 8)
    for (const SurfacePoint& s : views[v].surface) box.extend(s.p_O);
  return box.isEmpty() ? Eigen::Vector3d::Zero() : Eigen::Vector3d(box.center().cast<double>());
}
/// Whether TrackerT's evaluate() tells good poses from bad (IdentityTracker's does not).
template <class TrackerT>
constexpr bool judgesPoses() {
  if constexpr (requires { TrackerT::judges_poses; })
    return TrackerT::judges_poses;
  else
    return true;
}
}  // namespace olt_detail

// ---- OltMain -------------------------------------------------------------------------------

template <class TrackerT>
OltMain<TrackerT>::OltMain(TrackerT tracker, ViewModelLookup models, OltConfig config)
    : tracker_(std::move(tracker)), models_(std::move(models)), config_(config) {}

template <class TrackerT>
void OltMain<TrackerT>::applyCorrection(const Correction& c, const RgbdFrame& corrected_frame) {
  std::vector<bool> matched(tracks_.size(), false);
  require(c.localizer_scores.empty() || c.localizer_scores.size() == c.detections.size(),
          "OltMain::applyCorrection: ", c.localizer_scores.size(), " localizer scores for ",
          c.detections.size(), " detections");
  std::vector<std::size_t> order(c.detections.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    return c.detections[a].score > c.detections[b].score;
  });
  const PoseSource source = c.frame_index > c.localized_index ? PoseSource::corrected : PoseSource::localized;
  for (const std::size_t k : order) {
    const Detection& d = c.detections[k];
    const double localizer_score = c.localizer_scores.empty() ? 0.0 : c.localizer_scores[k];
    int best = associate(d, matched);
    if (best < 0) {
      const auto model = models_(d.obj_id);
      if (!model) continue;  // an object this process cannot track
      best = tracker_.addObject("obj_" + std::to_string(d.obj_id), model);
      tracks_.push_back({d.obj_id, 0, true, source});
      matched.push_back(false);
    }
    Track& track = tracks_[std::size_t(best)];
    matched[std::size_t(best)] = true;
    track.misses = 0;
    // Arbitration: both candidates are scored on the corrected frame by the main tracker's measure
    // (its histograms, TrackQualityConfig). A good track is kept unless the correction explains
    // that frame better, by replace_margin in quality or in depth support (the term its colour
    // histograms cannot bias when they have learnt a drifted track's surroundings); a correction
    // turned further than max_replace_rotation from a good track must beat it too.
    Replacement replacement{d.X_CO};
    if (track.active && !config_.always_reinitialize) {
      const std::optional<Replacement> chosen = arbitrate(best, d, localizer_score, corrected_frame);
      if (!chosen) {
        ++kept_;
        continue;
      }
      replacement = *chosen;
    }
    ++replaced_;
    if ((config_.reset_histograms && replacement.relearn) || !track.active)
      tracker_.initialize(best, replacement.X_CO, corrected_frame);
    else
      tracker_.setPose(best, replacement.X_CO);
    tracker_.setActive(best, true);
    track.active = true, track.misses = 0, track.next_source = source;
  }
  // Tracks the localizer did not see: dropped once they are lost and missed repeatedly.
  for (std::size_t i = 0; i < tracks_.size(); ++i) {
    if (matched[i] || !tracks_[i].active) continue;
    ++tracks_[i].misses;
    if (tracks_[i].misses >= config_.max_misses && tracker_.poses()[i].lost) {
      tracks_[i].active = false;
      tracker_.setActive(int(i), false);
    }
  }
}

template <class TrackerT>
int OltMain<TrackerT>::associate(const Detection& d, const std::vector<bool>& matched) {
  auto center = centers_.find(d.obj_id);
  if (center == centers_.end()) {
    const auto model = models_(d.obj_id);
    center =
        centers_.emplace(d.obj_id, model ? olt_detail::modelCenter(*model) : Eigen::Vector3d::Zero()).first;
  }
  const Eigen::Vector3d c_detection = d.X_CO * center->second;
  int best = -1, dropped = -1;
  double best_distance = config_.association_distance;
  for (std::size_t i = 0; i < tracks_.size(); ++i) {
    if (matched[i] || tracks_[i].obj_id != d.obj_id) continue;
    if (!tracks_[i].active) {
      if (dropped < 0) dropped = int(i);
      continue;
    }
    const double distance = (tracker_.poses()[i].X_CO * center->second - c_detection).norm();
    if (distance < best_distance) best_distance = distance, best = int(i);
  }
  if (best < 0) best = dropped;
  return best;
}

template <class TrackerT>
auto OltMain<TrackerT>::arbitrate(int object, const Detection& d, double localizer_score,
                                  const RgbdFrame& corrected_frame) -> std::optional<Replacement> {
  const TrackedPose& current = tracker_.poses()[std::size_t(object)];
  const SE3d X_CO_track = current.X_CO;
  const TrackedPose theirs = tracker_.evaluate(object, d.X_CO, corrected_frame);
  // A correction lost by both measures, the main tracker's on this frame and the corrector's own
  // (it lost the object while catching up), does not replace a track that is not lost, and gives
  // a lost one only its pose, not new histograms: learnt at a wrong pose they would teach the
  // track the background, while the correction is still nearer than a pose lost frames ago.
  // (The main tracker's measure alone may have learnt a lost track's surroundings and refuse a
  // right correction.)
  if constexpr (olt_detail::judgesPoses<TrackerT>())
    if (theirs.lost && d.score < tracker_.config().quality.lost_threshold) {
      if (!current.lost) return std::nullopt;
      return Replacement{d.X_CO, false};
    }
  if (current.lost) return Replacement{d.X_CO};
  const TrackedPose mine = tracker_.evaluate(object, X_CO_track, corrected_frame);
  if (mine.lost) return Replacement{d.X_CO};
  const double turn = (X_CO_track.rotation().inverse() * d.X_CO.rotation()).log().norm();
  const bool turned = turn > config_.max_replace_rotation;
  // A localizer sure of the turn, on a frame that does not refute it: the frame cannot judge the
  // turn (a label round a can), the localizer's calibrated score can.
  if (turned && localizer_score >= config_.trust_localizer_score &&
      theirs.quality + config_.replace_margin >= mine.quality)
    return Replacement{d.X_CO};
  const double margin = config_.replace_margin * (turned ? 2.0 : 1.0);
  const auto beats = [margin](const TrackedPose& a, const TrackedPose& b) {
    return a.quality > b.quality + margin || a.depth_support > b.depth_support + margin;
  };
  if (!beats(theirs, mine)) return std::nullopt;
  if (!turned) return Replacement{d.X_CO};
  // A turned correction that scores better turns only a doubtful track round. The frame does not
  // tell a near-symmetric flip from the right pose: the flip, caught up by the corrector, beats a
  // good track that is a millimetre or a degree off, and turning the object round swings an arm
  // that servos on it.
  if (mine.quality >= config_.turn_quality) return std::nullopt;
  // A doubtful track is often right in rotation and off in position (a first localization refined
  // into a neighbouring minimum). The correction's position with the track's rotation, when the
  // frame cannot tell it from the correction, is the smaller change.
  const SE3d X_CO_moved(X_CO_track.rotation(), d.X_CO.translation());
  const TrackedPose moved = tracker_.evaluate(object, X_CO_moved, corrected_frame);
  if (!moved.lost && !beats(theirs, moved)) return Replacement{X_CO_moved};
  return Replacement{d.X_CO};
}

template <class TrackerT>
void OltMain<TrackerT>::track(const IndexedFrame& frame, double latency_offset, OltOutput& out) {
  const auto start = std::chrono::steady_clock::now();
  out.frame_index = frame.index;
  out.time = frame.frame->time;
  out.poses.clear();
  out.tracker_seconds = 0;
  if (tracks_.empty()) return;
  const auto& poses = tracker_.track(*frame.frame);
  out.tracker_seconds = olt_detail::seconds(start);
  const double latency = latency_offset + out.tracker_seconds;
  for (std::size_t i = 0; i < tracks_.size(); ++i) {
    if (!tracks_[i].active) continue;
    const TrackedPose& p = poses[i];
    out.poses.push_back(
        {int(i), tracks_[i].obj_id, p.X_CO, p.quality, p.lost, tracks_[i].next_source, latency});
    tracks_[i].next_source = PoseSource::tracked;
  }
}

// ---- OltCorrector --------------------------------------------------------------------------

template <class TrackerT>
OltCorrector<TrackerT>::OltCorrector(std::function<TrackerT()> factory, ViewModelLookup models, bool refine)
    : factory_(std::move(factory)), models_(std::move(models)), refine_(refine) {}

template <class TrackerT>
void OltCorrector<TrackerT>::start(const std::vector<Detection>& detections, const IndexedFrame& localized) {
  tracker_.emplace(factory_());
  detections_.clear();
  localizer_scores_.clear();
  for (const Detection& d : detections) {
    const auto model = models_(d.obj_id);
    if (!model) continue;
    const int id = tracker_->addObject("obj_" + std::to_string(d.obj_id), model);
    tracker_->initialize(id, d.X_CO, *localized.frame);
    detections_.push_back(d);
    localizer_scores_.push_back(d.score);
  }
  localized_index_ = frame_index_ = localized.index;
  // Refine the localizations on their own frame; this also measures their quality.
  if (refine_ && !detections_.empty()) {
    const auto& poses = tracker_->track(*localized.frame);
    for (std::size_t i = 0; i < detections_.size(); ++i)
      detections_[i].X_CO = poses[i].X_CO, detections_[i].score = poses[i].quality;
  }
}

template <class TrackerT>
void OltCorrector<TrackerT>::track(const IndexedFrame& frame) {
  require(tracker_.has_value(), "OltCorrector::track before start");
  if (!detections_.empty()) {
    const auto& poses = tracker_->track(*frame.frame);
    for (std::size_t i = 0; i < detections_.size(); ++i)
      detections_[i].X_CO = poses[i].X_CO, detections_[i].score = poses[i].quality;
  }
  frame_index_ = frame.index;
}

template <class TrackerT>
Correction OltCorrector<TrackerT>::result() const {
  Correction c;
  c.localized_index = localized_index_;
  c.frame_index = frame_index_;
  c.detections = detections_;
  c.localizer_scores = localizer_scores_;
  return c;
}

// ---- OltScheduler (real time) --------------------------------------------------------------

template <class LocalizerT, class TrackerT>
OltScheduler<LocalizerT, TrackerT>::OltScheduler(LocalizerT& localizer, std::function<TrackerT()> factory,
                                                 ViewModelLookup models, OltConfig config)
    : localizer_(localizer),
      config_(config),
      main_(factory(), models, config),
      corrector_(factory, models, config.refine_localization),
      history_(std::size_t(std::max(4, config.frame_history)), OverflowPolicy::overwrite_oldest) {
  require(
      config.frame_history >= 2 && config.max_catch_up_frames >= 1 && config.max_catch_up_seconds > 0,
      "OltConfig: frame_history >= 2, max_catch_up_frames >= 1 and max_catch_up_seconds > 0 are required");
}

template <class LocalizerT, class TrackerT>
OltScheduler<LocalizerT, TrackerT>::~OltScheduler() {
  stop();
}

template <class LocalizerT, class TrackerT>
void OltScheduler<LocalizerT, TrackerT>::start() {
  if (running_.exchange(true)) return;
  worker_ = std::thread([this] { workerLoop(); });
}

template <class LocalizerT, class TrackerT>
void OltScheduler<LocalizerT, TrackerT>::stop() {
  running_.store(false);
  if (worker_.joinable()) worker_.join();
}

template <class LocalizerT, class TrackerT>
const OltOutput& OltScheduler<LocalizerT, TrackerT>::processFrame(std::shared_ptr<const RgbdFrame> frame) {
  require(frame != nullptr, "OltScheduler::processFrame: null frame");
  const auto start = std::chrono::steady_clock::now();
  const IndexedFrame indexed{next_index_++, frame};
  if (history_.push(indexed) == PushResult::dropped_oldest) dropped_.fetch_add(1, std::memory_order_relaxed);
  // A correction counts only for the frame just before this one: poses are matched by index.
  bool corrected = false;
  if (corrections_.refresh()) {
    const Correction& c = corrections_.current();
    if (c.serial != last_serial_) {
      last_serial_ = c.serial;
      if (indexed.index > 0 && c.frame_index == indexed.index - 1 && previous_frame_) {
        main_.applyCorrection(c, *previous_frame_);
        corrected = true;
        acknowledged_.store(c.serial, std::memory_order_release);
        applied_.fetch_add(1, std::memory_order_relaxed);
      } else {
        stale_.fetch_add(1, std::memory_order_relaxed);
      }
    }
  }
  main_.track(indexed, olt_detail::seconds(start), output_);
  output_.corrected = corrected;
  previous_frame_ = std::move(frame);
  output_.total_seconds = olt_detail::seconds(start);
  frames_.fetch_add(1, std::memory_order_relaxed);
  latest_.write(output_);
  return output_;
}

template <class LocalizerT, class TrackerT>
bool OltScheduler<LocalizerT, TrackerT>::drain(std::deque<IndexedFrame>& frames) {
  bool any = false;
  IndexedFrame f;
  while (history_.pop(f)) {
    frames.push_back(std::move(f)), any = true;
    while (int(frames.size()) > config_.frame_history) frames.pop_front();
  }
  return any;
}

template <class LocalizerT, class TrackerT>
void OltScheduler<LocalizerT, TrackerT>::workerLoop() {
  using namespace std::chrono_literals;
  std::deque<IndexedFrame> frames;
  std::uint64_t serial = 0;
  auto next_after = [&](std::uint64_t index) -> const IndexedFrame* {
    for (const auto& f : frames)
      if (f.index == index + 1) return &f;
    return nullptr;
  };
  while (running_.load()) {
    drain(frames);
    if (frames.empty()) {
      std::this_thread::sleep_for(200us);
      continue;
    }
    const IndexedFrame localized = frames.back();
    std::vector<Detection> detections;
    const auto start = std::chrono::steady_clock::now();
    calls_.fetch_add(1, std::memory_order_relaxed);
    try {
      detections = localizer_.localize({localized.index, localized.frame});
    } catch (const std::exception& e) {
      failures_.fetch_add(1, std::memory_order_relaxed);
      log::warn("OLT: the localizer failed on frame ", localized.index, ": ", e.what());
      std::this_thread::sleep_for(1ms);  // a localizer that fails at once must not spin
      continue;
    }
    if (olt_detail::seconds(start) > config_.localizer_timeout) {
      timeouts_.fetch_add(1, std::memory_order_relaxed);
      continue;
    }
    std::erase_if(detections,
                  [&](const Detection& d) { return !olt_detail::usable(d, config_.min_detection_score); });
    if (detections.empty()) empty_.fetch_add(1, std::memory_order_relaxed);
    // Catch up through the buffered frames, then hand over; keep up until the main thread takes it.
    corrector_.start(detections, localized);
    const auto catch_up_start = std::chrono::steady_clock::now();
    bool gave_up = false;
    const std::uint64_t first_serial = serial + 1;
    for (;;) {
      if (!running_.load()) return;
      // Taken by the main thread (perhaps while we looked at a newer frame): done.
      if (serial >= first_serial && acknowledged_.load(std::memory_order_acquire) == serial) break;
      drain(frames);
      if (const IndexedFrame* next = next_after(corrector_.frameIndex())) {
        corrector_.track(*next);
        if (int(corrector_.frameIndex() - corrector_.localizedIndex()) > config_.max_catch_up_frames ||
            olt_detail::seconds(catch_up_start) > config_.max_catch_up_seconds) {
          gave_up = true;
          break;
        }
        continue;
      }
      if (frames.empty() || frames.back().index < corrector_.frameIndex()) {  // history overran us
        gave_up = true;
        break;
      }
      Correction c = corrector_.result();
      c.serial = ++serial;
      corrections_.write(std::move(c));
      // Wait for the main thread; if a newer frame arrives first, track it and publish again.
      while (running_.load() && acknowledged_.load(std::memory_order_acquire) != serial) {
        drain(frames);
        if (next_after(corrector_.frameIndex())) break;
        if (olt_detail::seconds(catch_up_start) > config_.max_catch_up_seconds) {
          gave_up = true;
          break;
        }
        std::this_thread::sleep_for(100us);
      }
      if (gave_up || acknowledged_.load(std::memory_order_acquire) == serial || !running_.load()) break;
    }
    if (gave_up) gave_up_.fetch_add(1, std::memory_order_relaxed);
  }
}

template <class LocalizerT, class TrackerT>
OltStats OltScheduler<LocalizerT, TrackerT>::stats() const {
  OltStats s;
  s.frames = frames_.load(), s.corrections_applied = applied_.load(), s.corrections_stale = stale_.load();
  s.frames_dropped = dropped_.load(), s.localizer_calls = calls_.load(),
  s.localizer_failures = failures_.load();
  s.tracks_replaced = main_.replaced(), s.tracks_kept = main_.kept();  // main-thread counters
  s.localizer_timeouts = timeouts_.load(), s.localizer_empty = empty_.load(),
  s.corrector_gave_up = gave_up_.load();
  return s;
}

// ---- Virtual time ---------------------------------------------------------------------------

template <class TrackerT>
OltVirtual<TrackerT>::OltVirtual(std::function<std::vector<Detection>(std::uint64_t)> localize,
                                 std::function<TrackerT()> factory, ViewModelLookup models, OltConfig config,
                                 VirtualTimeCosts costs)
    : localize_(std::move(localize)),
      config_(config),
      costs_(costs),
      main_(factory(), models, config),
      corrector_(factory, models, config.refine_localization) {
  require(costs.localizer >= 0 && costs.corrector_frame > 0 && costs.tracker_frame >= 0,
          "VirtualTimeCosts: localizer >= 0, corrector_frame > 0 and tracker_frame >= 0 are required");
}

template <class TrackerT>
const std::shared_ptr<const RgbdFrame>& OltVirtual<TrackerT>::frame(std::uint64_t index) const {
  return frames_[std::size_t(index - first_index_)];
}

template <class TrackerT>
void OltVirtual<TrackerT>::advance(double until) {
  const std::uint64_t last = first_index_ + frames_.size() - 1;
  for (;;) {
    switch (worker_) {
      case Worker::waiting: {  // the localizer takes the newest frame when it starts
        if (job_start_ > until) return;
        std::uint64_t newest = std::max(first_index_, job_);
        while (newest < last && frame(newest + 1)->time <= job_start_) ++newest;
        job_ = newest, answer_at_ = job_start_ + costs_.localizer, worker_ = Worker::localizing;
        break;
      }
      case Worker::localizing: {
        if (answer_at_ > until) return;
        ++stats_.localizer_calls;
        std::vector<Detection> detections = localize_(job_);
        std::erase_if(detections, [&](const Detection& d) {
          return !olt_detail::usable(d, config_.min_detection_score);
        });
        if (detections.empty()) ++stats_.localizer_empty;
        corrector_.start(detections, {job_, frame(job_)});
        clock_ = answer_at_ + (config_.refine_localization ? costs_.corrector_frame : 0.0);
        worker_ = Worker::catching_up;
        break;
      }
      case Worker::catching_up: {
        const std::uint64_t j = corrector_.frameIndex();
        if (j < first_index_) {  // the history overran the corrector
          ++stats_.corrector_gave_up, job_start_ = clock_, worker_ = Worker::waiting;
          break;
        }
        if (j < last && frame(j + 1)->time <= clock_) {
          corrector_.track({j + 1, frame(j + 1)});
          clock_ += costs_.corrector_frame;
          if (int(j + 1 - corrector_.localizedIndex()) > config_.max_catch_up_frames ||
              clock_ - answer_at_ > config_.max_catch_up_seconds) {
            ++stats_.corrector_gave_up, job_start_ = clock_, worker_ = Worker::waiting;
          }
          break;
        }
        // Caught up if the next frame comes after the clock; undecided until that frame exists.
        if (j == last && clock_ > frame(last)->time) return;
        pending_ = corrector_.result();
        worker_ = Worker::published;
        break;
      }
      case Worker::published:
        return;
    }
  }
}

template <class TrackerT>
const OltOutput& OltVirtual<TrackerT>::processFrame(std::shared_ptr<const RgbdFrame> frame_in) {
  require(frame_in != nullptr, "OltVirtual::processFrame: null frame");
  require(frames_.empty() || frame_in->time >= frames_.back()->time,
          "OltVirtual::processFrame: frames must come in time order");
  if (frames_.empty()) job_start_ = frame_in->time;
  frames_.push_back(std::move(frame_in));
  while (int(frames_.size()) > std::max(2, config_.frame_history)) frames_.pop_front(), ++first_index_;
  const std::uint64_t m = first_index_ + frames_.size() - 1;
  const double t = frames_.back()->time;
  advance(t);
  bool corrected = false;
  if (worker_ == Worker::published && clock_ <= t) {
    if (m > 0 && pending_.frame_index == m - 1) {
      main_.applyCorrection(pending_, *frame(m - 1));
      corrected = true;
      ++stats_.corrections_applied;
    } else {
      ++stats_.corrections_stale;
    }
    job_start_ = clock_, worker_ = Worker::waiting;
    advance(t);  // the next localization may start within this interval
  }
  main_.track({m, frames_.back()}, 0.0, output_);
  output_.corrected = corrected;
  output_.total_seconds = costs_.tracker_frame;
  for (auto& p : output_.poses) p.latency = costs_.tracker_frame;
  ++stats_.frames;
  stats_.tracks_replaced = main_.replaced(), stats_.tracks_kept = main_.kept();
  return output_;
}

template <class TrackerT>
const OltStats& OltVirtual<TrackerT>::stats() const {
  return stats_;
}

template <class TrackerT>
std::vector<OltOutput> runOltVirtual(const std::vector<std::shared_ptr<const RgbdFrame>>& frames,
                                     const std::function<std::vector<Detection>(std::uint64_t)>& localize,
                                     const std::function<TrackerT()>& factory, const ViewModelLookup& models,
                                     const OltConfig& config, const VirtualTimeCosts& costs,
                                     OltStats* stats) {
  OltConfig whole = config;
  whole.frame_history = std::max<int>(config.frame_history, int(frames.size()) + 1);
  OltVirtual<TrackerT> olt(localize, factory, models, whole, costs);
  std::vector<OltOutput> outputs;
  for (const auto& f : frames) outputs.push_back(olt.processFrame(f));
  if (stats) *stats = olt.stats();
  return outputs;
}

}  // namespace poseservo
