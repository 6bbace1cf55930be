#include <vector>

#include <gtest/gtest.h>

#include "poseservo/robot/configuration.hpp"
#include "poseservo/robot/description.hpp"
#include "poseservo/robot/dynamics.hpp"
#include "poseservo/robot/kinematics.hpp"
#include "support/expect_error.hpp"
#include "support/robot_fixtures.hpp"

namespace poseservo::robot {
namespace {

std::string urdfWithLink(const std::string& link_body, const std::string& joint_type = "revolute") {
  return "<robot name=\"r\"><link name=\"base\"/><link name=\"arm\">" + link_body +
         "</link><joint name=\"j\" type=\"" + joint_type +
         "\"><parent link=\"base\"/><child link=\"arm\"/><axis xyz=\"0 0 1\"/>"
         "<limit lower=\"-1\" upper=\"1\" effort=\"10\" velocity=\"1\"/></joint></robot>";
}

std::string inertial(double mass, double ixx, double iyy, double izz) {
  return "<inertial><mass value=\"" + std::to_string(mass) + "\"/><inertia ixx=\"" + std::to_string(ixx) +
         "\" ixy=\"0\" ixz=\"0\" iyy=\"" + std::to_string(iyy) + "\" iyz=\"0\" izz=\"" + std::to_string(izz) +
         "\"/></inertial>";
}

using test::inputErrorOf;

TEST(RobotModel, PandaHasSevenArmJointsAndItsFrames) {
  const Modeld model = test::pandaModel();
  EXPECT_EQ(model.nq, 7);
  EXPECT_EQ(model.nv, 7);
  EXPECT_EQ(model.njoints, 8);
  for (const char* name : {"panda_link0", "panda_link7", "panda_link8", "panda_hand", "panda_hand_tcp",
                           "camera_optical_frame", "panda_joint4", "panda_leftfinger"})
    EXPECT_TRUE(model.hasFrame(name)) << name;
  EXPECT_EQ(model.jointId("panda_joint1"), 1);
  EXPECT_EQ(model.jointId("panda_joint7"), 7);
  EXPECT_DOUBLE_EQ(model.lower_position_limit(3), -3.0718);
  EXPECT_DOUBLE_EQ(model.upper_position_limit(5), 3.7525);
  EXPECT_DOUBLE_EQ(model.effort_limit(4), 12);
  EXPECT_DOUBLE_EQ(model.velocity_limit(0), 2.175);
  EXPECT_DOUBLE_EQ(model.damping(2), 0.003);
  // Moving mass: links 1..7, hand, two fingers (link0 is the fixed base).
  double mass = 0;
  for (int i = 1; i < model.njoints; ++i) mass += model.inertias[std::size_t(i)].mass;
  EXPECT_NEAR(mass, 4.970684 + 0.646926 + 3.228604 + 3.587895 + 1.225946 + 1.666555 + 0.735522 + 0.73 + 0.03,
              1e-12);
}

TEST(RobotModel, FingersAreTwoBranchesWhenNotLocked) {
  const Modeld model = test::pandaModel(true);
  EXPECT_EQ(model.nv, 9);
  const int f1 = model.jointId("panda_finger_joint1"), f2 = model.jointId("panda_finger_joint2");
  EXPECT_EQ(model.parents[std::size_t(f1)], 7);
  EXPECT_EQ(model.parents[std::size_t(f2)], 7);
  EXPECT_EQ(model.joint_types[std::size_t(f1)], JointType::prismatic);
  EXPECT_FALSE(model.supports(f1, f2));
  EXPECT_TRUE(model.supports(1, f2));
  EXPECT_EQ(model.subtree_last[1], 9);
}

TEST(RobotModel, ReducedModelMatchesTheFullModelAtTheLockedValues) {
  const Modeld reduced = test::pandaModel(false), full = test::pandaModel(true);
  Datad rd(reduced), fd(full);
  for (int trial = 0; trial < 5; ++trial) {
    const Eigen::VectorXd q = randomConfiguration(reduced, test::robotRng());
    Eigen::VectorXd q_full(9);
    q_full << q, 0.02, 0.02;
    forwardKinematics(reduced, rd, q);
    forwardKinematics(full, fd, q_full);
    for (const char* frame : {"panda_hand_tcp", "camera_optical_frame", "panda_leftfinger"}) {
      EXPECT_TRUE(updateFramePlacement(reduced, rd, reduced.frameId(frame))
                      .isApprox(updateFramePlacement(full, fd, full.frameId(frame)), 1e-12))
          << frame;
    }
    const Eigen::VectorXd g_reduced = computeGeneralizedGravity(reduced, rd, q);
    const Eigen::VectorXd g_full = computeGeneralizedGravity(full, fd, q_full);
    EXPECT_TRUE(g_reduced.isApprox(g_full.head(7), 1e-12));
  }
}

TEST(RobotModel, OperationalFramesFollowTheirParent) {
  Modeld model = test::pandaModel();
  const SE3d X_hand_tool(SO3d::rotX(0.3), Eigen::Vector3d(0, 0, 0.2));
  const int tool = model.addFrame("tool", "panda_hand", X_hand_tool);
  Datad data(model);
  const Eigen::VectorXd q = neutralConfiguration(model);
  forwardKinematics(model, data, q);
  updateFramePlacements(model, data);
  EXPECT_TRUE(data.oMf[std::size_t(tool)].isApprox(
      data.oMf[std::size_t(model.frameId("panda_hand"))] * X_hand_tool, 1e-14));
  EXPECT_THROW(model.addFrame("tool", "panda_hand", SE3d()), InvalidArgument);
  const std::string m = inputErrorOf([&] { model.addFrame("x", "no_such_frame", SE3d()); });
  EXPECT_NE(m.find("frame 'no_such_frame'"), std::string::npos) << m;
  EXPECT_NE(m.find("panda_hand_tcp"), std::string::npos) << m;  // lists known names
}

TEST(RobotModel, RejectsMalformedAndNonPhysicalUrdf) {
  std::string m = inputErrorOf([] { parseUrdfString("<robot name=\"r\"><link name=\"a\">", "bad.urdf"); });
  EXPECT_NE(m.find("bad.urdf"), std::string::npos) << m;
  EXPECT_NE(m.find("not a valid URDF"), std::string::npos) << m;

  m = inputErrorOf([] { parseUrdfString(urdfWithLink(inertial(-1.0, 1, 1, 1)), "neg.urdf"); });
  EXPECT_NE(m.find("link 'arm'"), std::string::npos) << m;
  EXPECT_NE(m.find("mass must be > 0"), std::string::npos) << m;
  EXPECT_NE(m.find("neg.urdf:1"), std::string::npos) << m;  // the line of <link name="arm">

  m = inputErrorOf([] { parseUrdfString(urdfWithLink(inertial(1.0, 1, 1, -0.5)), "pd.urdf"); });
  EXPECT_NE(m.find("positive definite"), std::string::npos) << m;

  m = inputErrorOf([] { parseUrdfString(urdfWithLink(inertial(1.0, 0.1, 0.1, 0.5)), "tri.urdf"); });
  EXPECT_NE(m.find("triangle inequality"), std::string::npos) << m;

  m = inputErrorOf([] { parseUrdfString(urdfWithLink(inertial(1.0, 1, 1, 1), "ball"), "ball.urdf"); });
  EXPECT_NE(m.find("ball"), std::string::npos) << m;

  m = inputErrorOf([] { parseUrdfString(urdfWithLink(inertial(1.0, 1, 1, 1), "floating"), "float.urdf"); });
  EXPECT_NE(m.find("joint 'j'"), std::string::npos) << m;
  EXPECT_NE(m.find("unsupported joint type"), std::string::npos) << m;

  m = inputErrorOf([] { parseUrdfString("   ", "empty.urdf"); });
  EXPECT_NE(m.find("empty URDF"), std::string::npos) << m;

  m = inputErrorOf([] { parseUrdfFile("/nonexistent/robot.urdf"); });
  EXPECT_NE(m.find("cannot open URDF file"), std::string::npos) << m;
}

std::string repeated(const std::string& text, int n) {
  std::string out;
  for (int i = 0; i < n; ++i) out += text;
  return out;
}

TEST(RobotModel, RejectsImplausibleValuesAndDeepNesting) {
  auto withLimit = [](const std::string& limit) {
    return "<robot name=\"r\"><link name=\"base\"/><link name=\"arm\">" + inertial(1, 1, 1, 1) +
           "</link><joint name=\"j\" type=\"revolute\"><parent link=\"base\"/><child link=\"arm\"/>"
           "<axis xyz=\"0 0 1\"/><limit lower=\"-1\" upper=\"1\" " +
           limit + "/></joint></robot>";
  };
  const std::vector<std::pair<std::string, std::string>> cases{
      {withLimit("effort=\"-87\" velocity=\"1\""), "got effort -87"},  // was read as unlimited
      {withLimit("effort=\"10\" velocity=\"-2\""), "velocity -2"},
      {urdfWithLink("<inertial><mass value=\"1e308\"/><inertia ixx=\"1\" ixy=\"0\" ixz=\"0\" iyy=\"1\" "
                    "iyz=\"0\" izz=\"1\"/></inertial>"),
       "at most 1e6 kg"},  // ran to NaN
      {urdfWithLink(inertial(1.0, 1e9, 1e9, 1e9)), "beyond 1e6 kg m^2"},
      {"<robot name=\"r\">" + repeated("<a>", 200000) + "</robot>", "nested deeper than 64"},  // crashed
  };
  for (const auto& [xml, expected] : cases) {
    const std::string m = inputErrorOf([&] { parseUrdfString(xml, "hostile.urdf"); });
    EXPECT_NE(m.find("hostile.urdf"), std::string::npos) << m;
    EXPECT_NE(m.find(expected), std::string::npos) << m;
  }
  // Comments, declarations and self-closing tags do not count as nesting; 0 means "not given".
  EXPECT_NO_THROW(parseUrdfString(
      "<?xml version=\"1.0\"?><!-- <a><a><a> -->" + withLimit("effort=\"0\" velocity=\"0\""), "ok.urdf"));
}

TEST(RobotModel, RejectsKinematicLoops) {
  // Two joints give link 'b' two parents: URDF is a tree, so this is a loop a -> b <- c <- a.
  const std::string loop =
      "<robot name=\"loop\"><link name=\"a\"/><link name=\"b\">" + inertial(1, 1, 1, 1) +
      "</link><link name=\"c\">" + inertial(1, 1, 1, 1) +
      "</link>"
      "<joint name=\"ab\" type=\"fixed\"><parent link=\"a\"/><child link=\"b\"/></joint>"
      "<joint name=\"ac\" type=\"fixed\"><parent link=\"a\"/><child link=\"c\"/></joint>"
      "<joint name=\"cb\" type=\"fixed\"><parent link=\"c\"/><child link=\"b\"/></joint></robot>";
  const std::string m = inputErrorOf([&] { parseUrdfString(loop, "loop.urdf"); });
  EXPECT_NE(m.find("loop.urdf"), std::string::npos) << m;
  EXPECT_TRUE(m.find("loop") != std::string::npos || m.find("parent") != std::string::npos) << m;
}

TEST(RobotModel, RejectsMasslessMovingBodiesAndBadLocks) {
  std::string m = inputErrorOf([] { buildModel(parseUrdfString(urdfWithLink(""), "massless.urdf")); });
  EXPECT_NE(m.find("joint 'j'"), std::string::npos) << m;
  EXPECT_NE(m.find("singular"), std::string::npos) << m;
  BuildOptions options;
  options.locked_joints = {{"no_such_joint", 0.0}};
  m = inputErrorOf([&] { buildModel(parseUrdfString(urdfWithLink(inertial(1, 1, 1, 1))), options); });
  EXPECT_NE(m.find("no_such_joint"), std::string::npos) << m;
  options.locked_joints = {{"j", 5.0}};
  m = inputErrorOf([&] { buildModel(parseUrdfString(urdfWithLink(inertial(1, 1, 1, 1))), options); });
  EXPECT_NE(m.find("outside its limits"), std::string::npos) << m;
  const Modeld model = test::pandaModel();
  m = inputErrorOf([&] { model.jointId("panda_joint9"); });
  EXPECT_NE(m.find("panda_joint9"), std::string::npos) << m;
}

TEST(RobotModel, CastToFloatKeepsTheStructure) {
  const Modeld model = test::pandaModel();
  const Model<float> f = model.cast<float>();
  EXPECT_EQ(f.nv, 7);
  EXPECT_EQ(f.frames.size(), model.frames.size());
  EXPECT_NEAR(f.inertias[3].mass, float(model.inertias[3].mass), 1e-6f);
}

}  // namespace
}  // namespace poseservo::robot
