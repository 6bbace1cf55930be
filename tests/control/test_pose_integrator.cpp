// PoseIntegrator: the integral of a saturated camera-pose error, clamped; by hand.
#include <cmath>

#include <gtest/gtest.h>

#include "poseservo/control/pose_integrator.hpp"
#include "poseservo/core/error.hpp"

namespace poseservo::control {
namespace {

TEST(PoseIntegrator, IntegratesASmallErrorAtItsGainAndMovesTheReferenceByIt) {
  PoseIntegratorConfig config;
  config.gain = 2.0;
  PoseIntegrator integrator(config);
  const SE3d X_ref(SO3d::rotZ(0.3), Eigen::Vector3d(0.4, 0.1, 0.5));
  // The camera 2 mm below its reference and turned 1 mrad about base x.
  const SE3d X_BC(SO3d::rotX(-0.001) * X_ref.rotation(), X_ref.translation() - Eigen::Vector3d(0, 0, 0.002));
  for (int k = 0; k < 10; ++k) integrator.update(0.01, X_ref, X_BC);  // 0.1 s
  // z = k_i e T = 2 * 2 mm * 0.1 s = 0.4 mm up; 2 * 1 mrad * 0.1 = 0.2 mrad about x.
  EXPECT_NEAR(integrator.translationOffset().z(), 0.0004, 1e-12);
  EXPECT_NEAR(integrator.translationOffset().head<2>().norm(), 0.0, 1e-12);
  EXPECT_NEAR(integrator.rotationOffset().x(), 0.0002, 1e-9);
  const SE3d moved = integrator.apply(X_ref);
  EXPECT_NEAR(moved.translation().z(), X_ref.translation().z() + 0.0004, 1e-12);
  EXPECT_NEAR((moved.rotation() * X_ref.rotation().inverse()).log().x(), 0.0002, 1e-9);
  integrator.reset();
  EXPECT_EQ(integrator.translationOffset().norm(), 0.0);
  EXPECT_TRUE(integrator.apply(X_ref).translation().isApprox(X_ref.translation()));
}

TEST(PoseIntegrator, SaturatesTheErrorClampsTheOffsetAndIgnoresBadInput) {
  PoseIntegratorConfig config;
  config.gain = 1.0, config.max_translation_error = 0.005, config.max_translation_offset = 0.02;
  PoseIntegrator integrator(config);
  const SE3d X_ref = SE3d::fromTranslation({0, 0, 0.5});
  const SE3d far = SE3d::fromTranslation({0.3, 0, 0.5});  // 30 cm off: counts as 5 mm
  integrator.update(0.1, X_ref, far);
  EXPECT_NEAR(integrator.translationOffset().x(), -0.0005, 1e-12);
  integrator.update(5.0, X_ref, far);  // dt is clamped to 0.1 s
  EXPECT_NEAR(integrator.translationOffset().x(), -0.001, 1e-12);
  for (int k = 0; k < 1000; ++k) integrator.update(0.1, X_ref, far);
  EXPECT_NEAR(integrator.translationOffset().norm(), 0.02, 1e-12);  // the anti-windup bound
  const Eigen::Vector3d before = integrator.translationOffset();
  integrator.update(0.1, X_ref, SE3d::fromTranslation({std::nan(""), 0, 0}));
  EXPECT_EQ(integrator.translationOffset(), before);
  integrator.update(-1.0, X_ref, SE3d());
  EXPECT_EQ(integrator.translationOffset(), before);
  config.gain = 0.0;
  PoseIntegrator off(config);
  off.update(0.1, X_ref, far);
  EXPECT_EQ(off.translationOffset().norm(), 0.0);
  config.gain = -1.0;
  EXPECT_THROW(PoseIntegrator{config}, InvalidArgument);
  config.gain = 1.0, config.max_rotation_offset = 0.0;
  EXPECT_THROW(PoseIntegrator{config}, InvalidArgument);
}

}  // namespace
}  // namespace poseservo::control
