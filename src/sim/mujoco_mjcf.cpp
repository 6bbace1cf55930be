#include "poseservo/sim/mujoco_panda.hpp"

#include <sstream>

#include <Eigen/Geometry>

#include "poseservo/core/error.hpp"

namespace poseservo {

// ---- MJCF writer -------------------------------------------------------------------------------

namespace {

void writeVector(std::ostream& out, const char* name, const Eigen::Vector3d& v) {
  out << ' ' << name << "=\"" << v.x() << ' ' << v.y() << ' ' << v.z() << '"';
}

// MuJoCo quaternions are (w, x, y, z).
void writeQuaternion(std::ostream& out, const Eigen::Matrix3d& R) {
  const Eigen::Quaterniond q(R);
  out << " quat=\"" << q.w() << ' ' << q.x() << ' ' << q.y() << ' ' << q.z() << '"';
}

struct MjcfWriter {
  const robot::RobotDescription& description;
  const MujocoModelOptions& options;
  std::ostringstream out;

  // The body of `link` and, depth first, its children's.
  void body(const std::string& link, const robot::JointDescription* joint, int depth) {
    const std::string indent(std::size_t(2 * depth), ' ');
    out << indent << "<body name=\"" << link << '"';
    if (joint) {
      SE3d X_parent_child = joint->X_parent_joint;
      const auto locked = options.locked_joints.find(joint->name);
      if (locked != options.locked_joints.end() && joint->kind != robot::JointKind::fixed)
        X_parent_child = X_parent_child * robot::jointMotion(*joint, locked->second);
      writeVector(out, "pos", X_parent_child.translation());
      writeQuaternion(out, X_parent_child.rotationMatrix());
    }
    out << ">\n";
    if (joint && joint->kind != robot::JointKind::fixed && !options.locked_joints.count(joint->name))
      this->joint(*joint, indent);
    inertial(description.link(link), indent);
    if (options.collision_radius > 0 && description.link(link).inertial) collision(link, indent);
    for (const robot::JointDescription& child : description.joints)
      if (child.parent_link == link) body(child.child_link, &child, depth + 1);
    out << indent << "</body>\n";
  }

  void joint(const robot::JointDescription& j, const std::string& indent) {
    out << indent << "  <joint name=\"" << j.name << "\" type=\""
        << (j.kind == robot::JointKind::prismatic ? "slide" : "hinge") << '"';
    writeVector(out, "axis", j.axis);
    if (options.limits && j.kind != robot::JointKind::continuous)
      out << " limited=\"true\" range=\"" << j.lower << ' ' << j.upper << '"';
    out << " damping=\"" << options.damping << "\" frictionloss=\"" << options.frictionloss
        << "\" armature=\"" << options.armature << "\"/>\n";
  }

  // Capsules along the link's bones, massless (density 0 and no inertia from geoms), touching the
  // world only (contype 1, conaffinity 2).
  void collision(const std::string& link, const std::string& indent) {
    int written = 0;
    for (const robot::JointDescription& child : description.joints) {
      if (child.parent_link != link) continue;
      const Eigen::Vector3d end = child.X_parent_joint.translation();
      if (end.norm() < 1e-3) continue;
      out << indent << "  <geom name=\"" << link << "_capsule" << written++
          << "\" type=\"capsule\" fromto=\"0 0 0 " << end.x() << ' ' << end.y() << ' ' << end.z()
          << "\" size=\"" << options.collision_radius << '"' << kArmContact << "/>\n";
    }
    if (written == 0)
      out << indent << "  <geom name=\"" << link << "_sphere\" type=\"sphere\" size=\""
          << options.collision_radius << '"' << kArmContact << "/>\n";
  }
  static constexpr const char* kArmContact = " contype=\"1\" conaffinity=\"2\" density=\"0\" group=\"3\"";

  void inertial(const robot::LinkDescription& link, const std::string& indent) {
    if (!link.inertial) return;
    const robot::LinkInertial& in = *link.inertial;
    const Eigen::Matrix3d I = options.mass_scale * in.inertia_at_com;
    out << indent << "  <inertial";
    writeVector(out, "pos", in.com);
    out << " mass=\"" << options.mass_scale * in.mass << "\" fullinertia=\"" << I(0, 0) << ' ' << I(1, 1)
        << ' ' << I(2, 2) << ' ' << I(0, 1) << ' ' << I(0, 2) << ' ' << I(1, 2) << "\"/>\n";
  }
};

}  // namespace

std::string mujocoXml(const robot::RobotDescription& description, const MujocoModelOptions& options) {
  if (options.integrator != "RK4" && options.integrator != "Euler")
    throw InputError({"", -1, "integrator"},
                     "unknown MuJoCo integrator '" + options.integrator + "' (known: RK4, Euler)");
  for (const auto& [name, position] : options.locked_joints) description.joint(name);  // throws if unknown
  for (const std::optional<MujocoBox>* box : {&options.table, &options.object})
    if (*box && !((*box)->half_extents.array() > 0).all())
      throw InputError({"", -1, box == &options.table ? "table" : "object"},
                       "a MuJoCo box needs positive half extents");
  if (!(options.collision_radius >= 0))
    throw InputError({"", -1, "collision_radius"}, "collision_radius must be >= 0");
  const bool contact = options.collision_radius > 0 && (options.table || options.object);
  MjcfWriter writer{description, options, {}};
  std::ostringstream& out = writer.out;
  out.precision(17);
  out << "<mujoco model=\"" << description.name << "\">\n"
      << "  <compiler angle=\"radian\" boundmass=\"0\" boundinertia=\"0\" inertiafromgeom=\"false\"/>\n"
      << "  <option timestep=\"" << options.timestep << "\" gravity=\"0 0 -9.81\" integrator=\""
      << options.integrator << "\">\n"
      << "    <flag contact=\"" << (contact ? "enable" : "disable") << "\"/>\n"
      << "  </option>\n"
      << "  <worldbody>\n";
  writer.body(description.rootLink(), nullptr, 2);
  constexpr const char* world_contact = " contype=\"2\" conaffinity=\"1\"";
  if (options.table) {
    out << "    <geom name=\"table\" type=\"box\"";
    writeVector(out, "pos", options.table->center);
    writeVector(out, "size", options.table->half_extents);
    out << world_contact << "/>\n";
  }
  if (options.object) {
    out << "    <body name=\"object\" mocap=\"true\">\n      <geom name=\"object\" type=\"box\"";
    writeVector(out, "pos", options.object->center);
    writeVector(out, "size", options.object->half_extents);
    out << world_contact << "/>\n    </body>\n";
  }
  out << "  </worldbody>\n</mujoco>\n";
  return out.str();
}

}  // namespace poseservo
