// ServoTarget: the per-knot camera references from object estimates: exact on constant-velocity
// motion, the camera twist is the references' derivative, a single flipped estimate changes
// nothing, the integral freezes when asked and resets on a new desired view.
#include <cmath>

#include <gtest/gtest.h>

#include "poseservo/core/error.hpp"
#include "poseservo/runtime/servo_target.hpp"

namespace poseservo {
namespace {

const SE3d kView(SO3d::rotX(M_PI) * SO3d::rotZ(0.2), Eigen::Vector3d(0.02, -0.01, 0.45));  // X_OC

SE3d objectAt(double t) {  // 3 cm/s along base x, turning 0.2 rad/s about base z
  return SE3d(SO3d::rotZ(0.2 * t) * SO3d::rotY(0.1), Eigen::Vector3d(0.5 + 0.03 * t, 0.0, 0.05));
}

ServoTarget observedTarget(ServoTargetConfig config = {}) {
  ServoTarget target(config, kView);
  for (int i = 0; i <= 12; ++i) EXPECT_FALSE(target.observe(i / 30.0, objectAt(i / 30.0)));
  return target;
}

TEST(ServoTarget, ReferencesAreTheObjectsPredictedPosesTimesTheViewAndTheirTwists) {
  ServoTarget target = observedTarget();
  ASSERT_TRUE(target.ready());
  const double now = 0.45, dt = 0.01;
  const SE3d X_BC_now = objectAt(now) * kView;  // the camera where it should be: no integral
  const control::CameraReference& ref = target.reference(now, 30, dt, X_BC_now);
  ASSERT_EQ(ref.X_BC.size(), 31u);
  for (int k = 0; k <= 30; k += 10) {
    const SE3d truth = objectAt(now + k * dt) * kView;
    EXPECT_LT((ref.X_BC[std::size_t(k)].inverse() * truth).log().norm(), 1e-9) << k;
  }
  // The twist in the camera's axes is the derivative of the reference: log(X_k⁻¹ X_k+1) / dt.
  for (int k = 0; k < 30; k += 10) {
    const robot::Vector6<double> difference =
        (ref.X_BC[std::size_t(k)].inverse() * ref.X_BC[std::size_t(k + 1)]).log() / dt;
    EXPECT_LT((ref.V_C[std::size_t(k)] - difference).norm(), 1e-3)
        << k << ": " << ref.V_C[std::size_t(k)].transpose();
  }
  EXPECT_LT((target.uncorrected().inverse() * (objectAt(now) * kView)).log().norm(), 1e-9);
}

TEST(ServoTarget, ASingleFlippedEstimateIsHeldOffAndDoesNotDisturbThePrediction) {
  ServoTarget target = observedTarget();
  const SE3d before = target.reference(0.45, 5, 0.01, objectAt(0.45) * kView).X_BC.back();
  // A 180° flip about the object's z: the gate holds it off; the filter never sees it.
  const SE3d flipped = objectAt(13 / 30.0) * SE3d(SO3d::rotZ(M_PI), Eigen::Vector3d::Zero());
  EXPECT_TRUE(target.observe(13 / 30.0, flipped));
  EXPECT_EQ(target.heldCount(), 1);
  const SE3d after = target.reference(0.45, 5, 0.01, objectAt(0.45) * kView).X_BC.back();
  EXPECT_LT((before.inverse() * after).log().norm(), 1e-9);
  // The next good estimate is used as usual.
  EXPECT_FALSE(target.observe(14 / 30.0, objectAt(14 / 30.0)));
  EXPECT_EQ(target.filter().restarts(), 0);
  // A lost track forgets the object.
  target.observe(15 / 30.0, objectAt(15 / 30.0), true);
  EXPECT_FALSE(target.ready());
  EXPECT_THROW(target.reference(0.5, 5, 0.01, SE3d()), InvalidArgument);
}

TEST(ServoTarget, TheIntegralLearnsASagFreezesInTheSafeHoldAndResetsOnANewView) {
  ServoTargetConfig config;
  config.integral.gain = 2.0;
  ServoTarget target = observedTarget(config);
  const Eigen::Vector3d sag(0, 0, -0.003);  // the camera hangs 3 mm low
  double now = 0.45;
  for (int k = 0; k < 50; ++k, now += 0.01) {
    const SE3d X_BC = SE3d::fromTranslation(sag) * (objectAt(now) * kView);
    target.reference(now, 5, 0.01, X_BC);
  }
  // 49 intervals of 10 ms at 2/s on 3 mm: 2.94 mm upward; the references are moved by it.
  const Eigen::Vector3d learnt = target.integrator().translationOffset();
  EXPECT_NEAR(learnt.z(), 2.0 * 0.003 * 0.49, 1e-9);
  const control::CameraReference& ref = target.reference(now, 5, 0.01, objectAt(now) * kView, true);
  EXPECT_NEAR(ref.X_BC[0].translation().z() - target.uncorrected().translation().z(), learnt.z(), 1e-9);
  // Frozen (safe hold): a large error integrates nothing.
  for (int k = 0; k < 20; ++k, now += 0.01)
    target.reference(now, 5, 0.01, SE3d::fromTranslation({0, 0, -0.1}) * (objectAt(now) * kView), true);
  EXPECT_EQ(target.integrator().translationOffset(), learnt);
  // The same view again keeps it; a new desired view (a new target) resets it.
  target.setDesiredView(kView);
  EXPECT_EQ(target.integrator().translationOffset(), learnt);
  target.setDesiredView(SE3d(SO3d::rotY(0.5), Eigen::Vector3d::Zero()) * kView);
  EXPECT_EQ(target.integrator().translationOffset().norm(), 0.0);
}

}  // namespace
}  // namespace poseservo
