// Explicit instantiations of the robot algorithms for double.
#include "poseservo/robot/derivatives.hpp"

namespace poseservo::robot {

using VectorXd = Eigen::VectorXd;
using RefXd = Eigen::Ref<const VectorXd>;

template void forwardKinematics<double>(const Modeld&, Datad&, const RefXd&);
template void forwardKinematics<double>(const Modeld&, Datad&, const RefXd&, const RefXd&);
template void forwardKinematics<double>(const Modeld&, Datad&, const RefXd&, const RefXd&, const RefXd&);
template void updateGlobalPlacements<double>(const Modeld&, Datad&);
template void updateFramePlacements<double>(const Modeld&, Datad&);
template const SE3d& updateFramePlacement<double>(const Modeld&, Datad&, int);
template Vector6<double> frameVelocity<double>(const Modeld&, const Datad&, int, ReferenceFrame);
template void computeJointJacobians<double>(const Modeld&, Datad&, const RefXd&);
template void computeJointJacobians<double>(const Modeld&, Datad&);
template void computeJointJacobiansTimeVariation<double>(const Modeld&, Datad&, const RefXd&, const RefXd&);
template void frameJacobian<double>(const Modeld&, Datad&, int, ReferenceFrame, JacobianRef<double>);
template void frameJacobianTimeVariation<double>(const Modeld&, Datad&, int, ReferenceFrame,
                                                 JacobianRef<double>);
template const VectorXd& rnea<double>(const Modeld&, Datad&, const RefXd&, const RefXd&, const RefXd&);
template const VectorXd& nonLinearEffects<double>(const Modeld&, Datad&, const RefXd&, const RefXd&);
template const VectorXd& computeGeneralizedGravity<double>(const Modeld&, Datad&, const RefXd&);
template const VectorXd& computeGeneralizedGravity<double>(const Modeld&, Datad&);
template const Eigen::MatrixXd& crba<double>(const Modeld&, Datad&, const RefXd&);
template const VectorXd& aba<double>(const Modeld&, Datad&, const RefXd&, const RefXd&, const RefXd&);
template const Eigen::MatrixXd& computeMinverse<double>(const Modeld&, Datad&, const RefXd&);
template double kineticEnergy<double>(const Modeld&, Datad&, const RefXd&, const RefXd&);
template double potentialEnergy<double>(const Modeld&, Datad&, const RefXd&);
template void computeRNEADerivatives<double>(const Modeld&, Datad&, const RefXd&, const RefXd&, const RefXd&);
template void computeGeneralizedGravityDerivatives<double>(const Modeld&, Datad&, const RefXd&);
template void computeGeneralizedGravityDerivatives<double>(const Modeld&, Datad&);
template void computeGeneralizedGravityDerivativesFromGravity<double>(const Modeld&, Datad&);
template void jointJacobiansFromDerivatives<double>(const Modeld&, Datad&);
template void computeABADerivatives<double>(const Modeld&, Datad&, const RefXd&, const RefXd&, const RefXd&);
template void computeABADerivativesAt<double>(const Modeld&, Datad&, const RefXd&, const RefXd&,
                                              const RefXd&);

}  // namespace poseservo::robot
