#pragma once
/// Rigid-body model of a robot arm (the immutable half of the Model/Data split) and the Data
/// workspace that every algorithm writes into, one per thread.
///
/// Joints are numbered in depth-first order; joint 0 is the universe (the fixed base). Every
/// movable joint has one degree of freedom and moves about (revolute) or along (prismatic) the
/// z axis of its own joint frame: URDF axes are rotated onto z when the model is built. Fixed
/// joints are merged into their parent body; each link and each fixed joint stays available as a
/// Frame. Twists, Jacobians and forces are [linear; angular].

#include <map>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Cholesky>
#include <Eigen/Core>

#include "poseservo/core/se3.hpp"
#include "poseservo/robot/description.hpp"
#include "poseservo/robot/spatial.hpp"

namespace poseservo::robot {

enum class JointType { revolute, prismatic };
enum class FrameType { body, joint, fixed_joint, operational };
/// Where a frame Jacobian or velocity is expressed (as in Pinocchio).
enum class ReferenceFrame {
  local,               ///< in the frame itself
  world,               ///< spatial, in world coordinates at the world origin
  local_world_aligned  ///< at the frame origin, with world-aligned axes
};

template <class S>
struct Frame {
  std::string name;
  int parent_joint = 0;
  SE3<S> placement;  ///< pose of the frame in its parent joint frame
  FrameType type = FrameType::body;
};

template <class Scalar_>
class Model {
 public:
  using Scalar = Scalar_;
  using VectorX = Eigen::Matrix<Scalar, Eigen::Dynamic, 1>;
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;

  std::string name;
  int nq = 0;
  int nv = 0;
  int njoints = 1;  ///< including the universe

  // Per joint (index 0 = universe, unused entries for it).
  std::vector<int> parents{0};
  std::vector<SE3<Scalar>> joint_placements{SE3<Scalar>()};  ///< X_{parent joint, joint} at q = 0
  std::vector<JointType> joint_types{JointType::revolute};
  std::vector<Inertia<Scalar>> inertias{Inertia<Scalar>()};  ///< body of the joint, in its frame
  std::vector<std::string> joint_names{"universe"};
  std::vector<int> subtree_last{0};  ///< last joint of the (contiguous) subtree rooted at each joint

  // Per degree of freedom (index = joint - 1).
  VectorX lower_position_limit, upper_position_limit, velocity_limit, effort_limit;
  VectorX damping, friction;
  VectorX armature;  ///< rotor inertia added to the mass matrix diagonal (0 unless set)

  std::vector<Frame<Scalar>> frames;
  Vector3 gravity = Vector3(Scalar(0), Scalar(0), Scalar(-9.81));

  /// Index of a movable joint by name; throws InputError listing the known names.
  int jointId(const std::string& joint_name) const;
  /// Index of a frame by name; throws InputError listing the known names.
  int frameId(const std::string& frame_name) const;
  bool hasFrame(const std::string& frame_name) const;
  /// Adds an operational frame (a camera, a tool tip) placed on an existing frame.
  int addFrame(const std::string& frame_name, const std::string& parent_frame,
               const SE3<Scalar>& X_parent_frame);
  /// True if joint a is joint b or one of its ancestors.
  bool supports(int a, int b) const { return a <= b && b <= subtree_last[std::size_t(a)]; }

  template <class NewScalar>
  Model<NewScalar> cast() const;
};

using Modeld = Model<double>;

/// Options for turning a description into a model.
struct BuildOptions {
  /// Movable joints to lock at the given position (the reduced model): treated as fixed joints.
  std::map<std::string, double> locked_joints;
};

/// Builds the model of a robot description (validated first). Throws InputError on a bad
/// description or an unknown locked joint.
Modeld buildModel(const RobotDescription& description, const BuildOptions& options = {});
/// parseUrdfFile + buildModel.
Modeld buildModelFromUrdf(const std::string& path, const BuildOptions& options = {});

/// The mutable workspace of the algorithms, sized for one model. Each thread owns its own.
template <class Scalar_>
struct Data {
  using Scalar = Scalar_;
  using VectorX = Eigen::Matrix<Scalar, Eigen::Dynamic, 1>;
  using MatrixX = Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic>;
  using Matrix6X = Eigen::Matrix<Scalar, 6, Eigen::Dynamic>;

  explicit Data(const Model<Scalar>& model);

  // Kinematics, per joint: local (joint frame) and world quantities.
  std::vector<SE3<Scalar>> liMi;         ///< X_{parent, i}
  std::vector<SE3<Scalar>> oMi;          ///< X_{world, i}
  std::vector<SE3<Scalar>> oMf;          ///< frame placements in the world
  std::vector<Vector6<Scalar>> v, a, f;  ///< body velocity, acceleration, force, in joint frames
  Matrix6X J, dJ;                        ///< world (spatial) joint Jacobian and its time derivative

  // Dynamics results.
  VectorX tau, ddq, nle, g;
  MatrixX M, Minv;
  MatrixX dtau_dq, dtau_dv, ddq_dq, ddq_dv;  // ddq_dtau is Minv
  MatrixX dg_dq;                             ///< d g / d q (symmetric: the Hessian of the potential)

  // Workspaces.
  std::vector<Inertia<Scalar>> Ycrb;
  std::vector<Vector6<Scalar>> Fcrb;  // CRBA: Ic_i S_i, carried towards the root
  std::vector<Matrix6<Scalar>> Yaba;
  std::vector<Vector6<Scalar>> pA, c, U;
  VectorX D, u;
  std::vector<Vector6<Scalar>> oS, ov, oa, of, oh;  // world-frame RNEA quantities (derivatives)
  std::vector<Eigen::Matrix<Scalar, 3, 3>> oB;      // composite angular block of I (v x) + its transpose
  std::vector<Vector6<Scalar>> rI, rC;              // Ic S_i and (Cc^T + Cc) S_i + S_i x* H_i (derivatives)
  std::vector<Eigen::Matrix<Scalar, 3, 1>> oH;      // composite first moment sum m c, world frame
  VectorX Mc;                                       // composite mass per joint (index i - 1)
  MatrixX L;                                        // Cholesky factor of M (workspace)
};

using Datad = Data<double>;

extern template class Model<double>;
extern template struct Data<double>;

}  // namespace poseservo::robot

#include "poseservo/robot/model.hxx"
