// OLT with the real tracker on rendered frames, in virtual time: identical output on every run,
// poses that follow the moving object better than the held localizations of OLT-NoTracker.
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
    BoxScene s;
    Orbit o;
    for (int k = 0; k < 45; ++k) {  // 30 Hz, the camera orbits 2 degrees per frame
      SE3d X_CO;
      RgbdFrame f = s.render(BoxScene::cameraPose(2.0 * k * M_PI / 180.0, 0.5), &X_CO);
      f.time = k / 30.0;
      o.frames.push_back(std::make_shared<const RgbdFrame>(std::move(f)));
      o.truth.push_back(X_CO);
    }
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

}  // namespace
}  // namespace poseservo
