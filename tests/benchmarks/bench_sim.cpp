// The simulated arm's cost per 1 ms step: the own plant (ABA, RK4) and MuJoCo's mj_step on the
// same Panda (RK4, frictionloss and limit constraints), one core, without and with the scene's
// world (collision capsules, table, scripted object moved every step: panda_servo's plant). A
// swinging torque keeps it moving. And one hand-camera frame from the project's renderer and
// from MuJoCo's.
// Run: build/release/tests/benchmarks/bench_sim --benchmark_repetitions=5
// --benchmark_report_aggregates_only=true
#include <cmath>
#include <memory>

#include <benchmark/benchmark.h>

#include "poseservo/robot/dynamics.hpp"
#include "poseservo/sim/mujoco_panda.hpp"
#include "poseservo/sim/panda_servo.hpp"
#include "poseservo/sim/servo_scene.hpp"

namespace {

using namespace poseservo;

void stepPlant(benchmark::State& state, const std::string& engine, bool with_world = false) {
  const robot::Modeld model = loadPanda();
  PlantConfig config;
  config.engine = engine;
  ServoSceneConfig scene_config;
  scene_config.perception = false;
  scene_config.object.motion = "drift";
  const ServoScene scene(model, "camera_optical_frame", pandaReadyPose(), scene_config);
  const std::unique_ptr<Plant> plant =
      makePlant(model, config, pandaReadyPose(), with_world ? plantWorld(scene) : PlantWorld{});
  robot::Datad data(model);
  Eigen::VectorXd tau = robot::computeGeneralizedGravity(model, data, pandaReadyPose());
  long k = 0;
  for (auto _ : state) {
    tau(k % 7) = 0.1 * model.effort_limit(k % 7) * std::sin(0.01 * double(k));
    if (with_world) plant->moveObject(scene.objectPose(plant->time()));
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

void BM_Plant_Step_MujocoWithWorld(benchmark::State& state) {
  if (!mujocoAvailable()) return state.SkipWithError("this build has no MuJoCo");
  stepPlant(state, "mujoco", true);
}
BENCHMARK(BM_Plant_Step_MujocoWithWorld)->Unit(benchmark::kMicrosecond);

// One hand-camera frame of panda_servo's scene (320 x 240: the box, the table, the bar in view),
// colour and depth, sensor models included, rendered by the project's ray caster or by MuJoCo
// (Mesa's llvmpipe on the CPU here). Wall time: llvmpipe renders on threads of its own.
void renderFrame(benchmark::State& state, const std::string& renderer) {
  const robot::Modeld model = loadPanda();
  ServoSceneConfig config;
  config.perception = false, config.renderer = renderer;
  ServoScene scene(model, "camera_optical_frame", pandaReadyPose(), config);
  RenderImages images;
  std::uint64_t k = 0;
  for (auto _ : state) {
    scene.render(0.001 * double(k), scene.X_BC0(), k + 1, true, 0.3, images);
    ++k;
  }
  benchmark::DoNotOptimize(images.depth.data);
}

void BM_CameraFrame_Own(benchmark::State& state) { renderFrame(state, "own"); }
BENCHMARK(BM_CameraFrame_Own)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_CameraFrame_Mujoco(benchmark::State& state) {
  try {
    renderFrame(state, "mujoco");
  } catch (const std::exception& e) {
    state.SkipWithError(e.what());
  }
}
BENCHMARK(BM_CameraFrame_Mujoco)->Unit(benchmark::kMillisecond)->UseRealTime();  // Mesa's threads too

}  // namespace

BENCHMARK_MAIN();
