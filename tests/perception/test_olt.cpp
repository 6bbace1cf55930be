// OLT with the real tracker on rendered frames, in virtual time: identical output on every run,
// poses that follow the moving object better than the held localizations of OLT-NoTracker.
#include "poseservo/geometry/primitives.hpp"
#include "poseservo/perception/olt.hpp"
#include "support/box_scene.hpp"

namespace poseservo {
namespace {

using test::BoxScene;

struct Orbit {
  std::vector<std::shared_ptr<const RgbdFrame>> frames;
  std::vector<SE3d> truth;
};

const Orbit& orbit() {
  static const Orbit data = [] {
    test::RenderedOrbit rendered = test::renderOrbit(2.0, 45);  // 30 Hz, 2 degrees per frame
    Orbit o;
    for (RgbdFrame& f : rendered.frames) o.frames.push_back(std::make_shared<const RgbdFrame>(std::move(f)));
    o.truth = std::move(rendered.truth);
    return o;
  }();
  return data;
}

std::vector<OltOutput> run(bool with_tracker) {
  static const auto model = test::boxModel(*BoxScene().mesh);
  const Orbit& o = orbit();
  ReplayLocalizer localizer(gaussianErrors(1.0 * M_PI / 180.0, 0.004, 0.0, 500, 3));
  for (std::size_t k = 0; k < o.truth.size(); ++k) localizer.setGroundTruth(k, {{1, o.truth[k], 1.0}});
  auto localize = [&](std::uint64_t k) { return localizer.answer(k); };
  auto models = [&](int) { return model; };
  const VirtualTimeCosts costs{0.25, 0.002, 0.001};
  const PinholeCamerad camera(CameraIntrinsics{});
  if (with_tracker)
    return runOltVirtual<Tracker>(
        o.frames, localize, [&] { return Tracker(camera); }, models, {}, costs);
  OltConfig always;
  always.always_reinitialize = true;  // the identity tracker's quality says nothing
  return runOltVirtual<IdentityTracker>(
      o.frames, localize, [] { return IdentityTracker(); }, models, always, costs);
}

// Mean rotation error (degrees) of the outputs from frame `from` on.
double meanError(const std::vector<OltOutput>& outputs, std::size_t from) {
  double sum = 0;
  int n = 0;
  for (std::size_t k = from; k < outputs.size(); ++k) {
    if (outputs[k].poses.empty()) continue;
    sum += test::rotationErrorDeg(outputs[k].poses[0].X_CO, orbit().truth[k]), ++n;
  }
  return n ? sum / n : 1e9;
}

TEST(OltVirtualTime, SameOutputEveryRunAndBetterThanHeldLocalizations) {
  const auto a = run(true), b = run(true);
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t k = 0; k < a.size(); ++k) {
    ASSERT_EQ(a[k].poses.size(), b[k].poses.size()) << k;
    for (std::size_t i = 0; i < a[k].poses.size(); ++i) {
      EXPECT_EQ(a[k].poses[i].X_CO.matrix(), b[k].poses[i].X_CO.matrix()) << k;
      EXPECT_EQ(a[k].poses[i].source, b[k].poses[i].source) << k;
    }
  }
  // The first localization (frame 0, 0.25 s) lands before frame 8; from then on there is a pose.
  for (std::size_t k = 0; k < a.size(); ++k) EXPECT_EQ(a[k].poses.empty(), k < 8) << k;
  const auto held = run(false);
  const double olt = meanError(a, 8), no_tracker = meanError(held, 8);
  EXPECT_LT(olt, 1.5);               // tracked between localizations (their noise: 1 degree per axis)
  EXPECT_GT(no_tracker, 3.0 * olt);  // the view turns 2 degrees per frame: held poses fall behind
}

// Arbitration between a track and a correction, both scored on the corrected frame by the main
// tracker: a worse or flipped localization does not replace a good track; a right one replaces a
// track that has drifted while still scoring above the lost threshold.
struct Arbitration {
  std::shared_ptr<const ViewModel> model = test::boxModel(*BoxScene().mesh);
  OltMain<Tracker> main;
  const Orbit& o = orbit();
  explicit Arbitration(const OltConfig& config = {}, const TrackerConfig& tracker_config = {})
      : main(
            Tracker(PinholeCamerad(CameraIntrinsics{}), tracker_config), [this](int) { return model; },
            config) {
    main.applyCorrection({1, 0, 0, {{1, o.truth[0], 1.0}}, {}}, *o.frames[0]);  // starts the track
    OltOutput out;
    main.track({1, o.frames[1]}, 0.0, out);
  }
  // A correction the corrector scored `quality` (its own tracking quality after catching up).
  void correct(const SE3d& X_CO, double quality = 0.99) {
    main.applyCorrection({2, 1, 1, {{1, X_CO, quality}}, {}}, *o.frames[1]);
  }
  // The main tracker's score of X_CO on the corrected frame.
  TrackedPose score(const SE3d& X_CO) { return main.tracker().evaluate(0, X_CO, *o.frames[1]); }
  // Puts the track at X_CO and scores it there.
  TrackedPose placeTrack(const SE3d& X_CO) {
    main.tracker().setPose(0, X_CO);
    return score(X_CO);
  }
  SE3d pose() { return main.tracker().poses()[0].X_CO; }
};

TEST(OltArbitration, AWorseOrFlippedCorrectionLeavesAGoodTrack) {
  Arbitration a;
  const SE3d tracked = a.pose();
  a.correct(SE3d::fromTranslation({0.03, 0.0, 0.0}) * a.o.truth[1]);
  a.correct(a.o.truth[1] * SE3d(SO3d::exp(Eigen::Vector3d(0, 0, M_PI)), Eigen::Vector3d::Zero()));
  EXPECT_EQ(a.main.kept(), 2);
  EXPECT_EQ(a.main.replaced(), 1);  // the first correction, which started the track
  EXPECT_TRUE(a.pose().isApprox(tracked, 1e-15));
}

TEST(OltArbitration, ARightCorrectionReplacesADriftedButConfidentTrack) {
  Arbitration a;
  const SE3d drifted = SE3d::fromTranslation({0.010, 0.0, 0.0}) * a.o.truth[1];
  const TrackedPose drifted_score = a.placeTrack(drifted);
  ASSERT_FALSE(drifted_score.lost) << "quality " << drifted_score.quality;  // the case the old rule kept
  a.correct(a.o.truth[1]);
  EXPECT_EQ(a.main.replaced(), 2);
  EXPECT_EQ(a.main.kept(), 0);
  EXPECT_LT(test::translationError(a.pose(), a.o.truth[1]), 1e-12);
}

// The case that turned a servoed box round: the track a few millimetres off, the localizer's
// flip in the right place scores clearly better; the track is good, so it keeps its rotation.
TEST(OltArbitration, AFlipOfAGoodTrackALittleOffKeepsTheTracksRotation) {
  Arbitration a;
  const SE3d off = SE3d::fromTranslation({0.006, 0.0, 0.0}) * a.o.truth[1];
  const SE3d flip = a.o.truth[1] * SE3d(SO3d::exp(Eigen::Vector3d(0, 0, M_PI)), Eigen::Vector3d::Zero());
  const TrackedPose off_score = a.placeTrack(off);
  const TrackedPose flip_score = a.score(flip);
  ASSERT_FALSE(off_score.lost);
  ASSERT_GT(flip_score.depth_support, off_score.depth_support + 0.1);  // the margin alone would flip it
  ASSERT_GE(off_score.quality, OltConfig{}.turn_quality);
  a.correct(flip);
  EXPECT_EQ(a.main.kept(), 1);
  EXPECT_LT(test::rotationErrorDeg(a.pose(), a.o.truth[1]), 1e-9);
}

// A track turned more than max_replace_rotation, not flagged lost but doubtful (quality below
// turn_quality): the right correction turns it back. The default flag calls this track lost (its
// region support is below min_support); a laxer flag (the quality alone, at 0.35) reaches the
// arbitration's path for doubtful tracks.
TEST(OltArbitration, ARightCorrectionReplacesATrackTurnedVisiblyWrong) {
  TrackerConfig lax_flag;
  lax_flag.quality.lost_threshold = 0.35, lax_flag.quality.min_support = 0.0;
  Arbitration a({}, lax_flag);
  const SE3d turned =
      a.o.truth[1] * SE3d(SO3d::exp(Eigen::Vector3d(0, 0.40, 0)), Eigen::Vector3d::Zero());  // 23 deg
  const TrackedPose turned_score = a.placeTrack(turned);
  ASSERT_FALSE(turned_score.lost) << "quality " << turned_score.quality;  // not the lost path
  ASSERT_LT(turned_score.quality, OltConfig{}.turn_quality);
  a.correct(a.o.truth[1]);
  EXPECT_EQ(a.main.replaced(), 2);
  EXPECT_LT(test::rotationErrorDeg(a.pose(), a.o.truth[1]), 1e-9);
}

// The case that turned a servoed box round on MuJoCo's images: a first localization refined to a
// pose right in rotation and a centimetre off (doubtful), then the localizer's flip in the right
// place. The frame cannot tell the flip from the track's rotation at the flip's position, so the
// track moves there and keeps its rotation.
TEST(OltArbitration, ADoubtfulTrackRightInRotationTakesOnlyAFlipsPosition) {
  Arbitration a;
  const SE3d off = SE3d::fromTranslation({0.01, 0.0, 0.0}) * a.o.truth[1];
  const SE3d flip = a.o.truth[1] * SE3d(SO3d::exp(Eigen::Vector3d(0, 0, M_PI)), Eigen::Vector3d::Zero());
  const TrackedPose off_score = a.placeTrack(off);
  ASSERT_FALSE(off_score.lost) << "quality " << off_score.quality;  // not the lost path
  ASSERT_LT(off_score.quality, OltConfig{}.turn_quality);           // doubtful
  a.correct(flip);
  EXPECT_EQ(a.main.replaced(), 2);
  EXPECT_LT(test::translationError(a.pose(), flip), 1e-12);
  EXPECT_LT(test::rotationErrorDeg(a.pose(), a.o.truth[1]), 1e-9);
}

// A correction lost by both measures, the main tracker's on the corrected frame and the
// corrector's own quality (it lost the object while catching up), leaves a good track alone and
// gives a lost one its pose but not new histograms (learnt at a wrong pose they would teach the
// track the background): the score of any pose on the frame is the same before and after. One
// the corrector still scores above the lost threshold re-learns them (the main tracker's
// histograms may have learnt the lost track's surroundings).
TEST(OltArbitration, ACorrectionLostByBothMeasuresMovesOnlyALostTrackAndKeepsItsHistograms) {
  const SE3d lost_correction = SE3d::fromTranslation({0.06, 0.04, 0.0});
  {
    Arbitration a;
    const SE3d tracked = a.pose();
    ASSERT_TRUE(a.score(lost_correction * a.o.truth[1]).lost);
    a.correct(lost_correction * a.o.truth[1], 0.1);
    EXPECT_EQ(a.main.kept(), 1);
    EXPECT_TRUE(a.pose().isApprox(tracked, 1e-15));
  }
  for (const double corrector_quality : {0.1, 0.6}) {
    Arbitration a;
    const SE3d lost_track = SE3d::fromTranslation({0.06, 0.0, 0.0}) * a.o.truth[1];
    ASSERT_TRUE(a.placeTrack(lost_track).lost);
    a.main.tracker().track(*a.o.frames[1]);  // the track's own result on the frame: lost
    ASSERT_TRUE(a.main.tracker().poses()[0].lost);
    const double truth_before = a.score(a.o.truth[1]).quality;
    ASSERT_TRUE(a.score(lost_correction * a.o.truth[1]).lost);
    a.correct(lost_correction * a.o.truth[1], corrector_quality);
    EXPECT_EQ(a.main.replaced(), 2);
    EXPECT_EQ(a.main.tracker().objectCount(), 1);  // matched to the track, not started beside it
    EXPECT_TRUE(a.pose().isApprox(lost_correction * a.o.truth[1], 1e-12));
    const double truth_after = a.score(a.o.truth[1]).quality;
    if (corrector_quality < 0.35)
      EXPECT_EQ(truth_after, truth_before);  // the same histograms
    else
      EXPECT_NE(truth_after, truth_before);  // learnt afresh at the correction
  }
}

TEST(OltArbitration, ARightCorrectionReacquiresALostTrack) {
  Arbitration a;
  ASSERT_TRUE(a.placeTrack(SE3d::fromTranslation({0.06, 0.0, 0.0}) * a.o.truth[1]).lost);
  a.main.tracker().track(*a.o.frames[1]);
  ASSERT_TRUE(a.main.tracker().poses()[0].lost);
  a.correct(a.o.truth[1]);
  EXPECT_EQ(a.main.replaced(), 2);
  EXPECT_LT(test::translationError(a.pose(), a.o.truth[1]), 1e-12);
}

// The label of a can turned round: the frame's colour and depth cannot tell it from the right
// pose, a localizer with calibrated scores can. A correction turned from a good track replaces it
// when the localizer scored it at least trust_localizer_score and the frame does not refute it;
// with the default (never) or a lower localizer score, the good track stays.
TEST(OltArbitration, ATrustedLocalizerTurnsAGoodTrackTheFrameCannotJudge) {
  const SE3d flip_about_z(SO3d::exp(Eigen::Vector3d(0, 0, M_PI)), Eigen::Vector3d::Zero());
  for (const double trust : {2.0, 0.9}) {
    for (const double localizer_score : {0.95, 0.8}) {
      OltConfig config;
      config.trust_localizer_score = trust;
      Arbitration a(config);
      const SE3d flip = a.o.truth[1] * flip_about_z;
      const TrackedPose good = a.score(a.pose());
      ASSERT_GE(good.quality, config.turn_quality);
      ASSERT_GE(a.score(flip).quality + config.replace_margin, good.quality);  // the frame does not refute it
      const SE3d tracked = a.pose();
      a.main.applyCorrection({2, 1, 1, {{1, flip, 0.99}}, {localizer_score}}, *a.o.frames[1]);
      const bool turned = trust <= 1.0 && localizer_score >= trust;
      EXPECT_EQ(a.main.replaced(), turned ? 2 : 1) << trust << " " << localizer_score;
      EXPECT_TRUE(a.pose().isApprox(turned ? flip : tracked, 1e-12)) << trust << " " << localizer_score;
    }
  }
}

// Detections are matched to tracks by the middle of the model, not its origin: a box whose origin
// lies 15 cm from its middle, flipped about the middle, moves its origin by 30 cm and corrects its
// own track (it started a second track of the same object beside the first before); a detection
// whose middle is 30 cm away is another instance.
TEST(OltAssociation, AFlipAboutTheMiddleOfAnOffCentreModelCorrectsItsOwnTrack) {
  TriangleMesh mesh = makeBox(Eigen::Vector3f(0.1f, 0.06f, 0.04f));
  const Eigen::Vector3f middle(0.15f, 0.0f, 0.0f);
  mesh.vertices.colwise() += middle;
  ViewModelConfig vc;
  vc.sphere_subdivisions = 1, vc.image_size = 96, vc.surface_points = 200;
  const auto model = std::make_shared<const ViewModel>(ViewModel::build(mesh, vc));
  EXPECT_LT((olt_detail::modelCenter(*model) - middle.cast<double>()).norm(), 0.01);

  OltMain<IdentityTracker> main(
      IdentityTracker(), [&](int) { return model; }, OltConfig{});
  const RgbdFrame frame;  // the identity tracker does not look at it
  const SE3d X_CO(SO3d::exp(Eigen::Vector3d(0.2, -0.3, 0.1)), Eigen::Vector3d(0.02, -0.01, 0.6));
  const Eigen::Vector3d m = middle.cast<double>();
  const SE3d flip = X_CO * SE3d::fromTranslation(m) *
                    SE3d(SO3d::exp(Eigen::Vector3d(0, 0, M_PI)), Eigen::Vector3d::Zero()) *
                    SE3d::fromTranslation(-m);
  ASSERT_GT((flip.translation() - X_CO.translation()).norm(), 0.29);
  main.applyCorrection({1, 0, 0, {{1, X_CO, 0.9}}, {}}, frame);
  main.applyCorrection({2, 1, 1, {{1, flip, 0.9}}, {}}, frame);
  EXPECT_EQ(main.tracker().objectCount(), 1);
  EXPECT_TRUE(main.tracker().poses()[0].X_CO.isApprox(flip, 1e-12));  // the identity tracker's track is lost
  main.applyCorrection({3, 2, 2, {{1, SE3d::fromTranslation({0.3, 0, 0}) * flip, 0.9}}, {}}, frame);
  EXPECT_EQ(main.tracker().objectCount(), 2);
}

}  // namespace
}  // namespace poseservo
