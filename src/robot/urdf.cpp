// URDF -> RobotDescription through urdfdom, with the parser's own messages captured so that a
// malformed file yields one exception that says what and where.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include <console_bridge/console.h>
#include <urdf_parser/urdf_parser.h>

#include <Eigen/Eigenvalues>

#include "poseservo/core/error.hpp"
#include "poseservo/robot/description.hpp"

namespace poseservo::robot {
namespace {

/// Collects console_bridge messages (urdfdom's error channel) while alive.
class CapturedParserMessages : public console_bridge::OutputHandler {
 public:
  CapturedParserMessages() : previous_level_(console_bridge::getLogLevel()) {
    console_bridge::useOutputHandler(this);
    console_bridge::setLogLevel(console_bridge::CONSOLE_BRIDGE_LOG_WARN);
  }
  ~CapturedParserMessages() override {
    console_bridge::restorePreviousOutputHandler();
    console_bridge::setLogLevel(previous_level_);
  }
  void log(const std::string& text, console_bridge::LogLevel, const char*, int) override {
    if (!messages_.empty()) messages_ += "; ";
    messages_ += text;
  }
  const std::string& messages() const { return messages_; }

 private:
  std::string messages_;
  console_bridge::LogLevel previous_level_;
};

SE3d toSE3(const urdf::Pose& pose) {
  const Eigen::Quaterniond q(pose.rotation.w, pose.rotation.x, pose.rotation.y, pose.rotation.z);
  return SE3d::fromQuaternion(q, Eigen::Vector3d(pose.position.x, pose.position.y, pose.position.z));
}

/// A line number for `<tag name="name"` in the text, or -1 (urdfdom does not report lines).
int findLine(const std::string& xml, const std::string& tag, const std::string& name) {
  for (const char quote : {'"', '\''}) {
    const std::string needle = "name=" + std::string(1, quote) + name + std::string(1, quote);
    std::size_t at = 0;
    while ((at = xml.find(needle, at)) != std::string::npos) {
      const std::size_t open = xml.rfind('<', at);
      if (open != std::string::npos && xml.compare(open + 1, tag.size(), tag) == 0)
        return 1 + static_cast<int>(std::count(xml.begin(), xml.begin() + long(open), '\n'));
      at += needle.size();
    }
  }
  return -1;
}

[[noreturn]] void failAt(const RobotDescription& d, const std::string& tag, const std::string& name,
                         const std::string& message, const std::string& xml = {}) {
  throw InputError({d.source, xml.empty() ? -1 : findLine(xml, tag, name), tag + " '" + name + "'"}, message);
}

constexpr double kMaxOffset = 100.0;  ///< m, of a joint or centre of mass from its parent frame

void validateWithText(const RobotDescription& d, const std::string& xml) {
  std::set<std::string> link_names;
  for (const auto& link : d.links) {
    if (!link_names.insert(link.name).second) failAt(d, "link", link.name, "duplicate link name", xml);
    if (!link.inertial) continue;
    const LinkInertial& in = *link.inertial;
    if (!(std::isfinite(in.mass) && in.mass > 0 && in.mass <= 1e6))
      failAt(d, "link", link.name,
             detail::concat("inertial mass must be > 0 and at most 1e6 kg, got ", in.mass), xml);
    if (!in.com.allFinite() || !in.inertia_at_com.allFinite())
      failAt(d, "link", link.name, "inertial origin or inertia has NaN or infinite values", xml);
    if (in.com.cwiseAbs().maxCoeff() > kMaxOffset)
      failAt(d, "link", link.name,
             detail::concat("inertial origin beyond ", kMaxOffset, " m: ", in.com.transpose()), xml);
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(in.inertia_at_com);
    const Eigen::Vector3d m = eig.eigenvalues();  // ascending
    if (!(m(0) > 0))
      failAt(d, "link", link.name,
             detail::concat("inertia must be positive definite, principal moments are ", m.transpose()), xml);
    if (m(2) > 1e6)
      failAt(d, "link", link.name,
             detail::concat("inertia beyond 1e6 kg m^2 (principal moments ", m.transpose(), ")"), xml);
    const double tolerance = 1e-9 * m(2);
    if (m(0) + m(1) < m(2) - tolerance)
      failAt(d, "link", link.name,
             detail::concat("inertia breaks the triangle inequality (principal moments ", m.transpose(),
                            ": the two smallest must sum to at least the largest)"),
             xml);
  }
  std::set<std::string> joint_names;
  std::map<std::string, std::string> parent_of;  // child link -> joint
  for (const auto& j : d.joints) {
    if (!joint_names.insert(j.name).second) failAt(d, "joint", j.name, "duplicate joint name", xml);
    if (!link_names.count(j.parent_link))
      failAt(d, "joint", j.name, "parent link '" + j.parent_link + "' does not exist", xml);
    if (!link_names.count(j.child_link))
      failAt(d, "joint", j.name, "child link '" + j.child_link + "' does not exist", xml);
    if (!parent_of.emplace(j.child_link, j.name).second)
      failAt(d, "joint", j.name,
             "link '" + j.child_link + "' is already the child of joint '" + parent_of[j.child_link] +
                 "': a kinematic loop (URDF describes trees only)",
             xml);
    // A robot is metres across: an origin 100 m or more away (or NaN) is a typo or an attack.
    const Eigen::Vector3d origin = j.X_parent_joint.translation();
    if (!origin.allFinite() || origin.cwiseAbs().maxCoeff() > kMaxOffset ||
        !j.X_parent_joint.rotationMatrix().allFinite())
      failAt(
          d, "joint", j.name,
          detail::concat("origin xyz must be finite and within ", kMaxOffset, " m, got ", origin.transpose()),
          xml);
    if (j.kind != JointKind::fixed && !(std::abs(j.axis.norm() - 1.0) < 1e-6))
      failAt(d, "joint", j.name, detail::concat("axis must be a unit vector, got ", j.axis.transpose()), xml);
    if (j.kind == JointKind::revolute || j.kind == JointKind::prismatic) {
      if (!(j.lower <= j.upper))
        failAt(d, "joint", j.name, detail::concat("limit lower ", j.lower, " > upper ", j.upper), xml);
    }
    if (!(j.effort_limit > 0) || !(j.velocity_limit > 0))
      failAt(d, "joint", j.name,
             detail::concat("effort and velocity limits must be > 0, got effort ", j.effort_limit,
                            " and velocity ", j.velocity_limit),
             xml);
    if (!(j.damping >= 0) || !(j.friction >= 0))
      failAt(d, "joint", j.name, "damping and friction must be >= 0", xml);
  }
  // Exactly one root, and every link reaches it (no cycle among the others).
  const std::string root = d.rootLink();
  std::map<std::string, std::string> parent_link;
  for (const auto& j : d.joints) parent_link[j.child_link] = j.parent_link;
  for (const auto& link : d.links) {
    std::string at = link.name;
    for (std::size_t steps = 0; at != root; ++steps) {
      if (steps > d.links.size())
        failAt(d, "link", link.name, "is on a kinematic loop that does not reach the root", xml);
      at = parent_link.at(at);
    }
  }
}

RobotDescription convert(const urdf::ModelInterface& model, const std::string& source) {
  RobotDescription d;
  d.name = model.getName();
  d.source = source;
  for (const auto& [name, link] : model.links_) {
    LinkDescription ld;
    ld.name = name;
    if (link->inertial) {
      const auto& in = *link->inertial;
      LinkInertial li;
      li.mass = in.mass;
      const SE3d X_link_com = toSE3(in.origin);
      li.com = X_link_com.translation();
      Eigen::Matrix3d I_com;
      I_com << in.ixx, in.ixy, in.ixz, in.ixy, in.iyy, in.iyz, in.ixz, in.iyz, in.izz;
      // URDF gives the inertia in the inertial frame's axes; express it in the link axes.
      const Eigen::Matrix3d& R = X_link_com.rotationMatrix();
      li.inertia_at_com = R * I_com * R.transpose();
      ld.inertial = li;
    }
    d.links.push_back(std::move(ld));
  }
  for (const auto& [name, joint] : model.joints_) {
    JointDescription jd;
    jd.name = name;
    jd.parent_link = joint->parent_link_name;
    jd.child_link = joint->child_link_name;
    jd.X_parent_joint = toSE3(joint->parent_to_joint_origin_transform);
    jd.axis = Eigen::Vector3d(joint->axis.x, joint->axis.y, joint->axis.z);
    switch (joint->type) {
      case urdf::Joint::REVOLUTE:
        jd.kind = JointKind::revolute;
        break;
      case urdf::Joint::CONTINUOUS:
        jd.kind = JointKind::continuous;
        break;
      case urdf::Joint::PRISMATIC:
        jd.kind = JointKind::prismatic;
        break;
      case urdf::Joint::FIXED:
        jd.kind = JointKind::fixed;
        break;
      default:
        throw InputError({source, -1, "joint '" + name + "'"},
                         "unsupported joint type (floating, planar and unknown joints are not handled; "
                         "use revolute, continuous, prismatic or fixed)");
    }
    if (joint->limits && jd.kind != JointKind::continuous) {
      jd.lower = joint->limits->lower;
      jd.upper = joint->limits->upper;
    }
    if (joint->limits) {
      // 0 is how URDF says "not given" (the attributes default to it); a negative or non-finite
      // value is an error (validate), not "unlimited".
      const double velocity = joint->limits->velocity, effort = joint->limits->effort;
      jd.velocity_limit = velocity == 0 ? 1e300 : velocity;
      jd.effort_limit = effort == 0 ? 1e300 : effort;
    }
    if (joint->dynamics) {
      jd.damping = joint->dynamics->damping;
      jd.friction = joint->dynamics->friction;
    }
    d.joints.push_back(std::move(jd));
  }
  return d;
}

}  // namespace

const LinkDescription& RobotDescription::link(const std::string& n) const {
  for (const auto& l : links)
    if (l.name == n) return l;
  throw InputError({source, -1, "link '" + n + "'"}, "no such link");
}

const JointDescription& RobotDescription::joint(const std::string& n) const {
  for (const auto& j : joints)
    if (j.name == n) return j;
  throw InputError({source, -1, "joint '" + n + "'"}, "no such joint");
}

std::string RobotDescription::rootLink() const {
  std::set<std::string> children;
  for (const auto& j : joints) children.insert(j.child_link);
  std::vector<std::string> roots;
  for (const auto& l : links)
    if (!children.count(l.name)) roots.push_back(l.name);
  if (roots.size() != 1) {
    std::string list;
    for (const auto& r : roots) list += (list.empty() ? "" : ", ") + r;
    throw InputError(
        {source, -1, {}},
        detail::concat("a robot needs exactly one root link, found ", roots.size(),
                       roots.empty() ? " (every link has a parent: a kinematic loop)" : " (" + list + ")"));
  }
  return roots.front();
}

void validate(const RobotDescription& description) { validateWithText(description, {}); }

namespace {
/// The deepest element nesting of an XML text (comments, declarations, CDATA and processing
/// instructions skipped), and the line where it first passes `limit` (0: it does not).
int lineBeyondNesting(const std::string& xml, int limit) {
  int depth = 0, line = 1;
  for (std::size_t i = 0; i < xml.size(); ++i) {
    if (xml[i] == '\n') ++line;
    if (xml[i] != '<') continue;
    auto skipTo = [&](const char* end) {
      const std::size_t e = xml.find(end, i);
      const std::size_t stop = e == std::string::npos ? xml.size() : e + std::strlen(end) - 1;
      line += int(std::count(xml.begin() + std::ptrdiff_t(i), xml.begin() + std::ptrdiff_t(stop), '\n'));
      i = stop;
    };
    if (xml.compare(i, 4, "<!--") == 0) {
      skipTo("-->");
    } else if (xml.compare(i, 9, "<![CDATA[") == 0) {
      skipTo("]]>");
    } else if (xml.compare(i, 2, "<?") == 0 || xml.compare(i, 2, "<!") == 0) {
      skipTo(">");
    } else if (xml.compare(i, 2, "</") == 0) {
      --depth;
      skipTo(">");
    } else {
      const std::size_t close = xml.find('>', i);
      const bool self_closing = close != std::string::npos && close > i && xml[close - 1] == '/';
      if (!self_closing && ++depth > limit) return line;
      skipTo(">");
    }
  }
  return 0;
}
/// The line of the first byte that is not part of a well-formed UTF-8 sequence, or 0. TinyXML
/// 2.6 skips a multi-byte sequence by its lead byte's length, so a truncated one at the end of
/// the text made it read past the buffer (found by fuzz_urdf under ASan).
int lineOfInvalidUtf8(const std::string& xml) {
  int line = 1;
  for (std::size_t i = 0; i < xml.size();) {
    const auto byte = static_cast<unsigned char>(xml[i]);
    if (byte == '\n') ++line;
    const std::size_t length = byte < 0x80           ? 1
                               : (byte >> 5) == 0x6  ? 2
                               : (byte >> 4) == 0xe  ? 3
                               : (byte >> 3) == 0x1e ? 4
                                                     : 0;
    if (length == 0 || byte == 0 || i + length > xml.size()) return line;
    for (std::size_t k = 1; k < length; ++k)
      if ((static_cast<unsigned char>(xml[i + k]) >> 6) != 0x2) return line;
    i += length;
  }
  return 0;
}
}  // namespace

RobotDescription parseUrdfString(const std::string& xml, const std::string& source) {
  if (xml.find_first_not_of(" \t\r\n") == std::string::npos) throw InputError({source, -1, {}}, "empty URDF");
  if (const int line = lineOfInvalidUtf8(xml))
    throw InputError({source, line, {}}, "not valid UTF-8 text (or a NUL byte)");
  // The XML parser recurses once per nesting level: refuse what no robot description needs.
  if (const int line = lineBeyondNesting(xml, 64))
    throw InputError({source, line, {}}, "XML nested deeper than 64 elements");
  urdf::ModelInterfaceSharedPtr model;
  std::string messages;
  {
    CapturedParserMessages capture;
    model = urdf::parseURDF(xml);
    messages = capture.messages();
  }
  if (!model) {
    throw InputError({source, -1, {}},
                     "not a valid URDF: " + (messages.empty() ? std::string("parse failed") : messages));
  }
  RobotDescription d = convert(*model, source);
  validateWithText(d, xml);
  return d;
}

RobotDescription parseUrdfFile(const std::string& path) {
  std::ifstream file(path);
  if (!file) throw InputError({path, -1, {}}, "cannot open URDF file");
  std::stringstream text;
  text << file.rdbuf();
  return parseUrdfString(text.str(), path);
}

}  // namespace poseservo::robot
