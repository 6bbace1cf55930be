#pragma once
// For the tests that hold poseservo against MuJoCo (tests/robot, tests/sim).
#include <mujoco/mujoco.h>
#include <Eigen/Core>

#include "poseservo/robot/description.hpp"

namespace poseservo::test {

/// The description with each link's inertial replaced by the one MuJoCo compiled into `m` (it
/// stores principal moments and axes found by an eigen-solver, ~4e-8 relative off the URDF's
/// values), so that a comparison with MuJoCo is of the algorithms alone.
inline robot::RobotDescription withMujocoInertias(robot::RobotDescription description, const mjModel* m) {
  for (robot::LinkDescription& link : description.links) {
    const int b = mj_name2id(m, mjOBJ_BODY, link.name.c_str());
    if (!link.inertial || b < 0) continue;
    double R[9];
    mju_quat2Mat(R, m->body_iquat + 4 * b);
    const Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> axes(R);
    const Eigen::Map<const Eigen::Vector3d> principal(m->body_inertia + 3 * b);
    link.inertial->mass = m->body_mass[b];
    link.inertial->com = Eigen::Map<const Eigen::Vector3d>(m->body_ipos + 3 * b);
    link.inertial->inertia_at_com = axes * principal.asDiagonal() * axes.transpose();
  }
  return description;
}

}  // namespace poseservo::test
