#include <gtest/gtest.h>

#include "poseservo/robot/configuration.hpp"
#include "poseservo/robot/kinematics.hpp"
#include "support/robot_fixtures.hpp"

namespace poseservo::robot {
namespace {

using Matrix6X = Eigen::Matrix<double, 6, Eigen::Dynamic>;

/// Independent forward kinematics straight from the description: walk the URDF chain from the
/// root to `link`, composing joint origins and joint motions (no merging, no axis alignment).
SE3d chainPlacement(const RobotDescription& d, const std::string& link, const std::map<std::string, double>& q) {
  SE3d X;
  std::string at = link;
  while (at != d.rootLink()) {
    const JointDescription* parent_joint = nullptr;
    for (const auto& j : d.joints)
      if (j.child_link == at) parent_joint = &j;
    const auto it = q.find(parent_joint->name);
    const double qi = it == q.end() ? 0.0 : it->second;
    SE3d motion;
    if (parent_joint->kind == JointKind::prismatic) motion = SE3d::fromTranslation(parent_joint->axis * qi);
    if (parent_joint->kind == JointKind::revolute || parent_joint->kind == JointKind::continuous)
      motion = SE3d(SO3d::exp(parent_joint->axis * qi), Eigen::Vector3d::Zero());
    X = parent_joint->X_parent_joint * motion * X;
    at = parent_joint->parent_link;
  }
  return X;
}

class PandaKinematics : public ::testing::Test {
 protected:
  Modeld model = test::pandaModel();
  Datad data{model};
  Eigen::VectorXd randomQ() { return randomConfiguration(model, test::robotRng()); }
  SE3d placement(const Eigen::VectorXd& q, int frame) {
    forwardKinematics(model, data, q);
    return updateFramePlacement(model, data, frame);
  }
  Matrix6X jacobian(const Eigen::VectorXd& q, int frame, ReferenceFrame ref) {
    Matrix6X J(6, model.nv);
    computeJointJacobians(model, data, q);
    frameJacobian(model, data, frame, ref, J);
    return J;
  }
};

TEST_F(PandaKinematics, FramePlacementsMatchAnIndependentChainWalk) {
  const RobotDescription description = parseUrdfFile(dataPath("panda.urdf"));
  for (int trial = 0; trial < 10; ++trial) {
    const Eigen::VectorXd q = randomQ();
    std::map<std::string, double> named{{"panda_finger_joint1", 0.02}, {"panda_finger_joint2", 0.02}};
    for (int i = 1; i < model.njoints; ++i) named[model.joint_names[std::size_t(i)]] = q(i - 1);
    for (const char* link : {"panda_link3", "panda_link7", "panda_hand_tcp", "camera_optical_frame", "panda_rightfinger"}) {
      EXPECT_TRUE(placement(q, model.frameId(link)).isApprox(chainPlacement(description, link, named), 1e-12)) << link;
    }
  }
}

TEST_F(PandaKinematics, KnownPlacementAtZero) {
  // At q = 0 the Panda stands straight up: flange at (0.088, 0, 0.333 + 0.316 + 0.384 - 0.107).
  const SE3d X = placement(Eigen::VectorXd::Zero(7), model.frameId("panda_link8"));
  EXPECT_TRUE(X.translation().isApprox(Eigen::Vector3d(0.088, 0, 0.926), 1e-12)) << X.translation().transpose();
  // Its z axis points down.
  EXPECT_TRUE((X.rotationMatrix().col(2)).isApprox(-Eigen::Vector3d::UnitZ(), 1e-12));
}

TEST_F(PandaKinematics, FrameJacobiansMatchFiniteDifferencesOfPlacements) {
  const double h = 1e-6;
  for (const char* name : {"panda_hand_tcp", "camera_optical_frame", "panda_link4"}) {
    const int frame = model.frameId(name);
    for (int trial = 0; trial < 5; ++trial) {
      const Eigen::VectorXd q = randomQ();
      Matrix6X local_fd(6, 7), world_fd(6, 7), aligned_fd(6, 7);
      const SE3d X = placement(q, frame);
      for (int i = 0; i < 7; ++i) {
        Eigen::VectorXd qp = q, qm = q;
        qp(i) += h;
        qm(i) -= h;
        const SE3d Xp = placement(qp, frame), Xm = placement(qm, frame);
        local_fd.col(i) = ((X.inverse() * Xp).log() - (X.inverse() * Xm).log()) / (2 * h);
        world_fd.col(i) = ((Xp * X.inverse()).log() - (Xm * X.inverse()).log()) / (2 * h);
        aligned_fd.col(i) << (Xp.translation() - Xm.translation()) / (2 * h), world_fd.col(i).tail<3>();
      }
      EXPECT_TRUE(jacobian(q, frame, ReferenceFrame::local).isApprox(local_fd, 1e-7)) << name;
      EXPECT_TRUE(jacobian(q, frame, ReferenceFrame::world).isApprox(world_fd, 1e-7)) << name;
      EXPECT_TRUE(jacobian(q, frame, ReferenceFrame::local_world_aligned).isApprox(aligned_fd, 1e-7)) << name;
    }
  }
}

TEST_F(PandaKinematics, JacobianColumnsOfNonSupportingJointsAreZero) {
  const Matrix6X J = jacobian(randomQ(), model.frameId("panda_link4"), ReferenceFrame::local);
  EXPECT_TRUE(J.rightCols(3).isZero());
  EXPECT_FALSE(J.col(3).isZero());
}

TEST_F(PandaKinematics, FrameVelocityIsJacobianTimesV) {
  const int frame = model.frameId("camera_optical_frame");
  const Eigen::VectorXd q = randomQ(), v = test::randomVector(7);
  for (auto ref : {ReferenceFrame::local, ReferenceFrame::world, ReferenceFrame::local_world_aligned}) {
    const Matrix6X J = jacobian(q, frame, ref);
    forwardKinematics(model, data, q, v);
    EXPECT_TRUE(frameVelocity(model, data, frame, ref).isApprox(J * v, 1e-12));
  }
}

TEST_F(PandaKinematics, JacobianTimeVariationMatchesFiniteDifferences) {
  const double h = 1e-6;
  for (const char* name : {"panda_hand_tcp", "camera_optical_frame"}) {
    const int frame = model.frameId(name);
    const Eigen::VectorXd q = randomQ(), v = test::randomVector(7);
    for (auto ref : {ReferenceFrame::local, ReferenceFrame::world, ReferenceFrame::local_world_aligned}) {
      const Matrix6X dJ_fd = (jacobian(q + h * v, frame, ref) - jacobian(q - h * v, frame, ref)) / (2 * h);
      Matrix6X dJ(6, 7);
      computeJointJacobiansTimeVariation(model, data, q, v);
      frameJacobianTimeVariation(model, data, frame, ref, dJ);
      EXPECT_TRUE(dJ.isApprox(dJ_fd, 1e-6)) << name << " ref " << int(ref) << "\n" << dJ << "\n\n" << dJ_fd;
    }
  }
}

TEST_F(PandaKinematics, BodyAccelerationIsJacobianTimesAPlusDotJTimesV) {
  const Eigen::VectorXd q = randomQ(), v = test::randomVector(7), a = test::randomVector(7);
  const int frame = model.frameId("panda_link7");  // the joint-7 body frame up to a rotation
  const Matrix6X J = jacobian(q, frame, ReferenceFrame::local);
  Matrix6X dJ(6, 7);
  computeJointJacobiansTimeVariation(model, data, q, v);
  frameJacobianTimeVariation(model, data, frame, ReferenceFrame::local, dJ);
  forwardKinematics(model, data, q, v, a);
  const Frame<double>& fr = model.frames[std::size_t(frame)];
  const Vector6<double> a_frame = actInvMotion(fr.placement, data.a[std::size_t(fr.parent_joint)]);
  EXPECT_TRUE(a_frame.isApprox(J * a + dJ * v, 1e-10));
}

TEST(Configuration, IntegrateAndDifferenceAreInverse) {
  const Modeld model = test::pandaModel();
  const Eigen::VectorXd q = randomConfiguration(model, test::robotRng()), v = test::randomVector(7);
  EXPECT_TRUE(difference(model, q, integrate(model, q, v)).isApprox(v, 1e-14));
  const Eigen::VectorXd neutral = neutralConfiguration(model);
  EXPECT_TRUE((neutral.array() >= model.lower_position_limit.array()).all());
  EXPECT_TRUE((neutral.array() <= model.upper_position_limit.array()).all());
  EXPECT_DOUBLE_EQ(neutral(3), -0.0698);  // joint 4 cannot be at zero
}

}  // namespace
}  // namespace poseservo::robot
