// ObjectMotionFilter: exact on constant-velocity motion, averages noise, restarts on a jump,
// ignores stale or non-finite estimates, bounds its velocity.
#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "poseservo/core/error.hpp"
#include "poseservo/runtime/object_motion_filter.hpp"

namespace poseservo {
namespace {

const Eigen::Vector3d kVelocity(0.03, -0.02, 0.01);  // m/s
const Eigen::Vector3d kSpin(0.0, 0.1, 0.2);          // rad/s, base axes

SE3d moving(double t) {
  const SE3d start(SO3d::rotX(0.4), Eigen::Vector3d(0.5, 0.1, 0.0));
  return SE3d(SO3d::exp(kSpin * t) * start.rotation(), start.translation() + kVelocity * t);
}

TEST(ObjectMotionFilter, PredictsConstantVelocityMotionAheadOfItsNewestEstimate) {
  ObjectMotionFilter filter;
  for (int i = 0; i < 12; ++i) EXPECT_TRUE(filter.update(i / 30.0, moving(i / 30.0)));
  const double newest = 11 / 30.0;
  for (double ahead : {0.0, 0.1, 0.3}) {
    const ObjectMotion m = filter.predict(newest + ahead);
    const SE3d truth = moving(newest + ahead);
    EXPECT_LT((m.X_BO.translation() - truth.translation()).norm(), 1e-9) << ahead;
    EXPECT_LT((m.X_BO.rotation().inverse() * truth.rotation()).log().norm(), 1e-9) << ahead;
  }
  const ObjectMotion m = filter.predict(newest);
  EXPECT_LT((m.v_B - kVelocity).norm(), 1e-9);
  EXPECT_LT((m.w_B - kSpin).norm(), 1e-9);
  // Beyond max_horizon (0.5 s) the pose stops moving: an old estimate is not extrapolated for ever.
  EXPECT_LT((filter.predict(newest + 5.0).X_BO.translation() - moving(newest + 0.5).translation()).norm(),
            1e-9);
}

TEST(ObjectMotionFilter, AveragesNoiseAndHoldsTheNewestPoseUntilItHasEnoughEstimates) {
  ObjectMotionFilterConfig config;
  config.min_samples = 4;
  ObjectMotionFilter filter(config);
  const SE3d still(SO3d::rotZ(0.3), Eigen::Vector3d(0.4, 0.0, 0.1));
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0.0, 0.001);  // 1 mm per axis
  std::vector<SE3d> seen;
  for (int i = 0; i < 3; ++i) {
    seen.push_back(SE3d::fromTranslation({noise(rng), noise(rng), noise(rng)}) * still);
    filter.update(i / 30.0, seen.back());
    // Fewer than 4: the newest estimate, no velocity.
    EXPECT_TRUE(filter.predict(1.0).X_BO.translation().isApprox(seen.back().translation()));
    EXPECT_EQ(filter.predict(1.0).v_B.norm(), 0.0);
  }
  double raw = 0, fitted = 0;
  int n = 0;
  for (int i = 3; i < 300; ++i, ++n) {
    const SE3d estimate = SE3d::fromTranslation({noise(rng), noise(rng), noise(rng)}) * still;
    filter.update(i / 30.0, estimate);
    raw += (estimate.translation() - still.translation()).squaredNorm();
    fitted += (filter.predict(i / 30.0).X_BO.translation() - still.translation()).squaredNorm();
  }
  // 12 estimates in the 0.4 s window, a line fitted through them: the newest point's variance
  // is about 4/12 + ... of one estimate's; the RMS at least halves.
  EXPECT_LT(std::sqrt(fitted / n), 0.6 * std::sqrt(raw / n));
  EXPECT_EQ(filter.restarts(), 0);
}

TEST(ObjectMotionFilter, RestartsOnAJumpAndIgnoresStaleOrBadEstimates) {
  ObjectMotionFilter filter;
  for (int i = 0; i < 10; ++i) filter.update(i / 30.0, moving(i / 30.0));
  // Older than the newest, repeated, or not finite: ignored.
  EXPECT_FALSE(filter.update(0.1, moving(0.1)));
  EXPECT_FALSE(filter.update(9 / 30.0, moving(0.0)));
  EXPECT_FALSE(filter.update(1.0, SE3d::fromTranslation({std::nan(""), 0, 0})));
  EXPECT_FALSE(filter.update(std::nan(""), moving(1.0)));
  EXPECT_LT((filter.predict(0.3).v_B - kVelocity).norm(), 1e-9);
  // The object moved 10 cm (a persistent jump): the fit starts again from the new pose, no velocity.
  const SE3d moved = SE3d::fromTranslation({0.1, 0, 0}) * moving(10 / 30.0);
  EXPECT_TRUE(filter.update(10 / 30.0, moved));
  EXPECT_EQ(filter.restarts(), 1);
  EXPECT_TRUE(filter.predict(0.5).X_BO.translation().isApprox(moved.translation()));
  EXPECT_EQ(filter.predict(0.5).v_B.norm(), 0.0);
  filter.reset();
  EXPECT_TRUE(filter.empty());
  EXPECT_THROW(filter.predict(0.0), InvalidArgument);
}

TEST(ObjectMotionFilter, BoundsItsVelocityAndCanBeTurnedOff) {
  ObjectMotionFilterConfig config;
  config.max_speed = 0.02, config.restart_translation = 1.0;
  ObjectMotionFilter bounded(config);
  for (int i = 0; i < 10; ++i) bounded.update(i / 30.0, SE3d::fromTranslation({0.3 * i / 30.0, 0, 0}));
  EXPECT_NEAR(bounded.predict(0.3).v_B.norm(), 0.02, 1e-12);
  config.predict = false;
  ObjectMotionFilter newest(config);
  for (int i = 0; i < 10; ++i) newest.update(i / 30.0, moving(i / 30.0));
  EXPECT_TRUE(newest.predict(1.0).X_BO.translation().isApprox(moving(9 / 30.0).translation()));
  EXPECT_EQ(newest.predict(1.0).w_B.norm(), 0.0);
  config.window = 0.0;
  EXPECT_THROW(ObjectMotionFilter{config}, InvalidArgument);
  config.window = 0.4, config.min_samples = 1;
  EXPECT_THROW(ObjectMotionFilter{config}, InvalidArgument);
}

}  // namespace
}  // namespace poseservo
