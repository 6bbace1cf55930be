// The servoing OCP on the Panda (7 DoF, dt = 10 ms), one core.
// Run: build/release/tests/benchmarks/bench_control --benchmark_repetitions=5
// --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>

#include "poseservo/control/servo.hpp"
#include "poseservo/core/data_path.hpp"
#include "poseservo/runtime/servo_target.hpp"

namespace {

using namespace poseservo;
using namespace poseservo::control;
using Eigen::VectorXd;

robot::Modeld panda() {
  robot::BuildOptions options;
  options.locked_joints = {{"panda_finger_joint1", 0.02}, {"panda_finger_joint2", 0.02}};
  return robot::buildModelFromUrdf(dataPath("panda.urdf"), options);
}

VectorXd restState() {
  VectorXd x = VectorXd::Zero(14);
  x.head(7) << 0, -0.785, 0, -2.356, 0, 1.571, 0.785;
  return x;
}

SE3d shiftedCameraTarget(const ServoProblem& servo, const VectorXd& x) {
  robot::Datad data(servo.model());
  robot::forwardKinematics(servo.model(), data, x.head(7));
  return robot::updateFramePlacement(servo.model(), data, servo.cameraFrame()) *
         SE3d(SO3d::rotY(0.17), Eigen::Vector3d(0.05, 0.0, 0.03));
}

/// The servo OCP with `knots` knots, starting at rest, aimed at the shifted camera target.
std::unique_ptr<ServoProblem> servoProblem(int knots, int threads = 1) {
  ServoConfig config;
  config.knots = knots;
  config.threads = threads;
  auto servo = std::make_unique<ServoProblem>(panda(), config, restState());
  servo->setCameraTarget(shiftedCameraTarget(*servo, restState()));
  return servo;
}

// One MPC-style FDDP iteration from the converged solution, with a slightly moved x0 each time.
void BM_Fddp_OneIteration(benchmark::State& state) {
  const auto servo = servoProblem(int(state.range(0)), int(state.range(1)));
  const VectorXd x_rest = restState();
  SolverFDDP<double> solver(servo->problem());
  solver.solve({}, {}, 100);
  const auto xs = solver.xs();
  const auto us = solver.us();
  int i = 0;
  for (auto _ : state) {
    VectorXd x0 = x_rest;
    x0(0) += 1e-4 * double(i++ % 7);
    servo->problem().setX0(x0);
    solver.solve(xs, us, 1);
    benchmark::DoNotOptimize(solver.us().front().data());
  }
}
// Arguments: knots, threads.
BENCHMARK(BM_Fddp_OneIteration)->Args({30, 1})->Args({60, 1})->Unit(benchmark::kMicrosecond);
// The same with the knots evaluated on two threads (calc and calcDiff; the rollout and the
// backward pass stay sequential). Wall-clock time: the helper thread's CPU time is not counted.
BENCHMARK(BM_Fddp_OneIteration)->Args({30, 2})->Args({60, 2})->Unit(benchmark::kMicrosecond)->UseRealTime();

// Cold start to convergence (the first MPC step); reports the iteration count.
void BM_Fddp_ColdSolve(benchmark::State& state) {
  const auto servo = servoProblem(int(state.range(0)));
  SolverFDDP<double> solver(servo->problem());
  for (auto _ : state) {
    solver.solve({}, {}, 200);
    benchmark::DoNotOptimize(solver.us().front().data());
  }
  state.counters["iterations"] = solver.iterations();
}
BENCHMARK(BM_Fddp_ColdSolve)->Arg(30)->Arg(60)->Unit(benchmark::kMillisecond);

// One MPC step as the controller runs it: shift warm start, box-FDDP on the effort limits,
// one iteration, export of (x0, tau0, K0).
void BM_Mpc_Step(benchmark::State& state) {
  const auto servo = servoProblem(int(state.range(0)));
  const VectorXd x_rest = restState();
  const SE3d target = servo->cameraTarget();
  MpcController mpc(*servo, {}, 1);
  int i = 0;
  for (auto _ : state) {
    VectorXd x = x_rest;
    x(0) += 1e-4 * double(i++ % 7);
    benchmark::DoNotOptimize(mpc.step(Timestamp::fromSeconds(0.01 * i), x, target));
  }
}
BENCHMARK(BM_Mpc_Step)->Arg(30)->Unit(benchmark::kMicrosecond);

// The same step on a moving target: per-knot poses and twists from ServoTarget (the object
// predicted at each knot), the joint-velocity references J⁺V, the integral's update.
void BM_Mpc_Step_MovingTarget(benchmark::State& state) {
  const auto servo = servoProblem(int(state.range(0)));
  const VectorXd x_rest = restState();
  const SE3d X_BC = servo->cameraTarget();
  const SE3d X_OC(SO3d::rotX(3.14159), Eigen::Vector3d(0, 0, 0.5));
  const SE3d X_BO0 = X_BC * X_OC.inverse();
  ServoTarget target({}, X_OC);
  for (int i = 0; i < 20; ++i)
    target.observe(i / 30.0, SE3d::fromTranslation(Eigen::Vector3d(0.03, 0.01, 0) * (i / 30.0)) * X_BO0);
  MpcController mpc(*servo, {}, 1);
  int i = 0;
  for (auto _ : state) {
    VectorXd x = x_rest;
    x(0) += 1e-4 * double(i++ % 7);
    const double now = 0.7 + 1e-3 * double(i % 10);
    benchmark::DoNotOptimize(
        mpc.step(Timestamp::fromSeconds(now), x, target.reference(now, servo->problem().T(), 0.01, X_BC)));
  }
}
BENCHMARK(BM_Mpc_Step_MovingTarget)->Arg(30)->Unit(benchmark::kMicrosecond);

void BM_RiccatiFeedback_Evaluate(benchmark::State& state) {
  RiccatiFeedback<double> feedback(VectorXd::Constant(7, 87.0), std::chrono::milliseconds(50));
  RiccatiCommand<double> command;
  command.x0 = restState();
  command.tau0 = VectorXd::Constant(7, 1.0);
  command.K0 = Eigen::MatrixXd::Constant(7, 14, 0.5);
  VectorXd x = restState(), tau(7);
  x(3) += 0.01;
  for (auto _ : state) {
    benchmark::DoNotOptimize(feedback.evaluate(command, x, Timestamp::fromSeconds(0.001), tau));
    benchmark::DoNotOptimize(tau.data());
  }
}
BENCHMARK(BM_RiccatiFeedback_Evaluate);

}  // namespace

BENCHMARK_MAIN();
