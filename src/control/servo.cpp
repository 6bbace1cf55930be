#include "poseservo/control/servo.hpp"

#include <algorithm>
#include <cmath>

#include <Eigen/Cholesky>

#include "poseservo/core/config.hpp"
#include "poseservo/robot/kinematics.hpp"

namespace poseservo::control {

void readConfig(ConfigMap& map, FddpConfig& c) {
  map.field("max_iterations", c.max_iterations, Range::closed(1, 100000))
      .field("stop_tolerance", c.stop_tolerance, Range::atLeast(0))
      .field("stop_on_expected_decrease", c.stop_on_expected_decrease)
      .field("gap_tolerance", c.gap_tolerance, Range::atLeast(0))
      .field("regularization_init", c.regularization_init, Range::atLeast(0))
      .field("regularization_min", c.regularization_min, Range::atLeast(0))
      .field("regularization_max", c.regularization_max, Range::atLeast(0))
      .field("regularization_factor", c.regularization_factor, Range::positive(1000000.0))
      .field("accept_step", c.accept_step)
      .field("accept_negative_step", c.accept_negative_step)
      .field("line_search_steps", c.line_search_steps, Range::closed(1, 64))
      .field("exploit_structure", c.exploit_structure);
}

void readConfig(ConfigMap& map, ServoConfig& c) {
  map.field("knots", c.knots, Range::closed(2, 10000))
      .field("dt", c.dt, Range::positive(10))
      .field("placement_weight", c.placement_weight, Range::atLeast(0))
      .field("velocity_weight", c.velocity_weight, Range::atLeast(0))
      .field("q_weight", c.q_weight, Range::atLeast(0))
      .field("v_weight", c.v_weight, Range::atLeast(0))
      .field("control_weight", c.control_weight, Range::atLeast(0))
      .field("armature", c.armature, Range::atLeast(0))
      .field("camera_frame", c.camera_frame)
      .field("threads", c.threads, Range::closed(1, 1024));
}

namespace {

// The paper's costs are unhalved squared norms; CostModel is 1/2 w r^2, so each term weighs 2.
constexpr double kUnhalved = 2.0;

std::unique_ptr<DifferentialActionModelFreeFwdDynamics<double>> knotModel(
    const std::shared_ptr<const robot::Modeld>& model, const ServoConfig& config, int camera_frame,
    const Eigen::VectorXd& x_rest, bool terminal) {
  const int nv = model->nv;
  CostSum<double> costs(2 * nv, nv);
  costs.add("camera_placement",
            std::make_unique<FramePlacementCost<double>>(
                *model, nv, camera_frame, SE3d(), Eigen::VectorXd::Constant(6, config.placement_weight)),
            kUnhalved);
  if (config.velocity_weight > 0)
    costs.add(
        "camera_velocity",
        std::make_unique<FrameVelocityCost<double>>(*model, nv, camera_frame, robot::Vector6<double>::Zero(),
                                                    Eigen::VectorXd::Constant(6, config.velocity_weight)),
        kUnhalved);
  Eigen::VectorXd state_weights(2 * nv);
  state_weights << Eigen::VectorXd::Constant(nv, config.q_weight),
      Eigen::VectorXd::Constant(nv, config.v_weight);
  costs.add("state_regularization", std::make_unique<StateCost<double>>(*model, nv, x_rest, state_weights),
            kUnhalved);
  if (!terminal)
    costs.add("control_regularization",
              std::make_unique<ControlGravityCost<double>>(
                  *model, Eigen::VectorXd::Constant(nv, config.control_weight)),
              kUnhalved);
  return std::make_unique<DifferentialActionModelFreeFwdDynamics<double>>(model, std::move(costs));
}

}  // namespace

ServoProblem::ServoProblem(const robot::Modeld& model, const ServoConfig& config,
                           const Eigen::VectorXd& x_rest)
    : config_(config), x_rest_(x_rest) {
  require(config.knots >= 1, "ServoProblem: knots must be >= 1, got ", config.knots);
  require(config.dt > 0, "ServoProblem: dt must be > 0, got ", config.dt);
  require(config.placement_weight >= 0 && config.velocity_weight >= 0,
          "ServoProblem: placement_weight and velocity_weight must be >= 0, got ", config.placement_weight,
          " and ", config.velocity_weight);
  require(x_rest.size() == model.nq + model.nv && x_rest.allFinite(), "ServoProblem: x_rest must have ",
          model.nq + model.nv, " finite entries");
  auto with_armature = std::make_shared<robot::Modeld>(model);
  with_armature->armature = Eigen::VectorXd::Constant(model.nv, config.armature);
  model_ = with_armature;
  jacobian_data_ = std::make_unique<robot::Datad>(*model_);
  camera_frame_ = model_->frameId(config.camera_frame);
  std::vector<std::unique_ptr<ActionModel<double>>> running;
  for (int t = 0; t < config.knots; ++t)
    running.push_back(std::make_unique<IntegratedActionModelEuler<double>>(
        knotModel(model_, config, camera_frame_, x_rest, false), config.dt));
  auto terminal = std::make_unique<IntegratedActionModelEuler<double>>(
      knotModel(model_, config, camera_frame_, x_rest, true), 0.0);
  problem_ = std::make_unique<ShootingProblem<double>>(x_rest, std::move(running), std::move(terminal));
  problem_->setThreads(config.threads);
  auto costsOf = [](ActionModel<double>& m) -> CostSum<double>& {
    return static_cast<IntegratedActionModelEuler<double>&>(m).differential().costs();
  };
  for (int t = 0; t <= config.knots; ++t) {
    CostSum<double>& costs = costsOf(t < config.knots ? problem_->running(t) : problem_->terminal());
    KnotCosts k;
    k.placement = &costs.get<FramePlacementCost<double>>("camera_placement");
    if (config.velocity_weight > 0) k.velocity = &costs.get<FrameVelocityCost<double>>("camera_velocity");
    k.state = &costs.get<StateCost<double>>("state_regularization");
    knot_costs_.push_back(k);
  }
  jacobian_.setZero(6, model_->nv);
  v_ref_.assign(std::size_t(config.knots + 1), Eigen::VectorXd::Zero(model_->nv));
  x_ref_ = x_rest;
  robot::Datad data(*model_);
  robot::forwardKinematics(*model_, data, x_rest.head(model_->nq));
  setCameraTarget(robot::updateFramePlacement(*model_, data, camera_frame_));
}

namespace {
/// Joint velocities that move `frame` with the twist V (its own axes): J⁺ V, damped least squares.
// v[k] = J+ V[k] for each twist (damped least squares), into `v`'s first V.size() vectors; J and
// v are workspaces of the right sizes (nothing is allocated).
void jointVelocities(const robot::Modeld& model, robot::Datad& data, int frame, const Eigen::VectorXd& q,
                     const std::vector<robot::Vector6<double>>& V,
                     Eigen::Matrix<double, 6, Eigen::Dynamic>& J, std::vector<Eigen::VectorXd>& v) {
  robot::computeJointJacobians(model, data, q);
  J.setZero();
  robot::frameJacobian(model, data, frame, robot::ReferenceFrame::local, J);
  const Eigen::Matrix<double, 6, 6> JJt =
      J.lazyProduct(J.transpose()) + 1e-4 * Eigen::Matrix<double, 6, 6>::Identity();
  const Eigen::LDLT<Eigen::Matrix<double, 6, 6>> solver(JJt);
  for (std::size_t k = 0; k < V.size(); ++k) {
    const robot::Vector6<double> y = solver.solve(V[k]);
    v[k].noalias() = J.transpose().lazyProduct(y);
  }
}
}  // namespace

void ServoProblem::setCameraReference(const CameraReference& reference, const Eigen::VectorXd* q) {
  const std::size_t knots = std::size_t(problem_->T() + 1);
  const std::size_t np = reference.X_BC.size(), nv = reference.V_C.size();
  require((np == 1 || np == knots) && (nv == 1 || nv == knots), "ServoProblem::setCameraReference: ", knots,
          " (or 1) poses and twists expected, got ", np, " and ", nv);
  for (std::size_t k = 0; k < np; ++k) reference.X_BC[k].requireFinite("ServoProblem camera target");
  for (std::size_t k = 0; k < nv; ++k)
    require(reference.V_C[k].allFinite(), "ServoProblem: camera twist reference ", k, " is not finite");
  if (q)
    require(q->size() == model_->nq && q->allFinite(), "ServoProblem::setCameraReference: q must have ",
            model_->nq, " finite entries");
  target_ = reference.X_BC.front();
  if (q) jointVelocities(*model_, *jacobian_data_, camera_frame_, *q, reference.V_C, jacobian_, v_ref_);
  for (std::size_t k = 0; k < knots; ++k) {
    const KnotCosts& c = knot_costs_[k];
    if (q) {
      x_ref_.tail(model_->nv) = v_ref_[nv == 1 ? 0 : k];
      c.state->setReference(x_ref_);
    }
    c.placement->setReference(reference.X_BC[np == 1 ? 0 : k]);
    if (c.velocity) c.velocity->setReference(reference.V_C[nv == 1 ? 0 : k]);
  }
}

namespace {
// Box-FDDP on the robot's effort limits unless the caller chose other bounds.
FddpConfig withEffortLimits(FddpConfig config, const robot::Modeld& model) {
  if (config.control_lower.empty()) {
    for (int i = 0; i < model.nv; ++i) {
      config.control_lower.push_back(-model.effort_limit(i));
      config.control_upper.push_back(model.effort_limit(i));
    }
  }
  return config;
}
}  // namespace

MpcController::MpcController(ServoProblem& servo, FddpConfig solver_config, int iterations_per_step,
                             Duration time_budget, Clock* clock)
    : servo_(servo),
      solver_(servo.problem(), withEffortLimits(std::move(solver_config), servo.model())),
      iterations_(iterations_per_step),
      time_budget_(time_budget),
      clock_(clock ? clock : &real_clock_),
      q_(Eigen::VectorXd::Zero(servo.model().nq)) {
  require(iterations_per_step >= 1, "MpcController: iterations_per_step must be >= 1");
}

MpcStatus MpcController::step(Timestamp stamp, const Eigen::VectorXd& x, const CameraReference& reference) {
  ShootingProblem<double>& problem = servo_.problem();
  if (x.size() != problem.x0().size() || !x.allFinite()) return MpcStatus::invalid_input;
  for (const SE3d& X : reference.X_BC)
    if (!X.allFinite()) return MpcStatus::invalid_input;
  for (const auto& V : reference.V_C)
    if (!V.allFinite()) return MpcStatus::invalid_input;
  problem.setX0(x);
  q_ = x.head(servo_.model().nq);
  servo_.setCameraReference(reference, &q_);
  const int T = problem.T();
  if (!warm_) {
    // Cold start: hold the state, gravity-compensating torques.
    robot::Datad data(servo_.model());
    const Eigen::VectorXd g =
        robot::computeGeneralizedGravity(servo_.model(), data, x.head(servo_.model().nq));
    xs_.assign(std::size_t(T + 1), x);
    us_.assign(std::size_t(T), g);
    unshifted_ = 0.0;
  } else {
    // Shift by the knots that have passed since the last shift: one per step at the knot rate;
    // at 500 Hz on 10 ms knots, one every fifth step (the time not yet shifted is carried). The
    // last knot is held and the first state is the measurement.
    const double dt = servo_.config().dt;
    unshifted_ += std::max(0.0, toSeconds(stamp - last_stamp_));
    const int shift = std::clamp(int(std::floor(unshifted_ / dt + 0.5)), 0, T);
    unshifted_ = shift == T ? 0.0 : unshifted_ - shift * dt;  // a long pause: start the count afresh
    for (int t = 0; t <= T; ++t) xs_[std::size_t(t)] = solver_.xs()[std::size_t(std::min(t + shift, T))];
    for (int t = 0; t < T; ++t) us_[std::size_t(t)] = solver_.us()[std::size_t(std::min(t + shift, T - 1))];
    xs_.front() = x;
  }
  last_stamp_ = stamp;
  const Timestamp started = clock_->now();
  last_iterations_ = 0;
  bool feasible = false;
  for (int i = 0; i < iterations_; ++i) {
    last_status_ = i == 0 ? solver_.solve(xs_, us_, 1, feasible)
                          : solver_.solve(solver_.xs(), solver_.us(), 1, feasible);
    if (last_status_ == SolverStatus::regularization_limit || last_status_ == SolverStatus::invalid_input) {
      warm_ = false;
      return MpcStatus::solver_failed;
    }
    ++last_iterations_;
    feasible = solver_.isFeasible();
    if (last_status_ == SolverStatus::converged) break;
    if (time_budget_ > Duration::zero() && clock_->now() - started >= time_budget_) break;
  }
  warm_ = true;
  command_.stamp = stamp;
  command_.x0 = solver_.xs().front();
  command_.tau0 = solver_.us().front();
  command_.K0 = solver_.K().front();
  return MpcStatus::ok;
}

}  // namespace poseservo::control
