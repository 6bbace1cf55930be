// OLT scheduling without rendering (identity tracker, replay localizer): the corrector's catch-up
// arithmetic in virtual time by hand, giving up when it cannot catch up, determinism, and the
// real-time scheduler's threads under injected localizer faults and shutdown under load.
#include <chrono>
#include <cmath>
#include <stdexcept>
#include <thread>

#include "poseservo/geometry/primitives.hpp"
#include "poseservo/perception/olt.hpp"

namespace poseservo {
namespace {

std::vector<std::shared_ptr<const RgbdFrame>> stream(int count, double fps) {
  std::vector<std::shared_ptr<const RgbdFrame>> frames;
  for (int k = 0; k < count; ++k)
    frames.push_back(std::make_shared<const RgbdFrame>(RgbdFrame{k / fps, {}, {}}));
  return frames;
}

// A tiny model (the identity tracker only needs one to exist).
std::shared_ptr<const ViewModel> tinyModel() {
  static const auto model = [] {
    ViewModelConfig c;
    c.sphere_subdivisions = 0, c.image_size = 64, c.contour_points = c.surface_points = 8;
    return std::make_shared<const ViewModel>(ViewModel::build(makeBox(Eigen::Vector3f::Constant(0.1f)), c));
  }();
  return model;
}

// The localizer's answer for frame k: the object 0.5 m ahead, shifted by k mm (so we can tell frames apart).
std::vector<Detection> answer(std::uint64_t k) {
  return {{7, SE3d::fromTranslation({0.001 * double(k), 0, 0.5}), 1.0}};
}

TEST(OltVirtual, CatchUpArithmeticByHand) {
  // 30 Hz; localizing takes 0.24 s, re-tracking 0.01 s per frame.
  // Job 0: frame 0 at t = 0, answer at 0.24; frames 1..7 have arrived (7/30 = 0.233), re-tracking
  // them ends at 0.31, by when frames 8 and 9 (0.300) are in: 0.33; frame 10 (0.333) is not. The
  // correction for frame 9 is applied before frame 10. Job 1: the newest frame then, 9, from 0.33;
  // answer at 0.57 with frames 10..17 in (0.567): 0.65; then 18, 19, 20 (0.667 <= 0.67): 0.68;
  // frame 21 (0.700) is not in. Applied before frame 21.
  const auto frames = stream(25, 30.0);
  OltStats stats;
  OltConfig config;
  config.refine_localization = false;  // no re-tracking of the localized frame itself
  config.always_reinitialize = true;   // the identity tracker's quality says nothing
  const VirtualTimeCosts costs{0.24, 0.01, 0.001};
  const auto outputs = runOltVirtual<IdentityTracker>(
      frames, answer, [] { return IdentityTracker(); }, [](int) { return tinyModel(); }, config, costs,
      &stats);
  ASSERT_EQ(outputs.size(), 25u);
  for (int k = 0; k < 10; ++k) EXPECT_TRUE(outputs[std::size_t(k)].poses.empty()) << k;
  for (int k = 10; k < 25; ++k) {
    ASSERT_EQ(outputs[std::size_t(k)].poses.size(), 1u) << k;
    const OltPose& p = outputs[std::size_t(k)].poses[0];
    EXPECT_EQ(p.obj_id, 7);
    const double expected_mm =
        k < 21 ? 0.0 : 9.0;  // the localized frame's answer, carried by the identity tracker
    EXPECT_NEAR(p.X_CO.translation().x(), expected_mm / 1000.0, 1e-12) << k;
    EXPECT_EQ(p.source, k == 10 || k == 21 ? PoseSource::corrected : PoseSource::tracked) << k;
    EXPECT_DOUBLE_EQ(p.latency, 0.001);
  }
  EXPECT_EQ(stats.corrections_applied, 2);
  EXPECT_EQ(stats.corrector_gave_up, 0);
  EXPECT_EQ(stats.frames, 25);
}

TEST(OltVirtual, CorrectorThatCannotCatchUpGivesUp) {
  // Re-tracking one frame takes longer than a frame interval: the gap never closes.
  OltConfig config;
  config.max_catch_up_frames = 10;
  config.always_reinitialize = true;
  OltStats stats;
  const auto outputs = runOltVirtual<IdentityTracker>(
      stream(120, 30.0), answer, [] { return IdentityTracker(); }, [](int) { return tinyModel(); }, config,
      {0.1, 0.05, 0.001}, &stats);
  for (const auto& o : outputs) EXPECT_TRUE(o.poses.empty());
  EXPECT_GT(stats.corrector_gave_up, 0);
  EXPECT_EQ(stats.corrections_applied, 0);
}

TEST(OltVirtual, NothingFoundAndUnknownObjectsNeverStartTracks) {
  auto nothing = [](std::uint64_t) { return std::vector<Detection>{}; };
  auto unknown = [](std::uint64_t) { return std::vector<Detection>{{99, SE3d(), 1.0}}; };
  auto nan_pose = [](std::uint64_t) {
    return std::vector<Detection>{{7, SE3d::fromTranslation({NAN, 0, 1}), 1.0}};
  };
  auto models = [](int obj_id) { return obj_id == 7 ? tinyModel() : nullptr; };
  for (const auto& localize : {std::function<std::vector<Detection>(std::uint64_t)>(nothing),
                               std::function<std::vector<Detection>(std::uint64_t)>(unknown),
                               std::function<std::vector<Detection>(std::uint64_t)>(nan_pose)}) {
    const auto outputs = runOltVirtual<IdentityTracker>(
        stream(60, 30.0), localize, [] { return IdentityTracker(); }, models, {}, {0.1, 0.002, 0.001});
    for (const auto& o : outputs) EXPECT_TRUE(o.poses.empty());
  }
}

// Real time: a localizer with a latency that sometimes throws or answers NaN.
struct FaultyLocalizer {
  std::atomic<int> calls{0};
  double latency = 0.02;
  std::vector<Detection> localize(const LocalizerInput& input) {
    std::this_thread::sleep_for(std::chrono::duration<double>(latency));
    const int n = calls++;
    if (n % 3 == 1) throw std::runtime_error("injected fault");
    if (n % 3 == 2) return {{7, SE3d::fromTranslation({NAN, 0, 0.5}), 1.0}};
    return answer(input.frame_index);
  }
};

TEST(OltScheduler, KeepsTrackingThroughLocalizerFaultsAndStopsCleanly) {
  FaultyLocalizer localizer;
  OltConfig config;
  config.always_reinitialize = true;
  OltScheduler<FaultyLocalizer, IdentityTracker> olt(
      localizer, [] { return IdentityTracker(); }, [](int) { return tinyModel(); }, config);
  olt.start();
  long with_pose = 0;
  std::uint64_t last_index = 0;
  for (int k = 0; k < 300; ++k) {  // ~1.2 s at 250 Hz
    const OltOutput& out = olt.processFrame(std::make_shared<const RgbdFrame>(RgbdFrame{k / 250.0, {}, {}}));
    EXPECT_EQ(out.frame_index, std::uint64_t(k));
    with_pose += !out.poses.empty();
    for (const auto& p : out.poses) {
      EXPECT_TRUE(p.X_CO.allFinite());
      // A correction is a pose the localizer gave for an earlier frame of the stream.
      EXPECT_LE(std::lround(p.X_CO.translation().x() * 1000.0), k);
      EXPECT_GE(p.latency, 0.0);
    }
    last_index = out.frame_index;
    std::this_thread::sleep_for(std::chrono::milliseconds(4));
  }
  olt.stop();
  const OltStats stats = olt.stats();
  EXPECT_EQ(last_index, 299u);
  EXPECT_EQ(stats.frames, 300);
  EXPECT_GT(stats.localizer_failures, 0);
  EXPECT_GT(stats.localizer_empty, 0);  // the NaN answers were dropped
  EXPECT_GT(stats.corrections_applied, 0);
  EXPECT_GT(with_pose, 100);
  // The newest output is also in the slot for another thread.
  EXPECT_EQ(olt.latest().latest().frame_index, 299u);
}

TEST(OltScheduler, StopsWhileTheLocalizerIsBusy) {
  FaultyLocalizer localizer;
  localizer.latency = 0.2;
  auto olt = std::make_unique<OltScheduler<FaultyLocalizer, IdentityTracker>>(
      localizer, [] { return IdentityTracker(); }, [](int) { return tinyModel(); });
  olt->start();
  std::thread feeder([&] {
    for (int k = 0; k < 20; ++k) {
      olt->processFrame(std::make_shared<const RgbdFrame>(RgbdFrame{k / 100.0, {}, {}}));
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
  });
  feeder.join();  // the localizer is still inside its first or second call
  olt.reset();    // joins the worker once that call returns; must not hang or crash
  EXPECT_GE(localizer.calls.load(), 1);
}

}  // namespace
}  // namespace poseservo
