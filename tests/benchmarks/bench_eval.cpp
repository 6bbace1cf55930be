// BOP-19 evaluation speed: 900 images x 5 objects (the size of YCB-V's BOP-19 test targets),
// every error type, 2 threads. The dataset is written once by the synthetic sequence writer into
// $TMPDIR/poseservo_bench_eval (about two minutes) and reused; estimates are the ground truth
// moved by a seeded 0-2 cm, 0-3 degree perturbation.
// Run: build/release/tests/benchmarks/bench_eval --benchmark_repetitions=2
#include <cstdlib>
#include <filesystem>
#include <random>

#include <benchmark/benchmark.h>

#include "poseservo/dataset/bop.hpp"
#include "poseservo/eval/bop_evaluation.hpp"
#include "poseservo/sim/synthetic_sequence.hpp"

namespace {

using namespace poseservo;
namespace fs = std::filesystem;

const std::string& dataset() {
  static const std::string root = [] {
    const char* tmp = std::getenv("TMPDIR");
    const fs::path dir = fs::path(tmp && *tmp ? tmp : "/tmp") / "poseservo_bench_eval";
    if (!fs::exists(dir / "test_targets_bop19.json")) {
      SyntheticSequenceConfig c;
      c.objects = {"textured_box", "labelled_can", "bottle", "checker_block", "ball"};
      c.frames = 900;
      c.motion = "slow";
      c.motion_blur = false;
      c.threads = 2;
      writeSyntheticSequence(dir.string(), c);
    }
    return dir.string();
  }();
  return root;
}

std::vector<bop::Result> perturbedGroundTruth() {
  const auto gt = bop::readSceneGt(bop::scenePaths(dataset(), "test", 1).sceneGt());
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<bop::Result> results;
  for (const auto& [im, entries] : gt)
    for (const auto& e : entries) {
      const SE3d dX(SO3d::exp(Eigen::Vector3d(u(rng), u(rng), u(rng)) * 0.03),
                    Eigen::Vector3d(u(rng), u(rng), u(rng)) * 0.012);
      const bop::GtEntry moved = bop::GtEntry::fromPose(e.obj_id, e.X_CO() * dX);
      results.push_back({1, im, e.obj_id, 1.0, moved.R_m2c, moved.t_m2c, 0.1});
    }
  return results;
}

void BM_Bop19_900Images5Objects(benchmark::State& state) {
  const auto results = perturbedGroundTruth();
  eval::Bop19Config config;
  config.threads = 2;
  eval::Bop19Scores scores;
  for (auto _ : state) scores = eval::evaluateBop19(dataset(), results, config);
  state.counters["AR"] = scores.overall.ar;
  state.counters["targets"] = scores.overall.targets;
}
BENCHMARK(BM_Bop19_900Images5Objects)->Unit(benchmark::kSecond)->Iterations(1)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
