#pragma once
/// A robot's kinematic tree as written in its description file, before it is turned into a
/// Model: links with inertials, joints with types, origins, axes and limits. Parsed from URDF with
/// urdfdom and validated (physical inertias, a tree with one root), with errors naming the element.

#include <optional>
#include <string>
#include <vector>

#include "poseservo/core/se3.hpp"

namespace poseservo::robot {

struct LinkInertial {
  double mass = 0.0;
  Eigen::Vector3d com = Eigen::Vector3d::Zero();             // in the link frame
  Eigen::Matrix3d inertia_at_com = Eigen::Matrix3d::Zero();  // expressed in the link frame axes
};

struct LinkDescription {
  std::string name;
  std::optional<LinkInertial> inertial;  // absent: massless (a pure frame)
};

enum class JointKind { revolute, continuous, prismatic, fixed };

struct JointDescription {
  std::string name;
  JointKind kind = JointKind::fixed;
  std::string parent_link;
  std::string child_link;
  SE3d X_parent_joint;                              // joint frame in the parent link frame
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();  // unit, in the joint frame
  double lower = -1e300, upper = 1e300;             // position limits (none for continuous)
  double velocity_limit = 1e300, effort_limit = 1e300;
  double damping = 0.0, friction = 0.0;
};

struct RobotDescription {
  std::string name;
  std::string source;  // file name, for messages
  std::vector<LinkDescription> links;
  std::vector<JointDescription> joints;

  const LinkDescription& link(const std::string& name) const;
  const JointDescription& joint(const std::string& name) const;
  /// The link that is no joint's child. Throws if there is not exactly one.
  std::string rootLink() const;
};

/// Parses and validates a URDF file. Throws InputError naming the file and the link or joint.
RobotDescription parseUrdfFile(const std::string& path);
/// Same from URDF text; `source` names it in messages.
RobotDescription parseUrdfString(const std::string& xml, const std::string& source = "<urdf string>");

/// Checks the description: unique names, a tree with one root and no loops, physical inertias
/// (mass > 0, inertia positive definite and obeying the triangle inequality), sane limits.
void validate(const RobotDescription& description);

/// The motion of a movable joint at position q (rad or m), in its own (URDF) joint frame: a turn
/// about its axis, or a slide along it for a prismatic joint.
SE3d jointMotion(const JointDescription& joint, double q);

}  // namespace poseservo::robot
