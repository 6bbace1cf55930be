#pragma once
// Robots for the robot/ and control/ tests: the project's Panda and a planar 2-link arm whose
// dynamics are known in closed form.

#include <random>
#include <string>

#include "poseservo/core/data_path.hpp"
#include "poseservo/robot/model.hpp"

namespace poseservo::test {

/// The Panda of data/panda.urdf; fingers locked (7 DoF) unless `with_fingers`.
inline robot::Modeld pandaModel(bool with_fingers = false) {
  robot::BuildOptions options;
  if (!with_fingers) options.locked_joints = {{"panda_finger_joint1", 0.02}, {"panda_finger_joint2", 0.02}};
  return robot::buildModelFromUrdf(dataPath("panda.urdf"), options);
}

struct TwoLinkParameters {
  double l1 = 0.7, lc1 = 0.35, lc2 = 0.25, m1 = 1.3, m2 = 0.8, I1 = 0.05, I2 = 0.03;
};

/// A planar arm: joints about z, links along x, gravity set to -y by the caller.
inline std::string twoLinkUrdf(const TwoLinkParameters& p = {}) {
  auto inertial = [](double m, double lc, double I) {
    return "<inertial><origin xyz=\"" + std::to_string(lc) + " 0 0\"/><mass value=\"" + std::to_string(m) +
           "\"/><inertia ixx=\"0.001\" ixy=\"0\" ixz=\"0\" iyy=\"" + std::to_string(I) + "\" iyz=\"0\" izz=\"" +
           std::to_string(I) + "\"/></inertial>";
  };
  return "<robot name=\"two_link\">"
         "<link name=\"base\"/>"
         "<link name=\"link1\">" + inertial(p.m1, p.lc1, p.I1) + "</link>"
         "<link name=\"link2\">" + inertial(p.m2, p.lc2, p.I2) + "</link>"
         "<link name=\"tip\"/>"
         "<joint name=\"j1\" type=\"continuous\"><parent link=\"base\"/><child link=\"link1\"/>"
         "<axis xyz=\"0 0 1\"/></joint>"
         "<joint name=\"j2\" type=\"continuous\"><parent link=\"link1\"/><child link=\"link2\"/>"
         "<origin xyz=\"" + std::to_string(p.l1) + " 0 0\"/><axis xyz=\"0 0 1\"/></joint>"
         "<joint name=\"tip_joint\" type=\"fixed\"><parent link=\"link2\"/><child link=\"tip\"/>"
         "<origin xyz=\"0.5 0 0\"/></joint>"
         "</robot>";
}

inline std::mt19937& robotRng() {
  static std::mt19937 rng(4242);
  return rng;
}

inline Eigen::VectorXd randomVector(int n, double scale = 1.0) {
  std::normal_distribution<double> d(0.0, scale);
  Eigen::VectorXd v(n);
  for (int i = 0; i < n; ++i) v(i) = d(robotRng());
  return v;
}

}  // namespace poseservo::test
