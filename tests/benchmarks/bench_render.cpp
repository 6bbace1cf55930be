// Renderer benchmarks on one core: 640 x 480 depth + instance mask and shaded colour of a
// ~16k-triangle object at 0.6 m (the YCB cracker box when ../shared/data is there, otherwise a
// procedural 16k-triangle sphere): the rasteriser against Embree ray casting (the baseline), with
// and without the table plane, and shading on one and two threads.
// Run: build/release/tests/benchmarks/bench_render --benchmark_repetitions=5
// --benchmark_report_aggregates_only=true
#include <cstdlib>
#include <filesystem>
#include <memory>

#include <benchmark/benchmark.h>
#include <opencv2/core.hpp>

#include "poseservo/geometry/primitives.hpp"
#include "poseservo/render/renderer.hpp"

namespace {

using namespace poseservo;

std::shared_ptr<TriangleMesh> benchObject() {
  const char* env = std::getenv("POSESERVO_SHARED_DATA");
  const std::filesystem::path root =
      env && *env ? std::filesystem::path(env)
                  : std::filesystem::path(POSESERVO_BENCH_SOURCE_DIR) / ".." / "shared" / "data";
  const auto ycb = root / "ycb" / "003_cracker_box" / "003_cracker_box.obj";
  if (std::filesystem::exists(ycb)) {
    MeshLoadOptions options;
    options.max_texture_size = 2048;
    auto mesh = std::make_shared<TriangleMesh>(loadMesh(ycb.string(), options));
    // Centre it (the YCB mesh stands on z = 0) so that the pose below frames it.
    const Eigen::Vector3f center = meshBounds(*mesh).center();
    mesh->vertices.colwise() -= center;
    return mesh;
  }
  auto sphere = std::make_shared<TriangleMesh>(makeSphere(0.1f, 64, 128));
  sphere->material.texture = makeTexture({});
  return sphere;
}

struct Setup {
  RenderScene scene;
  PinholeCamera<double> camera{CameraIntrinsics{}};
  SE3d X_WC;
  Setup() {
    CameraIntrinsics k;
    k.width = 640, k.height = 480, k.fx = 1066.778, k.fy = 1067.487, k.cx = 312.9869, k.cy = 241.3109;
    camera = PinholeCamera<double>(k);
    const int mesh = scene.addMesh(benchObject());
    scene.addInstance(mesh, SE3d(SO3d::fromRpy(1.9, 0.3, 0.6), Eigen::Vector3d(0.0, 0.0, 0.6)));
    scene.commit();
  }
};

Setup& setup() {
  static Setup s;
  return s;
}

void run(benchmark::State& state, const RenderRequest& request, bool cull, bool plane, int threads = 1,
         bool rasterize = true) {
  Setup& s = setup();
  if (plane)
    s.scene.setBackgroundPlane(BackgroundPlane{Eigen::Vector3d(0, 0, -1), -0.75, 0.5, {}});
  else
    s.scene.clearBackgroundPlane();
  RenderSettings settings;
  settings.cull_to_bounds = cull;
  settings.threads = threads;
  settings.rasterize = rasterize;
  const Renderer renderer(settings);
  RenderImages images;
  for (auto _ : state) {
    renderer.render(s.scene, s.camera, s.X_WC, request, images);
    benchmark::DoNotOptimize(images.depth.data);
  }
  state.counters["object_px"] = double(cv::countNonZero(images.instances));
  state.counters["triangles"] = double(s.scene.instanceMesh(0)->triangleCount());
}

void BM_DepthMask(benchmark::State& state) { run(state, {true, false, true, false}, true, false); }
void BM_DepthMask_RayCast(benchmark::State& state) {
  run(state, {true, false, true, false}, true, false, 1, false);
}
void BM_DepthMask_RayCastNoCulling(benchmark::State& state) {
  run(state, {true, false, true, false}, false, false, 1, false);
}
void BM_DepthMask_WithTablePlane(benchmark::State& state) {
  run(state, {true, false, true, false}, true, true);
}
void BM_ShadedColor(benchmark::State& state) { run(state, {true, true, true, true}, true, true); }
void BM_ShadedColor_2Threads(benchmark::State& state) { run(state, {true, true, true, true}, true, true, 2); }

BENCHMARK(BM_DepthMask)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_DepthMask_RayCast)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_DepthMask_RayCastNoCulling)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_DepthMask_WithTablePlane)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ShadedColor)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ShadedColor_2Threads)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
