// The simulated arm's cost per 1 ms step: the own plant (ABA, RK4) and MuJoCo's mj_step on the
// same Panda (RK4, frictionloss and limit constraints), one core. A swinging torque keeps it
// moving.
// Run: build/release/tests/benchmarks/bench_sim --benchmark_repetitions=5
// --benchmark_report_aggregates_only=true
#include <cmath>
#include <memory>

#include <benchmark/benchmark.h>

#include "poseservo/robot/dynamics.hpp"
#include "poseservo/sim/mujoco_panda.hpp"
#include "poseservo/sim/panda_servo.hpp"

namespace {

using namespace poseservo;

void stepPlant(benchmark::State& state, const std::string& engine) {
  const robot::Modeld model = loadPanda();
  PlantConfig config;
  config.engine = engine;
  const std::unique_ptr<Plant> plant = makePlant(model, config, pandaReadyPose());
  robot::Datad data(model);
  Eigen::VectorXd tau = robot::computeGeneralizedGravity(model, data, pandaReadyPose());
  long k = 0;
  for (auto _ : state) {
    tau(k % 7) = 0.1 * model.effort_limit(k % 7) * std::sin(0.01 * double(k));
    plant->step(tau);
    ++k;
  }
  benchmark::DoNotOptimize(plant->state());
}

void BM_Plant_Step_Own(benchmark::State& state) { stepPlant(state, "own"); }
BENCHMARK(BM_Plant_Step_Own)->Unit(benchmark::kMicrosecond);

void BM_Plant_Step_Mujoco(benchmark::State& state) {
  if (!mujocoAvailable()) return state.SkipWithError("this build has no MuJoCo");
  stepPlant(state, "mujoco");
}
BENCHMARK(BM_Plant_Step_Mujoco)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
