#include <cmath>

#include <gtest/gtest.h>

#include "poseservo/control/kkt.hpp"
#include "poseservo/control/servo.hpp"
#include "poseservo/robot/configuration.hpp"
#include "support/control_fixtures.hpp"

namespace poseservo::control {
namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;

struct Lqr {
  int n = 4, m = 2, T = 20;
  MatrixXd A, B, Q, R, QT;
  Lqr() {
    std::mt19937 rng(11);
    std::normal_distribution<double> g(0, 1);
    A = MatrixXd::Identity(n, n) + 0.1 * MatrixXd::NullaryExpr(n, n, [&] { return g(rng); });
    B = 0.1 * MatrixXd::NullaryExpr(n, m, [&] { return g(rng); });
    const MatrixXd Lq = MatrixXd::NullaryExpr(n, n, [&] { return g(rng); });
    Q = Lq * Lq.transpose() + MatrixXd::Identity(n, n);
    R = 0.5 * MatrixXd::Identity(m, m);
    QT = 10 * Q;
  }
  std::unique_ptr<ShootingProblem<double>> problem(const VectorXd& x0) const {
    std::vector<std::unique_ptr<ActionModel<double>>> running;
    for (int t = 0; t < T; ++t)
      running.push_back(std::make_unique<ActionModelLQR<double>>(
          A, B, VectorXd::Zero(n), Q, R, MatrixXd::Zero(n, m), VectorXd::Zero(n), VectorXd::Zero(m)));
    auto terminal = std::make_unique<ActionModelLQR<double>>(
        A, B, VectorXd::Zero(n), QT, R, MatrixXd::Zero(n, m), VectorXd::Zero(n), VectorXd::Zero(m));
    return std::make_unique<ShootingProblem<double>>(x0, std::move(running), std::move(terminal));
  }
};

TEST(Fddp, LqrIsSolvedInOneStepAndMatchesTheRiccatiRecursion) {
  const Lqr lqr;
  const VectorXd x0 = VectorXd::LinSpaced(lqr.n, 1.0, -2.0);
  auto problem = lqr.problem(x0);
  SolverFDDP<double> solver(*problem);
  int steps = 0;
  solver.callback = [&](const IterationInfo<double>& info) {
    ++steps;
    EXPECT_DOUBLE_EQ(info.step, 1.0);
  };
  EXPECT_EQ(solver.solve(), SolverStatus::converged);
  EXPECT_EQ(steps, 1);  // one full Newton step, then the stopping test passes
  EXPECT_TRUE(solver.isFeasible());
  // Closed form: P_T = QT, K_t = (R + B' P B)^-1 B' P A, P = Q + A' P (A - B K).
  std::vector<MatrixXd> K(std::size_t(lqr.T));
  MatrixXd P = lqr.QT;
  for (int t = lqr.T - 1; t >= 0; --t) {
    K[std::size_t(t)] = (lqr.R + lqr.B.transpose() * P * lqr.B).ldlt().solve(lqr.B.transpose() * P * lqr.A);
    P = lqr.Q + lqr.A.transpose() * P * (lqr.A - lqr.B * K[std::size_t(t)]);
  }
  VectorXd x = x0;
  for (int t = 0; t < lqr.T; ++t) {
    const VectorXd u = -K[std::size_t(t)] * x;
    EXPECT_LT((solver.us()[std::size_t(t)] - u).norm(), 1e-8 * (1 + u.norm())) << "knot " << t;
    EXPECT_LT((solver.K()[std::size_t(t)] - K[std::size_t(t)]).norm(), 1e-8 * (1 + K[std::size_t(t)].norm()));
    EXPECT_LT((solver.xs()[std::size_t(t)] - x).norm(), 1e-8 * (1 + x.norm()));
    x = lqr.A * x + lqr.B * u;
  }
  EXPECT_NEAR(solver.cost(), 0.5 * x0.dot(P * x0), 1e-8 * (1 + solver.cost()));
}

TEST(Fddp, ExpectedDecreaseStopTakesOneStepMoreThanTheGradientStop) {
  // Crocoddyl 3's rule stops after a step whose expected decrease is below the tolerance: on
  // an LQR the Newton step, then a zero step. The gradient rule stops before that zero step.
  const Lqr lqr;
  const VectorXd x0 = VectorXd::LinSpaced(lqr.n, 1.0, -2.0);
  auto problem = lqr.problem(x0);
  SolverFDDP<double> gradient_rule(*problem);
  ASSERT_EQ(gradient_rule.solve(), SolverStatus::converged);
  const std::vector<VectorXd> us = gradient_rule.us();
  const double cost = gradient_rule.cost();
  FddpConfig config;
  config.stop_on_expected_decrease = true;
  SolverFDDP<double> decrease_rule(*problem, config);
  std::vector<double> stops;
  decrease_rule.callback = [&](const IterationInfo<double>& info) { stops.push_back(info.stop); };
  EXPECT_EQ(decrease_rule.solve(), SolverStatus::converged);
  EXPECT_EQ(gradient_rule.iterations(), 1);
  EXPECT_EQ(decrease_rule.iterations(), 2);
  ASSERT_EQ(stops.size(), 2u);
  EXPECT_GT(stops[0], 1e-3);  // the Newton step's expected decrease: the cost it removes
  EXPECT_LT(stops[1], 1e-9);
  EXPECT_DOUBLE_EQ(decrease_rule.stop(), stops[1]);
  EXPECT_NEAR(decrease_rule.cost(), cost, 1e-10 * (1 + cost));
  for (int t = 0; t < lqr.T; ++t)
    EXPECT_LT((decrease_rule.us()[std::size_t(t)] - us[std::size_t(t)]).norm(), 1e-8) << t;
}

TEST(Fddp, RejectsBadWarmStartsWithAStatus) {
  const Lqr lqr;
  auto problem = lqr.problem(VectorXd::Ones(lqr.n));
  SolverFDDP<double> solver(*problem);
  EXPECT_EQ(solver.solve({VectorXd::Ones(lqr.n)}, {}), SolverStatus::invalid_input);  // wrong length
  std::vector<VectorXd> us(std::size_t(lqr.T), VectorXd::Zero(lqr.m));
  us[3](0) = std::nan("");
  EXPECT_EQ(solver.solve({}, us), SolverStatus::invalid_input);
  EXPECT_THROW(problem->setX0(VectorXd::Constant(lqr.n, std::nan(""))), InvalidArgument);
}

TEST(Fddp, ANonFiniteValueFunctionEndsWithAStatus) {
  // A NaN drift in one knot: its gap is NaN, so is the value gradient of the knot before it
  // (Quu stays finite, the factorisation succeeds); the backward pass's finiteness test must
  // catch it at every regularisation, and solve() ends with a status instead of NaN gains.
  const Lqr lqr;
  auto problem = lqr.problem(VectorXd::Ones(lqr.n));
  static_cast<ActionModelLQR<double>&>(problem->running(7)).c(1) = std::nan("");
  SolverFDDP<double> solver(*problem);
  EXPECT_EQ(solver.solve(), SolverStatus::regularization_limit);
  EXPECT_EQ(solver.iterations(), 0);  // in the first backward pass, not after failed line searches
}

using PandaServo = test::PandaServoFixture;

TEST_F(PandaServo, ColdStartConvergesTowardTheCameraTargetWithinTorqueLimits) {
  ServoProblem servo(model, config, x_rest);
  const SE3d X_ref = target(servo);
  servo.setCameraTarget(X_ref);
  SolverFDDP<double> solver(servo.problem());
  std::vector<double> costs;
  solver.callback = [&](const IterationInfo<double>& info) { costs.push_back(info.cost); };
  robot::Datad data(servo.model());
  const VectorXd g = robot::computeGeneralizedGravity(servo.model(), data, x_rest.head(7));
  const SolverStatus status =
      solver.solve(std::vector<VectorXd>(31, x_rest), std::vector<VectorXd>(30, g), 200);
  EXPECT_EQ(status, SolverStatus::converged) << toString(status) << " after " << solver.iterations();
  EXPECT_LT(solver.iterations(), 100);
  for (std::size_t i = 1; i < costs.size(); ++i) EXPECT_LE(costs[i], costs[i - 1] + 1e-9);
  const double before = (X_ref.inverse() * cameraAt(servo, x_rest)).log().norm();
  const double after = (X_ref.inverse() * cameraAt(servo, solver.xs().back())).log().norm();
  EXPECT_LT(after, 0.5 * before) << before << " -> " << after;
  for (const auto& u : solver.us())
    EXPECT_TRUE((u.array().abs() <= servo.model().effort_limit.array()).all()) << u.transpose();
}

TEST_F(PandaServo, FeedbackGainPredictsTheChangeOfTheOptimalTorque) {
  ServoProblem servo(model, config, x_rest);
  servo.setCameraTarget(target(servo));
  SolverFDDP<double> solver(servo.problem());
  ASSERT_EQ(solver.solve({}, {}, 300), SolverStatus::converged);
  const VectorXd tau0 = solver.us()[0];
  const MatrixXd K0 = solver.K()[0];
  const auto xs = solver.xs();
  const auto us = solver.us();
  VectorXd delta = 1e-4 * test::randomVector(14);
  servo.problem().setX0(x_rest + delta);
  ASSERT_EQ(solver.solve(xs, us, 300), SolverStatus::converged);
  const VectorXd change = solver.us()[0] - tau0;
  const VectorXd predicted = -K0 * delta;
  // Gauss-Newton gains: first-order exact up to the neglected second-order dynamics terms.
  EXPECT_LT((change - predicted).norm(), 0.1 * predicted.norm()) << change.transpose() << "\n"
                                                                 << predicted.transpose();
}

TEST_F(PandaServo, MpcClosesTheLoopOnTheSimulatedArm) {
  ServoProblem servo(model, config, x_rest);
  const SE3d X_ref = target(servo);
  MpcController mpc(servo, {}, 1);
  RiccatiFeedback<double> feedback(servo.model().effort_limit, std::chrono::milliseconds(50));
  const robot::Modeld& plant = servo.model();
  robot::Datad plant_data(plant);
  VectorXd x = x_rest, tau(7);
  const double before = (X_ref.inverse() * cameraAt(servo, x)).log().norm();
  for (int ms = 0; ms < 1500; ++ms) {
    const Timestamp now = Timestamp::fromSeconds(ms * 1e-3);
    if (ms % 10 == 0) {
      ASSERT_EQ(mpc.step(now, x, X_ref), MpcStatus::ok) << toString(mpc.lastSolverStatus());
    }
    const FeedbackStatus status = feedback.evaluate(mpc.command(), x, now, tau);
    ASSERT_TRUE(status == FeedbackStatus::ok || status == FeedbackStatus::saturated);
    const VectorXd a = robot::aba(plant, plant_data, x.head(7), x.tail(7),
                                  VectorXd(tau - plant.damping.cwiseProduct(x.tail(7))));
    x.tail(7) += 1e-3 * a;
    x.head(7) += 1e-3 * x.tail(7);
  }
  const double after = (X_ref.inverse() * cameraAt(servo, x)).log().norm();
  EXPECT_LT(after, 0.3 * before) << before << " -> " << after;
  EXPECT_LT(x.tail(7).norm(), 0.2);  // settling, not oscillating
  // Bad input keeps the previous command.
  const RiccatiCommand<double> kept = mpc.command();
  VectorXd bad = x;
  bad(2) = std::nan("");
  EXPECT_EQ(mpc.step(Timestamp::fromSeconds(2.0), bad, X_ref), MpcStatus::invalid_input);
  EXPECT_TRUE(mpc.command().tau0.isApprox(kept.tau0));
}

/// The FDDP direction rolled out through the linearised dynamics with gaps.
void linearRollout(const SolverFDDP<double>& solver, ShootingProblem<double>& problem,
                   std::vector<VectorXd>& dxs, std::vector<VectorXd>& dus) {
  dxs = {solver.gaps()[0]};
  dus.clear();
  for (int t = 0; t < problem.T(); ++t) {
    ActionData<double>& d = problem.runningData(t);
    denseJacobians(d);
    dus.push_back(-solver.k()[std::size_t(t)] - solver.K()[std::size_t(t)] * dxs.back());
    dxs.push_back(d.Fx * dxs.back() + d.Fu * dus.back() + solver.gaps()[std::size_t(t + 1)]);
  }
}

TEST_F(PandaServo, UnreachableTargetStillGivesBoundedTorques) {
  ServoProblem servo(model, config, x_rest);
  MpcController mpc(servo, {}, 5);
  const SE3d far_away(SO3d::rotX(2.5), Eigen::Vector3d(3.0, -2.0, 4.0));  // metres outside the workspace
  ASSERT_EQ(mpc.step(Timestamp{}, x_rest, far_away), MpcStatus::ok);
  EXPECT_TRUE(mpc.command().valid());
  EXPECT_TRUE((mpc.command().tau0.array().abs() <= servo.model().effort_limit.array() + 1e-9).all())
      << mpc.command().tau0.transpose();
}

TEST_F(PandaServo, MpcStopsAtItsTimeBudget) {
  ServoProblem servo(model, config, x_rest);
  VirtualClock clock;
  // Each read of the clock moves it 1 ms on: a 2.5 ms budget allows three iterations of 100.
  struct TickingClock : Clock {
    VirtualClock& inner;
    explicit TickingClock(VirtualClock& c) : inner(c) {}
    Timestamp now() const override {
      inner.advance(std::chrono::milliseconds(1));
      return inner.now();
    }
    void sleepUntil(Timestamp t) override { inner.sleepUntil(t); }
  } ticking(clock);
  FddpConfig solver_config;
  solver_config.stop_tolerance = 0.0;  // never converges: only the budget stops it
  MpcController mpc(servo, solver_config, 100, std::chrono::microseconds(2500), &ticking);
  ASSERT_EQ(mpc.step(Timestamp{}, x_rest, target(servo)), MpcStatus::ok);
  EXPECT_EQ(mpc.lastIterations(), 3);
}

TEST(SparseKkt, MatchesTheFddpDirectionOnLqrFromAnInfeasibleGuess) {
  const Lqr lqr;
  auto problem = lqr.problem(VectorXd::LinSpaced(lqr.n, 1.0, -2.0));
  FddpConfig config;
  config.regularization_init = 0.0;
  SolverFDDP<double> solver(*problem, config);
  std::vector<VectorXd> xs(std::size_t(lqr.T + 1), VectorXd::Constant(lqr.n, 0.3));
  std::vector<VectorXd> us(std::size_t(lqr.T), VectorXd::Constant(lqr.m, -0.2));
  ASSERT_TRUE(solver.computeDirection(xs, us));
  std::vector<VectorXd> dxs, dus;
  linearRollout(solver, *problem, dxs, dus);
  const KktStep kkt = solveKkt(*problem, xs);
  ASSERT_TRUE(kkt.ok);
  for (int t = 0; t < lqr.T; ++t) {
    EXPECT_LT((kkt.dus[std::size_t(t)] - dus[std::size_t(t)]).norm(),
              1e-9 * (1 + dus[std::size_t(t)].norm()));
    EXPECT_LT((kkt.dxs[std::size_t(t)] - dxs[std::size_t(t)]).norm(),
              1e-9 * (1 + dxs[std::size_t(t)].norm()));
  }
}

TEST_F(PandaServo, SparseKktStepEqualsTheFddpSearchDirection) {
  config.knots = 15;
  ServoProblem servo(model, config, x_rest);
  servo.setCameraTarget(target(servo));
  FddpConfig solver_config;
  solver_config.regularization_init = 0.0;
  SolverFDDP<double> solver(servo.problem(), solver_config);
  // An infeasible iterate: perturbed states (gaps) and torques around gravity compensation.
  robot::Datad data(servo.model());
  const VectorXd g = robot::computeGeneralizedGravity(servo.model(), data, x_rest.head(7));
  std::vector<VectorXd> xs, us;
  for (int t = 0; t <= config.knots; ++t) xs.push_back(x_rest + 0.01 * test::randomVector(14));
  for (int t = 0; t < config.knots; ++t) us.push_back(g + 0.5 * test::randomVector(7));
  ASSERT_TRUE(solver.computeDirection(xs, us));
  std::vector<VectorXd> dxs, dus;
  linearRollout(solver, servo.problem(), dxs, dus);
  const KktStep kkt = solveKkt(servo.problem(), xs);
  ASSERT_TRUE(kkt.ok);
  for (int t = 0; t < config.knots; ++t) {
    EXPECT_LT((kkt.dus[std::size_t(t)] - dus[std::size_t(t)]).norm(), 1e-7 * (1 + dus[std::size_t(t)].norm()))
        << t;
    EXPECT_LT((kkt.dxs[std::size_t(t + 1)] - dxs[std::size_t(t + 1)]).norm(),
              1e-7 * (1 + dxs[std::size_t(t + 1)].norm()));
  }
}

// The structured backward pass (fixed-size maps for 7 DoF, Eigen::Dynamic otherwise) against
// the dense products Fx^T V Fx etc. on random, infeasible iterates.
void expectStructuredBackwardPassEqualsTheDenseOne(const robot::Modeld& model, const VectorXd& x_rest,
                                                   const std::string& camera_frame) {
  ServoConfig config;
  config.knots = 10;
  config.camera_frame = camera_frame;
  ServoProblem servo(model, config, x_rest);
  robot::Datad data(servo.model());
  const int nq = model.nq, nv = model.nv;
  robot::forwardKinematics(servo.model(), data, x_rest.head(nq));
  servo.setCameraTarget(robot::updateFramePlacement(servo.model(), data, servo.cameraFrame()) *
                        SE3d(SO3d::rotY(0.17), Eigen::Vector3d(0.05, 0.0, 0.03)));
  const VectorXd g = robot::computeGeneralizedGravity(servo.model(), data, x_rest.head(nq));
  std::vector<VectorXd> xs, us;
  for (int t = 0; t <= config.knots; ++t) xs.push_back(x_rest + 0.01 * test::randomVector(nq + nv));
  for (int t = 0; t < config.knots; ++t) us.push_back(g + 0.5 * test::randomVector(nv));
  FddpConfig dense_config;
  dense_config.exploit_structure = false;
  SolverFDDP<double> structured(servo.problem()), dense(servo.problem(), dense_config);
  ASSERT_TRUE(structured.computeDirection(xs, us));
  ASSERT_GT(servo.problem().runningData(0).euler_dt, 0.0);  // the structure is really there
  ASSERT_TRUE(dense.computeDirection(xs, us));
  for (int t = 0; t <= config.knots; ++t) {
    const auto i = std::size_t(t);
    const MatrixXd& V = dense.Vxx()[i];
    EXPECT_LT((structured.Vxx()[i] - V).norm(), 1e-10 * V.norm()) << t;
    EXPECT_LT((structured.Vx()[i] - dense.Vx()[i]).norm(), 1e-10 * (1 + dense.Vx()[i].norm())) << t;
    if (t == config.knots) continue;
    EXPECT_LT((structured.K()[i] - dense.K()[i]).norm(), 1e-10 * dense.K()[i].norm()) << t;
    EXPECT_LT((structured.k()[i] - dense.k()[i]).norm(), 1e-10 * (1 + dense.k()[i].norm())) << t;
  }
}

TEST_F(PandaServo, StructuredBackwardPassEqualsTheDenseOne) {
  expectStructuredBackwardPassEqualsTheDenseOne(model, x_rest, config.camera_frame);
}

TEST(Fddp, StructuredBackwardPassEqualsTheDenseOneAtOtherSizes) {
  // 6 DoF (the wrist joint locked) and 9 (the fingers free): the Eigen::Dynamic knot step.
  robot::BuildOptions six;
  six.locked_joints = {{"panda_finger_joint1", 0.02}, {"panda_finger_joint2", 0.02}, {"panda_joint7", 0.785}};
  {
    SCOPED_TRACE("6 DoF");
    VectorXd x6 = VectorXd::Zero(12);
    x6.head(6) << 0, -0.785, 0, -2.356, 0, 1.571;
    expectStructuredBackwardPassEqualsTheDenseOne(robot::buildModelFromUrdf(dataPath("panda.urdf"), six), x6,
                                                  "camera_optical_frame");
  }
  {
    SCOPED_TRACE("9 DoF");
    VectorXd x9 = VectorXd::Zero(18);
    x9.head(9) << 0, -0.785, 0, -2.356, 0, 1.571, 0.785, 0.02, 0.02;
    expectStructuredBackwardPassEqualsTheDenseOne(test::pandaModel(true), x9, "camera_optical_frame");
  }
}

TEST_F(PandaServo, ParallelKnotsGiveTheSameSolution) {
  // Each knot writes only its own data and costs are summed in knot order: bit-for-bit equal.
  struct Solution {
    std::vector<VectorXd> xs, us;
    std::vector<MatrixXd> K;
    double cost;
  };
  std::vector<Solution> solutions;
  for (int threads : {1, 2, 3}) {
    config.threads = threads;
    ServoProblem servo(model, config, x_rest);
    ASSERT_EQ(servo.problem().threads(), threads);
    servo.setCameraTarget(target(servo));
    SolverFDDP<double> solver(servo.problem());
    solver.solve({}, {}, 5);
    solutions.push_back({solver.xs(), solver.us(), solver.K(), solver.cost()});
  }
  for (std::size_t s = 1; s < solutions.size(); ++s) {
    EXPECT_EQ(solutions[s].cost, solutions[0].cost) << s + 1 << " threads";
    for (std::size_t t = 0; t < solutions[0].us.size(); ++t) {
      EXPECT_EQ(solutions[s].us[t], solutions[0].us[t]) << t;
      EXPECT_EQ(solutions[s].K[t], solutions[0].K[t]) << t;
    }
    EXPECT_EQ(solutions[s].xs.back(), solutions[0].xs.back());
  }
}

/// One link hanging from a horizontal axis: centre of mass 0.5 m below it at q = 0, so holding
/// it horizontal takes m g l = 4.9 N m. Effort cost on the running knots, upright at the end.
std::unique_ptr<ShootingProblem<double>> pendulumSwingUp(int T, double dt) {
  const std::string urdf =
      "<robot name=\"pendulum\"><link name=\"base\"/><link name=\"bob\"><inertial><origin xyz=\"0 0 -0.5\"/>"
      "<mass value=\"1\"/><inertia ixx=\"0.01\" ixy=\"0\" ixz=\"0\" iyy=\"0.01\" iyz=\"0\" izz=\"0.001\"/>"
      "</inertial></link><joint name=\"hinge\" type=\"continuous\"><parent link=\"base\"/>"
      "<child link=\"bob\"/><axis xyz=\"0 1 0\"/></joint></robot>";
  auto model =
      std::make_shared<robot::Modeld>(robot::buildModel(robot::parseUrdfString(urdf, "pendulum.urdf")));
  const VectorXd upright = (VectorXd(2) << 3.14159265358979323846, 0.0).finished();
  auto knot = [&](bool terminal) {
    CostSum<double> costs(2, 1);
    if (terminal)
      costs.add("upright",
                std::make_unique<StateCost<double>>(*model, 1, upright, VectorXd::Constant(2, 100.0)));
    else
      costs.add("effort", std::make_unique<ControlGravityCost<double>>(*model, VectorXd::Constant(1, 1e-2)));
    return std::make_unique<DifferentialActionModelFreeFwdDynamics<double>>(model, std::move(costs));
  };
  std::vector<std::unique_ptr<ActionModel<double>>> running;
  for (int t = 0; t < T; ++t)
    running.push_back(std::make_unique<IntegratedActionModelEuler<double>>(knot(false), dt));
  return std::make_unique<ShootingProblem<double>>(
      VectorXd::Zero(2), std::move(running),
      std::make_unique<IntegratedActionModelEuler<double>>(knot(true), 0.0));
}

TEST(Fddp, PendulumSwingUpConverges) {
  auto problem = pendulumSwingUp(100, 0.02);
  SolverFDDP<double> solver(*problem);
  const SolverStatus status = solver.solve({}, {}, 300);
  EXPECT_EQ(status, SolverStatus::converged) << toString(status) << " after " << solver.iterations();
  EXPECT_NEAR(solver.xs().back()(0), 3.14159265358979323846, 0.05);
  EXPECT_NEAR(solver.xs().back()(1), 0.0, 0.1);
}

TEST(BoxFddp, TorqueLimitedPendulumPumpsUpWithinItsLimits) {
  // 2 N m cannot lift the bob directly (4.9 N m needed): the solution must swing back and forth.
  auto problem = pendulumSwingUp(200, 0.02);
  FddpConfig config;
  config.control_lower = {-2.0};
  config.control_upper = {2.0};
  SolverFDDP<double> solver(*problem, config);
  const SolverStatus status = solver.solve({}, {}, 500);
  EXPECT_EQ(status, SolverStatus::converged) << toString(status) << " after " << solver.iterations();
  double peak = 0;
  for (const auto& u : solver.us()) peak = std::max(peak, std::abs(u(0)));
  EXPECT_LE(peak, 2.0 + 1e-12);
  EXPECT_GT(peak, 1.9);  // the limit is really used
  EXPECT_NEAR(std::cos(solver.xs().back()(0)), -1.0, 0.01);
  EXPECT_NEAR(solver.xs().back()(1), 0.0, 0.2);
  // The same problem without limits uses more torque than the box allows.
  SolverFDDP<double> unconstrained(*problem);
  unconstrained.solve({}, {}, 500);
  double free_peak = 0;
  for (const auto& u : unconstrained.us()) free_peak = std::max(free_peak, std::abs(u(0)));
  EXPECT_GT(free_peak, 2.0);
}

TEST(RiccatiFeedback, AppliesTheLawSaturatesAndHoldsOnBadInput) {
  RiccatiFeedback<double> feedback(VectorXd::Constant(2, 10.0), std::chrono::milliseconds(20));
  RiccatiCommand<double> c;
  c.stamp = Timestamp::fromSeconds(1.0);
  c.x0 = VectorXd::Zero(4);
  c.tau0 = VectorXd::Constant(2, 1.0);
  c.K0 = MatrixXd::Zero(2, 4);
  c.K0(0, 0) = 100;
  c.K0(1, 3) = 2;
  VectorXd tau;
  VectorXd x = VectorXd::Zero(4);
  x(0) = -0.05;
  x(3) = 0.5;
  EXPECT_EQ(feedback.evaluate(c, x, Timestamp::fromSeconds(1.005), tau), FeedbackStatus::ok);
  EXPECT_TRUE(tau.isApprox(Eigen::Vector2d(1.0 + 100 * 0.05, 1.0 - 2 * 0.5)));  // tau0 + K0 (x0 - x)
  x(0) = -1.0;
  EXPECT_EQ(feedback.evaluate(c, x, Timestamp::fromSeconds(1.005), tau), FeedbackStatus::saturated);
  EXPECT_DOUBLE_EQ(tau(0), 10.0);
  const VectorXd held = tau;
  EXPECT_EQ(feedback.evaluate(c, x, Timestamp::fromSeconds(1.5), tau), FeedbackStatus::stale);
  EXPECT_TRUE(tau.isApprox(held));
  x(1) = std::nan("");
  EXPECT_EQ(feedback.evaluate(c, x, Timestamp::fromSeconds(1.005), tau), FeedbackStatus::invalid_state);
  EXPECT_TRUE(tau.isApprox(held));
  x(1) = 0;
  c.K0(1, 1) = std::nan("");
  EXPECT_EQ(feedback.evaluate(c, x, Timestamp::fromSeconds(1.005), tau), FeedbackStatus::invalid_command);
  EXPECT_TRUE(tau.isApprox(held));
}

}  // namespace
}  // namespace poseservo::control
