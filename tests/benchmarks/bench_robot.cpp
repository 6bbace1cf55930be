// Rigid-body dynamics on the Panda (7 DoF, fingers locked, armature 0.1), one core.
// Run: build/release/tests/benchmarks/bench_robot --benchmark_repetitions=5
// --benchmark_report_aggregates_only=true
#include <random>

#include <benchmark/benchmark.h>

#include "poseservo/core/data_path.hpp"
#include "poseservo/robot/configuration.hpp"
#include "poseservo/robot/derivatives.hpp"

namespace {

using namespace poseservo;
using namespace poseservo::robot;
using Eigen::VectorXd;

struct Panda {
  Modeld model;
  Datad data;
  VectorXd q, v, a, tau;
  Panda() : model(load()), data(model) {
    std::mt19937 rng(3);
    q = randomConfiguration(model, rng);
    v = VectorXd::LinSpaced(7, -0.5, 0.7);
    a = VectorXd::LinSpaced(7, 1.0, -1.2);
    tau = rnea(model, data, q, v, a);
  }
  static Modeld load() {
    BuildOptions options;
    options.locked_joints = {{"panda_finger_joint1", 0.02}, {"panda_finger_joint2", 0.02}};
    Modeld m = buildModelFromUrdf(dataPath("panda.urdf"), options);
    m.armature = VectorXd::Constant(7, 0.1);
    return m;
  }
};

void BM_Panda_Rnea(benchmark::State& state) {
  Panda p;
  for (auto _ : state) benchmark::DoNotOptimize(rnea(p.model, p.data, p.q, p.v, p.a).data());
}
BENCHMARK(BM_Panda_Rnea);

void BM_Panda_Crba(benchmark::State& state) {
  Panda p;
  for (auto _ : state) benchmark::DoNotOptimize(crba(p.model, p.data, p.q).data());
}
BENCHMARK(BM_Panda_Crba);

void BM_Panda_Aba(benchmark::State& state) {
  Panda p;
  for (auto _ : state) benchmark::DoNotOptimize(aba(p.model, p.data, p.q, p.v, p.tau).data());
}
BENCHMARK(BM_Panda_Aba);

// Baseline for ABA: the same forward dynamics through CRBA + RNEA + Cholesky solve.
void BM_Panda_ForwardDynamicsByCholesky(benchmark::State& state) {
  Panda p;
  VectorXd ddq(7);
  Eigen::LLT<Eigen::MatrixXd> llt(7);
  for (auto _ : state) {
    crba(p.model, p.data, p.q);
    llt.compute(p.data.M);
    ddq = llt.solve(p.tau - nonLinearEffects(p.model, p.data, p.q, p.v));
    benchmark::DoNotOptimize(ddq.data());
  }
}
BENCHMARK(BM_Panda_ForwardDynamicsByCholesky);

void BM_Panda_RneaDerivatives(benchmark::State& state) {
  Panda p;
  for (auto _ : state) {
    computeRNEADerivatives(p.model, p.data, p.q, p.v, p.a);
    benchmark::DoNotOptimize(p.data.dtau_dq.data());
  }
}
BENCHMARK(BM_Panda_RneaDerivatives);

void BM_Panda_GravityDerivatives(benchmark::State& state) {
  Panda p;
  for (auto _ : state) {
    computeGeneralizedGravityDerivatives(p.model, p.data, p.q);
    benchmark::DoNotOptimize(p.data.dg_dq.data());
  }
}
BENCHMARK(BM_Panda_GravityDerivatives);

// Baseline: the same matrix as RNEA derivatives at v = a = 0.
void BM_Panda_GravityDerivativesByRnea(benchmark::State& state) {
  Panda p;
  const VectorXd zero = VectorXd::Zero(7);
  for (auto _ : state) {
    computeRNEADerivatives(p.model, p.data, p.q, zero, zero);
    benchmark::DoNotOptimize(p.data.dtau_dq.data());
  }
}
BENCHMARK(BM_Panda_GravityDerivativesByRnea);

void BM_Panda_AbaDerivatives(benchmark::State& state) {
  Panda p;
  for (auto _ : state) {
    computeABADerivatives(p.model, p.data, p.q, p.v, p.tau);
    benchmark::DoNotOptimize(p.data.ddq_dq.data());
  }
}
BENCHMARK(BM_Panda_AbaDerivatives);

// Baseline for the analytic derivatives: central finite differences of ABA in q and v.
void BM_Panda_AbaDerivativesByFiniteDifferences(benchmark::State& state) {
  Panda p;
  Eigen::MatrixXd dq(7, 7), dv(7, 7);
  const double h = 1e-6;
  for (auto _ : state) {
    for (int i = 0; i < 7; ++i) {
      VectorXd x = p.q;
      x(i) += h;
      const VectorXd plus = aba(p.model, p.data, x, p.v, p.tau);
      x(i) -= 2 * h;
      dq.col(i) = (plus - aba(p.model, p.data, x, p.v, p.tau)) / (2 * h);
      VectorXd y = p.v;
      y(i) += h;
      const VectorXd vplus = aba(p.model, p.data, p.q, y, p.tau);
      y(i) -= 2 * h;
      dv.col(i) = (vplus - aba(p.model, p.data, p.q, y, p.tau)) / (2 * h);
    }
    benchmark::DoNotOptimize(dq.data());
    benchmark::DoNotOptimize(dv.data());
  }
}
BENCHMARK(BM_Panda_AbaDerivativesByFiniteDifferences);

void BM_Panda_FramePlacementAndJacobian(benchmark::State& state) {
  Panda p;
  const int camera = p.model.frameId("camera_optical_frame");
  Eigen::Matrix<double, 6, Eigen::Dynamic> J(6, 7);
  for (auto _ : state) {
    computeJointJacobians(p.model, p.data, p.q);
    frameJacobian(p.model, p.data, camera, ReferenceFrame::local, J);
    benchmark::DoNotOptimize(J.data());
    benchmark::DoNotOptimize(p.data.oMf[std::size_t(camera)]);
  }
}
BENCHMARK(BM_Panda_FramePlacementAndJacobian);

}  // namespace

BENCHMARK_MAIN();
