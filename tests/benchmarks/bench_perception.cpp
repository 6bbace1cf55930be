// Perception benchmarks: building a sparse view model (2,562 views, 200 + 200 points, 400 px
// renders) of the built-in textured box and of the 16k-triangle bottle-like procedural mesh, and
// the closest-view lookup, and tracking one object per 640x480 RGB-D frame (the box on a wood
// table, a slow 1 deg/frame orbit, default 4 correspondence x 2 update iterations).
// Run: build/release/tests/benchmarks/bench_perception --benchmark_repetitions=2
#include <benchmark/benchmark.h>
#include <Eigen/Geometry>

#include <cmath>
#include <filesystem>
#include "poseservo/geometry/primitives.hpp"

#include "poseservo/perception/ppf_localizer.hpp"
#include "poseservo/perception/tracker.hpp"
#include "poseservo/perception/view_model.hpp"
#include "poseservo/render/renderer.hpp"
#include "support/box_scene.hpp"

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

// One object-frame of tracking with the default (2,562-view) model, cached in the temp folder.
struct TrackingFrames {
  std::shared_ptr<const ViewModel> model;
  std::vector<RgbdFrame> frames;
  std::vector<SE3d> truth;
};

const TrackingFrames& trackingFrames() {
  static const TrackingFrames data = [] {
    TrackingFrames d;
    const auto mesh = std::make_shared<const TriangleMesh>(loadObject("textured_box"));
    const auto cache = std::filesystem::temp_directory_path() / "poseservo_bench_textured_box.psvm";
    d.model = std::make_shared<const ViewModel>(ViewModel::loadOrBuild(*mesh, {}, cache.string()));
    RenderScene scene;
    const int box = scene.addInstance(scene.addMesh(mesh), SE3d::fromTranslation({0, 0, 0.11}));
    BackgroundPlane table;
    TextureConfig wood;
    wood.pattern = "wood";
    table.material.texture = makeTexture(wood);
    scene.setBackgroundPlane(table);
    scene.commit();
    const Renderer renderer;
    for (int k = 0; k < 60; ++k) {
      const SE3d X_WC = test::BoxScene::cameraPose(k * M_PI / 180.0, 0.5);
      RenderImages images;
      renderer.render(scene, PinholeCamerad(CameraIntrinsics{}), X_WC, {true, false, false, true}, images);
      d.frames.push_back({k / 30.0, images.color, images.depth});
      d.truth.push_back(X_WC.inverse() * scene.pose(box));
    }
    return d;
  }();
  return data;
}

// One object-frame of tracking with the default (2,562-view) model, cached in the temp folder.
void BM_TrackObjectFrame(benchmark::State& state) {
  const auto& [model, frames, truth] = trackingFrames();
  const PinholeCamerad camera(CameraIntrinsics{});
  Tracker tracker(camera);
  tracker.addObject("box", model);
  std::size_t k = 0;
  double region = 0, depth = 0, solve = 0, quality = 0, error = 0;
  for (auto _ : state) {
    if (k % frames.size() == 0) tracker.initialize(0, truth[0], frames[0]), k = 1;
    const TrackedPose& out = tracker.track(frames[k])[0];
    const TrackerTiming& t = tracker.timing();
    region += t.region_ms, depth += t.depth_ms, solve += t.solve_ms, quality += t.quality_ms;
    error = std::max(error, (out.X_CO.translation() - truth[k].translation()).norm());
    ++k;
  }
  const double n = double(state.iterations());
  state.counters["region_ms"] = region / n;
  state.counters["depth_ms"] = depth / n;
  state.counters["solve_ms"] = solve / n;
  state.counters["quality_hist_ms"] = quality / n;
  state.counters["max_t_err_mm"] = 1000.0 * error;
}
BENCHMARK(BM_TrackObjectFrame)->Unit(benchmark::kMillisecond)->MinTime(2.0);

// One frame of the mesh-only PPF localizer looking for the box (every 6th frame of the same orbit),
// and the PPF model build it needs once per mesh.
void BM_PpfLocalizeFrame(benchmark::State& state) {
  const auto& [model, frames, truth] = trackingFrames();
  const PinholeCamerad camera(CameraIntrinsics{});
  PpfLocalizer localizer(camera);
  localizer.addObject(1, std::make_shared<const PpfModel>(PpfModel::build(loadObject("textured_box"))),
                      model);
  std::size_t k = 0;
  double found = 0, vote = 0, verify = 0, error = 0;
  for (auto _ : state) {
    const std::size_t i = (6 * k++) % frames.size();
    const auto detections = localizer.detect(frames[i]);
    vote += localizer.timing().vote_ms, verify += localizer.timing().verify_ms;
    if (!detections.empty()) {
      found += 1;
      error = std::max(error, (detections[0].X_CO.translation() - truth[i].translation()).norm());
    }
  }
  const double n = double(state.iterations());
  state.counters["found"] = found / n;
  state.counters["vote_ms"] = vote / n;
  state.counters["verify_ms"] = verify / n;
  state.counters["max_t_err_mm"] = 1000.0 * error;
}
BENCHMARK(BM_PpfLocalizeFrame)->Unit(benchmark::kMillisecond)->MinTime(2.0);

// Time per frame versus the size of the model library: N models (the box, the can and the
// bottle, then copies of them under further ids: each votes as a model of its own) looked for in
// the orbit's frames, on 1 or 2 voting threads (the second argument).
void BM_PpfLocalizeLibrary(benchmark::State& state) {
  const auto& [box_views, frames, truth] = trackingFrames();
  static const std::vector<std::pair<std::shared_ptr<const PpfModel>, std::shared_ptr<const ViewModel>>>
      kinds = [] {
        std::vector<std::pair<std::shared_ptr<const PpfModel>, std::shared_ptr<const ViewModel>>> out;
        for (const char* name : {"textured_box", "labelled_can", "bottle"}) {
          const TriangleMesh mesh = loadObject(name);
          ViewModelConfig views;
          views.sphere_subdivisions = 2, views.image_size = 240;
          out.push_back({std::make_shared<const PpfModel>(PpfModel::build(mesh)),
                         std::make_shared<const ViewModel>(ViewModel::build(mesh, views))});
        }
        return out;
      }();
  PpfLocalizerConfig config;
  config.threads = int(state.range(1));
  PpfLocalizer localizer(PinholeCamerad(CameraIntrinsics{}), config);
  for (int id = 1; id <= int(state.range(0)); ++id)
    localizer.addObject(id, kinds[std::size_t(id - 1) % kinds.size()].first,
                        kinds[std::size_t(id - 1) % kinds.size()].second);
  std::size_t k = 0;
  double vote = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(localizer.detect(frames[(6 * k++) % frames.size()]).size());
    vote += localizer.timing().vote_ms;
  }
  state.counters["vote_ms"] = vote / double(state.iterations());
  (void)box_views, (void)truth;
}
BENCHMARK(BM_PpfLocalizeLibrary)
    ->ArgsProduct({{1, 3, 10, 21}, {1, 2}})
    ->ArgNames({"models", "threads"})
    ->Unit(benchmark::kMillisecond)
    ->Iterations(4)
    ->UseRealTime();

void BM_PpfModelBuild(benchmark::State& state) {
  const TriangleMesh mesh = loadObject("textured_box");
  for (auto _ : state) benchmark::DoNotOptimize(PpfModel::build(mesh).pairCount());
}
BENCHMARK(BM_PpfModelBuild)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
