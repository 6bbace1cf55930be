// Fast motion and scoring: the constant-velocity motion prior follows an orbit whose steps are
// beyond the tracker's one-frame basin; the prior is dropped after a pose set from outside;
// evaluate() scores candidate poses without moving the track; a track one modality contradicts
// is flagged lost.
#include <cmath>

#include "poseservo/core/config.hpp"
#include "poseservo/core/error.hpp"
#include "poseservo/perception/tracker.hpp"
#include "support/box_scene.hpp"

namespace poseservo {
namespace {

using test::boxModel;
using test::BoxScene;
using test::RenderedOrbit;
using test::renderOrbit;
using test::rotationErrorDeg;
using test::translationError;

const std::shared_ptr<const ViewModel>& model() {
  static const auto m = boxModel(*BoxScene().mesh);
  return m;
}

// Worst translation (m) and rotation (deg) error over the frames after the first three.
std::pair<double, double> follow(const RenderedOrbit& o, const TrackerConfig& config) {
  Tracker tracker(BoxScene().camera, config);
  const int id = tracker.addObject("box", model());
  tracker.initialize(id, o.truth[0], o.frames[0]);
  double worst_t = 0, worst_r = 0;
  for (std::size_t k = 1; k < o.frames.size(); ++k) {
    const TrackedPose& p = tracker.track(o.frames[k])[std::size_t(id)];
    if (k < 3) continue;  // the prior needs two tracked frames
    worst_t = std::max(worst_t, translationError(p.X_CO, o.truth[k]));
    worst_r = std::max(worst_r, rotationErrorDeg(p.X_CO, o.truth[k]));
  }
  return {worst_t, worst_r};
}

TEST(TrackerMotionPrior, FollowsStepsTwiceTheOneFrameBasin) {
  // 10 degrees of azimuth per frame (the one-frame basin is about 5 degrees, docs/TRACKING.md):
  // the box turns 10 degrees and its near corners move ~40 mm between frames.
  const RenderedOrbit o = renderOrbit(10.0, 16);
  TrackerConfig without;
  without.motion.velocity_factor = 0.0;
  const auto [t_without, r_without] = follow(o, without);
  const auto [t_with, r_with] = follow(o, TrackerConfig{});
  EXPECT_LT(t_with, 0.004);
  EXPECT_LT(r_with, 2.0);
  // Without the prior each frame starts 10 degrees off, at the edge of the basin: it falls behind.
  EXPECT_GT(r_without, 10.0) << "without " << r_without << " deg, " << t_without << " m";
}

TEST(TrackerMotionPrior, NoPredictionFromAPoseSetFromOutside) {
  // A pose set from outside (a correction) carries no velocity: tracking a still frame from it
  // gives the same result as a tracker that never saw motion.
  const RenderedOrbit o = renderOrbit(6.0, 4);
  Tracker moving(BoxScene().camera), fresh(BoxScene().camera);
  const int a = moving.addObject("box", model()), b = fresh.addObject("box", model());
  moving.initialize(a, o.truth[0], o.frames[0]);
  for (int k = 1; k < 4; ++k) moving.track(o.frames[std::size_t(k)]);
  fresh.initialize(b, o.truth[3], o.frames[3]);
  fresh.copyHistograms(b, moving, a);
  moving.setPose(a, o.truth[3]);
  const SE3d X_moving = moving.track(o.frames[3])[std::size_t(a)].X_CO;
  const SE3d X_fresh = fresh.track(o.frames[3])[std::size_t(b)].X_CO;
  EXPECT_LT(translationError(X_moving, X_fresh), 1e-9);
  EXPECT_LT(rotationErrorDeg(X_moving, X_fresh), 1e-6);
}

TEST(TrackerEvaluate, ScoresCandidatesWithoutMovingTheTrack) {
  const RenderedOrbit o = renderOrbit(1.0, 3);
  Tracker tracker(BoxScene().camera);
  const int id = tracker.addObject("box", model());
  tracker.initialize(id, o.truth[0], o.frames[0]);
  const TrackedPose tracked = tracker.track(o.frames[1])[std::size_t(id)];
  const TrackedPose right = tracker.evaluate(id, o.truth[1], o.frames[1]);
  const TrackedPose beside =
      tracker.evaluate(id, SE3d::fromTranslation({0.05, 0, 0}) * o.truth[1], o.frames[1]);
  EXPECT_FALSE(right.lost);
  EXPECT_GT(right.quality, 0.8);
  EXPECT_GT(right.depth_support, 0.9);
  EXPECT_TRUE(beside.lost);
  EXPECT_LT(beside.depth_support, right.depth_support - 0.3);
  EXPECT_TRUE(beside.X_CO.isApprox(SE3d::fromTranslation({0.05, 0, 0}) * o.truth[1], 1e-12));
  // The track itself is untouched: its pose and result are what track() gave.
  EXPECT_TRUE(tracker.poses()[std::size_t(id)].X_CO.isApprox(tracked.X_CO, 1e-15));
  const TrackedPose next = tracker.track(o.frames[1])[std::size_t(id)];
  EXPECT_LT(translationError(next.X_CO, tracked.X_CO), 0.002);
  EXPECT_THROW(tracker.evaluate(5, o.truth[1], o.frames[1]), InvalidArgument);
}

// The lost flag's second rule: in RGB-D, a track that one modality contradicts is lost whatever
// its quality. With the quality rule off (lost_threshold 0), depth 5 cm behind the model (the
// colour as it was) flags the right pose lost by min_support alone; without the rule, or in
// RGB-only tracking, it is not lost.
TEST(TrackerEvaluate, ATrackOneModalityContradictsIsLost) {
  const RenderedOrbit o = renderOrbit(1.0, 2);
  RgbdFrame behind = o.frames[1];
  behind.depth = cv::Mat(o.frames[1].depth + 0.05);  // a new image: the orbit's stays as it was
  const auto lostAt = [&](double min_support, bool use_depth, const RgbdFrame& frame) {
    TrackerConfig config;
    config.quality.lost_threshold = 0.0, config.quality.min_support = min_support;
    config.depth.enabled = use_depth;
    Tracker tracker(BoxScene().camera, config);
    const int id = tracker.addObject("box", model());
    tracker.initialize(id, o.truth[0], o.frames[0]);
    const TrackedPose p = tracker.evaluate(id, o.truth[1], frame);
    EXPECT_GT(p.region_support, 0.8);
    return p.lost;
  };
  EXPECT_FALSE(lostAt(0.3, true, o.frames[1]));
  EXPECT_TRUE(lostAt(0.3, true, behind));
  EXPECT_FALSE(lostAt(0.0, true, behind));
  EXPECT_FALSE(lostAt(0.3, false, behind));
}

TEST(TrackerConfigRead, MotionPriorFieldsAndRanges) {
  const auto c = loadConfigFromString<TrackerConfig>("motion:\n  velocity_factor: 0.5\n  wide_scale: 12\n");
  EXPECT_DOUBLE_EQ(c.motion.velocity_factor, 0.5);
  EXPECT_EQ(c.motion.wide_scale, 12);
  EXPECT_THROW(loadConfigFromString<TrackerConfig>("motion:\n  velocity_factor: 2\n"), InputError);
  const auto flag =
      loadConfigFromString<TrackerConfig>("quality:\n  min_support: 0.2\nmotion:\n  min_quality: 0.4\n");
  EXPECT_DOUBLE_EQ(flag.quality.min_support, 0.2);
  EXPECT_DOUBLE_EQ(flag.motion.min_quality, 0.4);
  EXPECT_THROW(loadConfigFromString<TrackerConfig>("quality:\n  min_support: 1.5\n"), InputError);
  TrackerConfig bad;
  bad.motion.wide_scale = 0;
  EXPECT_THROW(Tracker(BoxScene().camera, bad), InvalidArgument);
}

}  // namespace
}  // namespace poseservo
