// Description -> Model: depth-first over the tree, merging fixed (and locked) joints into their
// parent body and rotating every movable joint frame so that its axis is z.
#include "poseservo/robot/model.hpp"

#include <algorithm>
#include <cmath>
#include <set>
#include <string>

#include "poseservo/core/error.hpp"

namespace poseservo::robot {

template class Model<double>;
template struct Data<double>;

namespace {

/// A rotation taking z onto the unit vector `axis`.
SO3d alignZWith(const Eigen::Vector3d& axis) {
  const Eigen::Vector3d z = Eigen::Vector3d::UnitZ();
  const double cos_angle = std::clamp(z.dot(axis), -1.0, 1.0);
  if (cos_angle > 1.0 - 1e-12) return SO3d();
  if (cos_angle < -1.0 + 1e-12) return SO3d::rotX(3.14159265358979323846);
  const Eigen::Vector3d n = z.cross(axis).normalized();
  return SO3d::exp(n * std::acos(cos_angle));
}

struct Builder {
  const RobotDescription& description;
  const BuildOptions& options;
  Modeld model;
  std::vector<double> lower, upper, velocity, effort, damping, friction;
  std::set<std::string> locked_used;

  void addInertial(const LinkDescription& link, int joint, const SE3d& X_joint_link) {
    if (!link.inertial) return;
    const auto& in = *link.inertial;
    model.inertias[std::size_t(joint)] +=
        Inertia<double>::fromMassComInertia(in.mass, in.com, in.inertia_at_com).transformed(X_joint_link);
  }

  void visit(const std::string& link_name, int joint, const SE3d& X_joint_link) {
    const LinkDescription& link = description.link(link_name);
    model.frames.push_back({link_name, joint, X_joint_link, FrameType::body});
    addInertial(link, joint, X_joint_link);

    std::vector<const JointDescription*> children;
    for (const auto& j : description.joints)
      if (j.parent_link == link_name) children.push_back(&j);
    std::sort(children.begin(), children.end(),
              [](const auto* a, const auto* b) { return a->name < b->name; });

    for (const JointDescription* j : children) {
      const SE3d X_joint_urdfjoint = X_joint_link * j->X_parent_joint;
      const auto locked = options.locked_joints.find(j->name);
      if (j->kind == JointKind::fixed || locked != options.locked_joints.end()) {
        const double q = j->kind == JointKind::fixed ? 0.0 : locked->second;
        if (j->kind != JointKind::fixed) {
          locked_used.insert(j->name);
          if (!(q >= j->lower && q <= j->upper))
            throw InputError(
                {description.source, -1, "joint '" + j->name + "'"},
                detail::concat("locked at ", q, ", outside its limits [", j->lower, ", ", j->upper, "]"));
        }
        model.frames.push_back({j->name, joint, X_joint_urdfjoint, FrameType::fixed_joint});
        visit(j->child_link, joint, X_joint_urdfjoint * jointMotion(*j, q));
        continue;
      }
      const SO3d R_align = alignZWith(j->axis);
      const int id = model.njoints++;
      model.parents.push_back(joint);
      model.joint_placements.push_back(X_joint_urdfjoint * SE3d(R_align, Eigen::Vector3d::Zero()));
      model.joint_types.push_back(j->kind == JointKind::prismatic ? JointType::prismatic
                                                                  : JointType::revolute);
      model.inertias.emplace_back();
      model.joint_names.push_back(j->name);
      model.subtree_last.push_back(id);
      lower.push_back(j->lower);
      upper.push_back(j->upper);
      velocity.push_back(j->velocity_limit);
      effort.push_back(j->effort_limit);
      damping.push_back(j->damping);
      friction.push_back(j->friction);
      const SE3d X_aligned_urdf(R_align.inverse(), Eigen::Vector3d::Zero());
      model.frames.push_back({j->name, id, X_aligned_urdf, FrameType::joint});
      visit(j->child_link, id, X_aligned_urdf);
      // The subtree of `id` ends with the last joint created below it; propagate upward.
      for (int a = joint;; a = model.parents[std::size_t(a)]) {
        model.subtree_last[std::size_t(a)] =
            std::max(model.subtree_last[std::size_t(a)], model.subtree_last[std::size_t(id)]);
        if (a == 0) break;
      }
    }
  }
};

Eigen::VectorXd toVector(const std::vector<double>& v) {
  return Eigen::Map<const Eigen::VectorXd>(v.data(), Eigen::Index(v.size()));
}

}  // namespace

SE3d jointMotion(const JointDescription& j, double q) {
  if (j.kind == JointKind::prismatic) return SE3d::fromTranslation(j.axis * q);
  return SE3d(SO3d::exp(j.axis * q), Eigen::Vector3d::Zero());
}

Modeld buildModel(const RobotDescription& description, const BuildOptions& options) {
  validate(description);
  Builder b{description, options, {}, {}, {}, {}, {}, {}, {}, {}};
  b.model.name = description.name;
  b.model.frames.push_back({"universe", 0, SE3d(), FrameType::fixed_joint});
  b.visit(description.rootLink(), 0, SE3d());
  for (const auto& [joint, q] : options.locked_joints) {
    if (!b.locked_used.count(joint))
      throw InputError({description.source, -1, "joint '" + joint + "'"},
                       "cannot lock it: no such movable joint in the description");
  }
  Modeld& m = b.model;
  m.nq = m.nv = m.njoints - 1;
  m.lower_position_limit = toVector(b.lower);
  m.upper_position_limit = toVector(b.upper);
  m.velocity_limit = toVector(b.velocity);
  m.effort_limit = toVector(b.effort);
  m.damping = toVector(b.damping);
  m.friction = toVector(b.friction);
  m.armature = Eigen::VectorXd::Zero(m.nv);
  for (int i = 1; i < m.njoints; ++i) {
    // A body that carries no mass at all below it makes the mass matrix singular.
    double subtree_mass = 0;
    for (int k = i; k <= m.subtree_last[std::size_t(i)]; ++k) subtree_mass += m.inertias[std::size_t(k)].mass;
    if (!(subtree_mass > 0))
      throw InputError(
          {description.source, -1, "joint '" + m.joint_names[std::size_t(i)] + "'"},
          "moves no mass (its child links have no <inertial>): the mass matrix would be singular");
  }
  return m;
}

Modeld buildModelFromUrdf(const std::string& path, const BuildOptions& options) {
  return buildModel(parseUrdfFile(path), options);
}

}  // namespace poseservo::robot

namespace poseservo::robot::detail {

void throwSizeMismatch(const char* function, const char* argument, long got, long expected) {
  throw InvalidArgument(std::string(function) + ": " + argument + " has size " + std::to_string(got) +
                        ", the model needs " + std::to_string(expected));
}

}  // namespace poseservo::robot::detail
