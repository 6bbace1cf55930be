#pragma once
/// The 1 kHz law between MPC solutions: tau = tau0 + K0 (x0 (-) x), saturated to the effort
/// limits. The MPC thread publishes a RiccatiCommand through a LatestValue slot; the real-time
/// thread evaluates it against the measured state and never blocks or throws.

#include "poseservo/control/action.hpp"
#include "poseservo/core/clock.hpp"

namespace poseservo::control {

/// What one MPC solution hands to the real-time loop.
template <class S>
struct RiccatiCommand {
  Timestamp stamp{};  ///< time of the state x0 the solution started from
  VectorX<S> x0;      ///< (q, v) at the first knot
  VectorX<S> tau0;    ///< first torque of the solution
  MatrixX<S> K0;      ///< feedback gain, nu x ndx
  bool valid() const {
    return x0.size() > 0 && tau0.size() > 0 && K0.rows() == tau0.size() && K0.cols() > 0 && x0.allFinite() &&
           tau0.allFinite() && K0.allFinite();
  }
};

enum class FeedbackStatus {
  ok,               ///< tau from the newest command
  saturated,        ///< ok, but at least one joint hit its effort limit
  stale,            ///< the command is older than max_age: tau is the held torque
  invalid_command,  ///< no (or a NaN) command: tau is the held torque
  invalid_state,    ///< NaN in the measured state: tau is the held torque
};

template <class S>
class RiccatiFeedback {
 public:
  /// effort_limit: per joint, > 0. max_age: a command older than this is not used.
  RiccatiFeedback(VectorX<S> effort_limit, Duration max_age);

  /// tau for the measured state x at time now (nq = nv joints). Writes the torque to apply
  /// into `tau` (the last good one when the status is not ok/saturated). No allocation.
  FeedbackStatus evaluate(const RiccatiCommand<S>& command, const VectorX<S>& x, Timestamp now, VectorX<S>& tau);
  /// Torque held when no usable command is there (initially zero; set it to gravity compensation).
  void setHoldTorque(const VectorX<S>& tau) { last_good_ = tau; }
  const VectorX<S>& lastGood() const { return last_good_; }

 private:
  VectorX<S> effort_limit_;
  Duration max_age_;
  VectorX<S> last_good_;
  VectorX<S> dx_;
};

extern template class RiccatiFeedback<double>;

}  // namespace poseservo::control

#include "poseservo/control/riccati_feedback.hxx"
