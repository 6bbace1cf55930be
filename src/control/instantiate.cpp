// Explicit instantiations of the control templates for double.
#include "poseservo/control/fddp.hpp"
#include "poseservo/control/free_fwd_dynamics.hpp"
#include "poseservo/control/riccati_feedback.hpp"

namespace poseservo::control {
template struct ActionData<double>;
template class ActionModelLQR<double>;
template class CostModel<double>;
template class FramePlacementCost<double>;
template class StateCost<double>;
template class FrameVelocityCost<double>;
template class ControlGravityCost<double>;
template class CostSum<double>;
template struct DifferentialActionData<double>;
template class DifferentialActionModelFreeFwdDynamics<double>;
template class IntegratedActionModelEuler<double>;
template class IntegratedActionModelRK4<double>;
template class ShootingProblem<double>;
template class SolverFDDP<double>;
template class RiccatiFeedback<double>;
}  // namespace poseservo::control
