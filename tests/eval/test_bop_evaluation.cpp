// The BOP-19 protocol end to end on a synthetic dataset: ground truth scores 1, a known offset
// passes exactly the thresholds above it, the matching rules (top inst_count, duplicates, score
// order), targets below the visibility threshold, and the promised input errors.
#include <cmath>

#include <unistd.h>

#include "poseservo/dataset/bop.hpp"
#include "poseservo/eval/bop_evaluation.hpp"
#include "poseservo/eval/pose_error.hpp"
#include "poseservo/geometry/primitives.hpp"
#include "poseservo/render/renderer.hpp"
#include "poseservo/sim/synthetic_sequence.hpp"
#include "support/data_fixtures.hpp"
#include "support/expect_error.hpp"

namespace poseservo::eval {
namespace {

namespace fs = std::filesystem;

// One small dataset shared by the tests of this process (4 frames, 2 objects, 160 x 120). ctest
// runs each test in its own process, in parallel: the folder is per process.
const std::string& dataset() {
  static const std::string root = [] {
    const fs::path dir =
        fs::path(::testing::TempDir()) / ("poseservo_eval_dataset_" + std::to_string(::getpid()));
    fs::remove_all(dir);
    SyntheticSequenceConfig c;
    c.objects = {"textured_box", "labelled_can"};
    c.frames = 4;
    c.camera.width = 160, c.camera.height = 120, c.camera.fx = c.camera.fy = 150, c.camera.cx = 79.5;
    c.camera.cy = 59.5;
    c.scene_id = 3;
    c.seed = 11;
    writeSyntheticSequence(dir.string(), c);
    return dir.string();
  }();
  return root;
}

std::vector<bop::Result> groundTruthResults(double time = 0.25) {
  const auto gt = bop::readSceneGt(bop::scenePaths(dataset(), "test", 3).sceneGt());
  std::vector<bop::Result> results;
  for (const auto& [im, entries] : gt)
    for (const auto& e : entries) results.push_back({3, im, e.obj_id, 1.0, e.R_m2c, e.t_m2c, time});
  return results;
}

TEST(Bop19, GroundTruthScoresOne) {
  const Bop19Scores s = evaluateBop19(dataset(), groundTruthResults());
  EXPECT_EQ(s.overall.targets, 8);
  EXPECT_DOUBLE_EQ(s.overall.ar_vsd, 1.0);
  EXPECT_DOUBLE_EQ(s.overall.ar_mssd, 1.0);
  EXPECT_DOUBLE_EQ(s.overall.ar_mspd, 1.0);
  EXPECT_DOUBLE_EQ(s.overall.ar, 1.0);
  EXPECT_NEAR(s.overall.auc_add, 1.0, 1e-9);
  EXPECT_NEAR(s.overall.auc_add_s, 1.0, 1e-9);
  ASSERT_EQ(s.per_object.size(), 2u);
  EXPECT_DOUBLE_EQ(s.per_object.at(2).ar, 1.0);
  EXPECT_EQ(s.per_scene.at(3).targets, 8);
  EXPECT_EQ(s.estimates_used, 8);
}

TEST(Bop19, KnownOffsetPassesTheThresholdsAboveIt) {
  // Move every estimate by 12 % of its object's diameter along the camera's x axis: MSSD = 0.12,
  // so exactly the thresholds 0.15 ... 0.50 (8 of 10) accept it.
  const auto info = bop::readModelsInfo((fs::path(dataset()) / "models" / "models_info.json").string());
  auto results = groundTruthResults();
  for (auto& r : results) r.t.x() += 0.12 * info.at(r.obj_id).diameter;
  Bop19Config config;
  config.vsd = false;
  const Bop19Scores s = evaluateBop19(dataset(), results, config);
  EXPECT_DOUBLE_EQ(s.overall.ar_mssd, 0.8);
  for (std::size_t t = 0; t < 10; ++t) EXPECT_EQ(s.overall.mssd.recall[t], t >= 2 ? 1.0 : 0.0) << t;
  EXPECT_DOUBLE_EQ(s.overall.ar, 0.5 * (s.overall.ar_mssd + s.overall.ar_mspd));
  // ADD of a pure translation is its length: AUC = 1 - 0.12 d / 10 cm per object.
  for (int obj : {1, 2}) {
    const double offset = 0.12 * info.at(obj).diameter / 1000.0;
    EXPECT_NEAR(s.per_object.at(obj).auc_add, 1.0 - offset / 0.1, 1e-6) << obj;
    EXPECT_LE(s.per_object.at(obj).auc_add, s.per_object.at(obj).auc_adds + 1e-12);  // ADD-S <= ADD
  }
}

TEST(Bop19, MatchingKeepsTheTopScoredEstimates) {
  Bop19Config config;
  config.vsd = false;
  config.mspd = false;
  auto results = groundTruthResults();
  // A duplicate of a correct estimate changes nothing (only the top inst_count = 1 is kept).
  auto duplicated = results;
  duplicated.push_back(results[0]);
  EXPECT_DOUBLE_EQ(evaluateBop19(dataset(), duplicated, config).overall.ar_mssd, 1.0);
  // A wrong estimate with a lower score is dropped; with a higher score it displaces the right one.
  auto wrong = results[0];
  wrong.t.z() += 500.0;  // half a metre off
  auto low = results;
  wrong.score = 0.5;
  low.push_back(wrong);
  EXPECT_DOUBLE_EQ(evaluateBop19(dataset(), low, config).overall.ar_mssd, 1.0);
  auto high = results;
  wrong.score = 2.0;
  high.push_back(wrong);
  const Bop19Scores s = evaluateBop19(dataset(), high, config);
  EXPECT_DOUBLE_EQ(s.overall.ar_mssd, 7.0 / 8.0);
  EXPECT_EQ(s.estimates_used, 8);
  // The greedy rule itself: two estimates, two ground truths; the higher score picks first.
  std::vector<EstimateErrors> ests{{0.9, {{0.1}, {0.3}}}, {0.8, {{0.2}, {0.9}}}};
  EXPECT_EQ(matchGreedy(ests, {true, true}, 0, 0.25), 1);  // est 0 takes gt 0; est 1 has nothing below 0.25
  EXPECT_EQ(matchGreedy(ests, {true, true}, 0, 0.35), 1);  // est 0 takes gt 0, est 1 would need gt 1 (0.9)
  EXPECT_EQ(matchGreedy(ests, {true, true}, 0, 1.0), 2);
  EXPECT_EQ(matchGreedy(ests, {false, true}, 0, 1.0), 1);  // a match to an invalid gt does not count
  EXPECT_EQ(matchGreedy(ests, {true, true}, 0, 0.1), 0);   // strictly below
}

TEST(Bop19, MissingEstimatesCountAsMisses) {
  auto results = groundTruthResults();
  results.resize(results.size() / 2);
  const Bop19Scores s = evaluateBop19(dataset(), results);
  EXPECT_DOUBLE_EQ(s.overall.ar, 0.5);
}

TEST(Bop19, InvisibleObjectsAreNoTargets) {
  // Ground truth below the visibility threshold gives no target; estimates there are left out.
  const fs::path dir = test::scratchDir();
  SyntheticSequenceConfig c;
  c.objects = {"labelled_can"};
  c.motion = "leave";
  c.frames = 60;
  c.fps = 10.0;  // 6 s: the can leaves and comes back
  c.camera.width = 80, c.camera.height = 60, c.camera.fx = c.camera.fy = 75, c.camera.cx = 39.5,
  c.camera.cy = 29.5;
  writeSyntheticSequence(dir.string(), c);
  const auto gt = bop::readSceneGt(bop::scenePaths(dir.string(), "test", 1).sceneGt());
  const auto info = bop::readSceneGtInfo(bop::scenePaths(dir.string(), "test", 1).sceneGtInfo());
  std::vector<bop::Result> results;
  int visible = 0;
  for (const auto& [im, entries] : gt) {
    results.push_back({1, im, 1, 1.0, entries[0].R_m2c, entries[0].t_m2c, -1.0});
    visible += info.at(im)[0].visib_fract >= 0.1;
  }
  ASSERT_GT(visible, 5);
  ASSERT_LT(visible, 55);
  Bop19Config config;
  config.vsd = false;
  const Bop19Scores s = evaluateBop19(dir.string(), results, config);
  EXPECT_EQ(s.overall.targets, visible);
  EXPECT_EQ(s.estimates_ignored, 60 - visible);
  EXPECT_DOUBLE_EQ(s.overall.ar_mssd, 1.0);
}

TEST(Bop19, BadResultsAreRejected) {
  auto results = groundTruthResults();
  auto unknown = results;
  unknown[0].obj_id = 42;
  EXPECT_NE(test::inputErrorOf([&] { evaluateBop19(dataset(), unknown); }).find("unknown object"),
            std::string::npos);
  auto skewed = results;
  skewed[1].R(0, 0) += 0.01;
  EXPECT_NE(test::inputErrorOf([&] { evaluateBop19(dataset(), skewed); }).find("not a rotation"),
            std::string::npos);
  auto times = results;
  times[1].time = 9.0;  // same image as results[0]
  ASSERT_EQ(times[1].im_id, times[0].im_id);
  EXPECT_NE(test::inputErrorOf([&] { evaluateBop19(dataset(), times); }).find("differs"), std::string::npos);
  auto image = results;
  image[0].im_id = 77;
  EXPECT_NE(test::inputErrorOf([&] { evaluateBop19(dataset(), image); }).find("unknown image"),
            std::string::npos);
  auto scene = results;
  scene[0].scene_id = 99;
  EXPECT_NE(test::inputErrorOf([&] { evaluateBop19(dataset(), scene); }).find("unknown scene"),
            std::string::npos);
  EXPECT_THROW(evaluateBop19((test::scratchDir() / "nothing").string(), results), InputError);
}

// The toolkit samples rendered pixel i at u = i + 0.5 of u = fx X / Z + cx. A 20.8 px wide square
// at 1 m (edges at u = 39.6 and 60.4) covers columns 40..59 there, 40..60 at u = i; shifted by
// 0.3 px (edges 39.9, 60.7) it covers 40..60 in both. So the toolkit's VSD is 1 column in 21
// (every tau: the depths agree), the unshifted one 0.
TEST(Bop19, VsdRendersFollowTheToolkitsPixelCentres) {
  RenderScene scene;
  const int box = scene.addInstance(
      scene.addMesh(std::make_shared<const TriangleMesh>(makeBox(Eigen::Vector3f(0.208f, 0.104f, 0.001f)))),
      SE3d());
  scene.commit();
  Eigen::Matrix3d K;
  K << 100, 0, 50, 0, 100, 30, 0, 0, 1;
  const SE3d X_CO_gt = SE3d::fromTranslation({0, 0, 1.0005}),
             X_CO_est = SE3d::fromTranslation({0.003, 0, 1.0005});
  const cv::Mat test_depth(60, 100, CV_32F, cv::Scalar(2.0f));
  const Renderer renderer;
  auto vsdWith = [&](const PinholeCamera<double>& camera) {
    cv::Mat gt, est;
    renderer.renderInstance(scene, box, camera, X_CO_gt.inverse(), gt, nullptr);
    renderer.renderInstance(scene, box, camera, X_CO_est.inverse(), est, nullptr);
    return vsd(est, gt, test_depth, K, 0.015, {0.01, 0.05});
  };
  const std::vector<double> toolkit = vsdWith(vsdRenderCamera(K, 100, 60));
  for (double e : toolkit) EXPECT_NEAR(e, 1.0 / 21.0, 1e-12);
  for (double e : vsdWith(PinholeCamera<double>::fromK(K, 100, 60))) EXPECT_NEAR(e, 0.0, 1e-12);
}

// BOP-19 (visib_gt_min = -1): of two instances of one object with inst_count 1, only the more
// visible is a target, and an estimate of the other is no hit; the threshold rule counts both.
TEST(Bop19, InstCountMostVisibleInstancesAreTheTargets) {
  const fs::path dir = test::scratchDir() / "two_instances";
  fs::copy(dataset(), dir, fs::copy_options::recursive);
  const bop::ScenePaths paths = bop::scenePaths(dir.string(), "test", 3);
  bop::SceneGt gt = bop::readSceneGt(paths.sceneGt());
  const bop::SceneGtInfo info = bop::readSceneGtInfo(paths.sceneGtInfo());
  std::vector<bop::Target> targets;
  std::vector<bop::Result> of_more_visible, of_less_visible;
  int both_visible = 0;
  for (auto& [im, entries] : gt) {
    ASSERT_EQ(entries.size(), 2u);
    entries[1].obj_id = 1;  // the can becomes a second instance of object 1
    targets.push_back({3, im, 1, 1});
    const std::size_t more = info.at(im)[1].visib_fract > info.at(im)[0].visib_fract ? 1 : 0;
    const bop::GtEntry &a = entries[more], &b = entries[1 - more];
    of_more_visible.push_back({3, im, 1, 1.0, a.R_m2c, a.t_m2c, -1.0});
    of_less_visible.push_back({3, im, 1, 1.0, b.R_m2c, b.t_m2c, -1.0});
    both_visible += info.at(im)[0].visib_fract >= 0.1 && info.at(im)[1].visib_fract >= 0.1;
  }
  ASSERT_EQ(both_visible, 4);
  bop::writeSceneGt(paths.sceneGt(), gt);
  bop::writeTargets((dir / "test_targets_bop19.json").string(), targets);
  Bop19Config config;
  config.vsd = false, config.add = false;
  const Bop19Scores hit = evaluateBop19(dir.string(), of_more_visible, config);
  EXPECT_EQ(hit.overall.targets, 4);
  EXPECT_DOUBLE_EQ(hit.overall.ar_mssd, 1.0);
  const Bop19Scores miss = evaluateBop19(dir.string(), of_less_visible, config);
  EXPECT_EQ(miss.overall.targets, 4);
  EXPECT_DOUBLE_EQ(miss.overall.ar_mssd, 0.0);
  config.visib_gt_min = 0.1;  // the threshold rule: both instances are targets
  const Bop19Scores threshold = evaluateBop19(dir.string(), of_less_visible, config);
  EXPECT_EQ(threshold.overall.targets, 8);
  EXPECT_DOUBLE_EQ(threshold.overall.ar_mssd, 0.5);
}

}  // namespace
}  // namespace poseservo::eval
