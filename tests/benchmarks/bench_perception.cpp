// Perception benchmarks: building a sparse view model (2,562 views, 200 + 200 points, 400 px
// renders) of the built-in textured box and of the 16k-triangle bottle-like procedural mesh, and
// the closest-view lookup.
// Run: build/release/tests/benchmarks/bench_perception --benchmark_repetitions=2
#include <benchmark/benchmark.h>
#include <Eigen/Geometry>

#include "poseservo/geometry/primitives.hpp"
#include "poseservo/perception/view_model.hpp"

namespace {

using namespace poseservo;

void build(benchmark::State& state, const TriangleMesh& mesh) {
  std::size_t points = 0;
  for (auto _ : state) {
    const ViewModel model = ViewModel::build(mesh);
    points = 0;
    for (const auto& v : model.views()) points += v.contour.size() + v.surface.size();
  }
  state.counters["triangles"] = double(mesh.triangleCount());
  state.counters["points"] = double(points);
}

void BM_ViewModelBuild_Box(benchmark::State& state) { build(state, loadObject("textured_box")); }
void BM_ViewModelBuild_Sphere16k(benchmark::State& state) { build(state, makeSphere(0.1f, 64, 128)); }
BENCHMARK(BM_ViewModelBuild_Box)->Unit(benchmark::kSecond)->Iterations(1);
BENCHMARK(BM_ViewModelBuild_Sphere16k)->Unit(benchmark::kSecond)->Iterations(1);

void BM_ClosestView(benchmark::State& state) {
  ViewModelConfig config;
  config.image_size = 100;
  config.contour_points = config.surface_points = 10;
  const ViewModel model = ViewModel::build(loadObject("textured_box"), config);
  Eigen::Vector3d d(0.3, -0.5, 0.8);
  for (auto _ : state) {
    d = Eigen::AngleAxisd(0.01, Eigen::Vector3d::UnitZ()) * d;
    benchmark::DoNotOptimize(model.closestView(d));
  }
}
BENCHMARK(BM_ClosestView);

}  // namespace

BENCHMARK_MAIN();
