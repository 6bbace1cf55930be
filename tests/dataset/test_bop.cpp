// BOP files: exact write -> read round trips, golden gt_info statistics, symmetry
// transformations, depth PNG precision, and the promised errors for malformed files.
#include <filesystem>
#include <fstream>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <random>

#include "poseservo/dataset/bop.hpp"
#include "support/data_fixtures.hpp"
#include "support/expect_error.hpp"

namespace poseservo::bop {
namespace {

std::mt19937 rng(17);
double uniform(double lo, double hi) { return std::uniform_real_distribution<double>(lo, hi)(rng); }
Eigen::Matrix3d randomRotation() {
  return SO3d::exp(Eigen::Vector3d(uniform(-2, 2), uniform(-2, 2), uniform(-2, 2))).matrix();
}
void writeText(const std::filesystem::path& path, const std::string& text) { std::ofstream(path) << text; }

TEST(Bop, JsonFilesRoundTripExactly) {
  const auto dir = test::scratchDir();
  ModelsInfo models;
  models[1].diameter = 171.97213;
  models[1].min = Eigen::Vector3d(-68.3131, -60.9, -0.1871);
  models[1].size = Eigen::Vector3d(102.529, 102.377, 140.177);
  models[1].symmetries_continuous.push_back({Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(-17.049, -9.761, 0)});
  models[7].diameter = 1.0 / 3.0;
  Eigen::Matrix4d flip = Eigen::Matrix4d::Identity();
  flip.topLeftCorner<3, 3>() = SO3d::rotZ(M_PI).matrix();
  flip(0, 3) = 0.1234567890123;
  models[7].symmetries_discrete.push_back(flip);
  writeModelsInfo((dir / "models_info.json").string(), models);
  EXPECT_EQ(readModelsInfo((dir / "models_info.json").string()), models);

  SceneCamera cameras;
  SceneGt gt;
  SceneGtInfo info;
  for (int im = 0; im < 5; ++im) {
    CameraEntry cam;
    cam.K << 1066.778, 0, 312.9869, 0, 1067.487, 241.3109, 0, 0, 1;
    cam.depth_scale = 0.1;
    if (im % 2)
      cam.R_w2c = randomRotation(), cam.t_w2c = Eigen::Vector3d(uniform(-500, 500), 1, uniform(0, 900));
    cameras[im * 3] = cam;
    for (int k = 0; k < 3; ++k) {
      gt[im * 3].push_back(
          GtEntry{k + 1, randomRotation(),
                  Eigen::Vector3d(uniform(-100, 100), uniform(-100, 100), uniform(300, 1500))});
      GtInfoEntry e;
      e.bbox_obj = Eigen::Vector4i(-5, 10, 100, 200);
      e.bbox_visib = Eigen::Vector4i(0, 10, 95, 180);
      e.px_count_all = 12345, e.px_count_valid = 11111, e.px_count_visib = 10000;
      e.visib_fract = 10000.0 / 12345.0;
      info[im * 3].push_back(e);
    }
  }
  writeSceneCamera((dir / "scene_camera.json").string(), cameras);
  writeSceneGt((dir / "scene_gt.json").string(), gt);
  writeSceneGtInfo((dir / "scene_gt_info.json").string(), info);
  EXPECT_EQ(readSceneCamera((dir / "scene_camera.json").string()), cameras);
  EXPECT_EQ(readSceneGt((dir / "scene_gt.json").string()), gt);
  EXPECT_EQ(readSceneGtInfo((dir / "scene_gt_info.json").string()), info);

  std::vector<Target> targets = targetsFromGt(48, gt, info);
  ASSERT_EQ(targets.size(), 15u);
  writeTargets((dir / "test_targets_bop19.json").string(), targets);
  EXPECT_EQ(readTargets((dir / "test_targets_bop19.json").string()), targets);
}

TEST(Bop, ResultsCsvRoundTripsExactly) {
  const auto dir = test::scratchDir();
  std::vector<Result> results;
  for (int i = 0; i < 20; ++i)
    results.push_back(Result{48 + i % 3, i, 1 + i % 5, uniform(0, 1), randomRotation(),
                             Eigen::Vector3d(uniform(-100, 100), uniform(-100, 100), uniform(300, 1500)),
                             uniform(0.1, 2)});
  writeResults((dir / "results.csv").string(), results);
  EXPECT_EQ(readResults((dir / "results.csv").string()), results);
  const SE3d X_CO = results[3].X_CO();
  EXPECT_LT((X_CO.translation() * 1000.0 - results[3].t).norm(), 1e-9);
}

TEST(Bop, PoseConversionsUseMillimetres) {
  const SE3d X_CO(SO3d::fromRpy(0.1, 0.2, 0.3), Eigen::Vector3d(0.01, -0.02, 0.75));
  const GtEntry e = GtEntry::fromPose(4, X_CO);
  EXPECT_NEAR(e.t_m2c.z(), 750.0, 1e-12);
  EXPECT_TRUE(e.X_CO().isApprox(X_CO, 1e-12));
  CameraEntry cam;
  cam.R_w2c = Eigen::Matrix3d::Identity();
  cam.t_w2c = Eigen::Vector3d(0, 0, 1000);
  EXPECT_NEAR(cam.X_CW()->translation().z(), 1.0, 1e-15);
  EXPECT_FALSE(CameraEntry{}.X_CW().has_value());
}

TEST(Bop, GtInfoGoldenValues) {
  // 20 x 10 image, 5-pixel margin. Object: a 6 x 4 rectangle whose left 2 columns lie outside
  // the image; the right 2 of its 4 inside columns are hidden; one visible pixel has no depth.
  const int margin = 5;
  cv::Mat all(10 + 2 * margin, 20 + 2 * margin, CV_8U, cv::Scalar(0));
  all(cv::Rect(margin - 2, margin + 3, 6, 4)).setTo(255);  // image x in [-2, 4), y in [3, 7)
  cv::Mat visib(10, 20, CV_8U, cv::Scalar(0));
  visib(cv::Rect(0, 3, 2, 4)).setTo(255);
  cv::Mat depth(10, 20, CV_32F, cv::Scalar(1.0));
  depth.at<float>(3, 0) = 0.f;
  const GtInfoEntry e = computeGtInfo(all, margin, visib, depth);
  EXPECT_EQ(e.px_count_all, 24);
  EXPECT_EQ(e.px_count_valid, 15);  // 16 inside the image, one without depth
  EXPECT_EQ(e.px_count_visib, 8);
  EXPECT_DOUBLE_EQ(e.visib_fract, 8.0 / 24.0);
  EXPECT_EQ(e.bbox_obj, Eigen::Vector4i(-2, 3, 6, 4));
  EXPECT_EQ(e.bbox_visib, Eigen::Vector4i(0, 3, 2, 4));
  const GtInfoEntry none = computeGtInfo(cv::Mat(20, 30, CV_8U, cv::Scalar(0)), margin,
                                         cv::Mat(10, 20, CV_8U, cv::Scalar(0)), depth);
  EXPECT_EQ(none.bbox_visib, Eigen::Vector4i::Constant(-1));
  EXPECT_EQ(none.visib_fract, 0.0);
  // A fully visible object whose visible mask has one pixel more than its silhouette (another
  // render's edge): that pixel is not counted, and the fraction is 1, not 25 / 24.
  cv::Mat all_inside(10 + 2 * margin, 20 + 2 * margin, CV_8U, cv::Scalar(0));
  all_inside(cv::Rect(margin + 1, margin + 3, 6, 4)).setTo(255);
  cv::Mat visib_all(10, 20, CV_8U, cv::Scalar(0));
  visib_all(cv::Rect(1, 3, 6, 4)).setTo(255);
  visib_all.at<uchar>(2, 1) = 255;  // just above the rectangle
  const GtInfoEntry edge = computeGtInfo(all_inside, margin, visib_all, depth);
  EXPECT_EQ(edge.px_count_visib, 24);
  EXPECT_DOUBLE_EQ(edge.visib_fract, 1.0);
  EXPECT_EQ(edge.bbox_visib, Eigen::Vector4i(1, 3, 6, 4));  // the count's pixels, not the stray one
}

TEST(Bop, SymmetryTransformationsKeepTheAxisAndOffset) {
  ModelInfo can;
  can.symmetries_continuous.push_back({Eigen::Vector3d(0, 0, 2), Eigen::Vector3d(-17.0, -9.8, 0)});
  const auto syms = symmetryTransformations(can);
  ASSERT_EQ(syms.size(), 315u);  // ceil(pi / 0.01), the identity included
  const Eigen::Vector3d offset(-0.017, -0.0098, 0.05);
  for (const auto& S : syms) {
    EXPECT_LT((S * offset - offset).norm(), 1e-12);  // points on the axis stay
    EXPECT_LT((S.rotation() * Eigen::Vector3d::UnitZ() - Eigen::Vector3d::UnitZ()).norm(), 1e-12);
  }
  EXPECT_NEAR(syms[1].rotation().log().norm(), 2 * M_PI / 315, 1e-12);
  ModelInfo box;
  Eigen::Matrix4d flip = Eigen::Matrix4d::Identity();
  flip.topLeftCorner<3, 3>() = SO3d::rotX(M_PI).matrix();
  box.symmetries_discrete = {flip};
  EXPECT_EQ(symmetryTransformations(box).size(), 2u);
}

TEST(Bop, DepthPngKeepsTenthsOfMillimetres) {
  const auto dir = test::scratchDir();
  cv::Mat depth(48, 64, CV_32F);
  cv::randu(depth, 0.2, 3.0);
  depth.at<float>(0, 0) = 0.f;
  writeDepthPng((dir / "d.png").string(), depth, 0.1);
  const cv::Mat back = readDepthPng((dir / "d.png").string(), 0.1);
  EXPECT_LE(cv::norm(depth, back, cv::NORM_INF), 0.5e-4 + 1e-6);
  EXPECT_EQ(back.at<float>(0, 0), 0.f);
  depth.at<float>(1, 1) = 7.0f;  // beyond 6.5535 m
  EXPECT_THROW(writeDepthPng((dir / "e.png").string(), depth, 0.1), InvalidArgument);
  EXPECT_NE(test::inputErrorOf([&] { readDepthPng((dir / "none.png").string(), 0.1); }).find("none.png"),
            std::string::npos);
}

// A frame's images against camera.json, each other and scene_camera.json: read when they agree,
// refused naming the image when they do not.
TEST(Bop, FrameImagesMustMatchTheCameraAndEachOther) {
  const auto dir = test::scratchDir();
  std::filesystem::create_directories(dir / "rgb");
  std::filesystem::create_directories(dir / "depth");
  const ScenePaths paths{dir.string()};
  SceneCamera cameras;
  cameras[0].depth_scale = 0.1;
  cv::imwrite(paths.rgb(0), cv::Mat(3, 4, CV_8UC3, cv::Scalar(10, 20, 30)));
  writeDepthPng(paths.depth(0), cv::Mat(3, 4, CV_32F, cv::Scalar(0.5)), 0.1);
  cv::Mat color, depth;
  readFrameImages(paths, cameras, 0, {4, 3}, color, &depth);
  EXPECT_EQ(color.size(), cv::Size(4, 3));
  EXPECT_NEAR(depth.at<float>(2, 3), 0.5f, 1e-4);

  auto errorOf = [&](int im_id, cv::Size expected) {
    return test::inputErrorOf([&] { readFrameImages(paths, cameras, im_id, expected, color, &depth); });
  };
  const std::string wrong_size = errorOf(0, {640, 480});
  EXPECT_NE(wrong_size.find(paths.rgb(0)), std::string::npos) << wrong_size;
  EXPECT_NE(wrong_size.find("640x480"), std::string::npos) << wrong_size;
  EXPECT_NE(errorOf(5, {4, 3}).find("5"), std::string::npos);  // not in scene_camera.json
  writeDepthPng(paths.depth(0), cv::Mat(4, 4, CV_32F, cv::Scalar(0.5)), 0.1);
  const std::string depth_size = errorOf(0, {4, 3});
  EXPECT_NE(depth_size.find(paths.depth(0)), std::string::npos) << depth_size;
}

TEST(Bop, SceneFoldersAreListedByIdAndAStrayFolderIsNamed) {
  const auto dir = test::scratchDir();
  for (const char* name : {"000002", "000010", "000001"})
    std::filesystem::create_directories(dir / "test" / name);
  writeText(dir / "test" / "notes.txt", "a file beside the scenes is ignored");
  EXPECT_EQ(listSceneIds(dir.string(), "test"), (std::vector<int>{1, 2, 10}));
  std::filesystem::create_directories(dir / "test" / "backup");
  const std::string stray = test::inputErrorOf([&] { listSceneIds(dir.string(), "test"); });
  EXPECT_NE(stray.find((dir / "test" / "backup").string()), std::string::npos) << stray;
  EXPECT_NE(stray.find("not a scene folder"), std::string::npos) << stray;
  const std::string missing = test::inputErrorOf([&] { listSceneIds(dir.string(), "val"); });
  EXPECT_NE(missing.find((dir / "val").string()), std::string::npos) << missing;
}

TEST(Bop, MalformedFilesNameFileAndKey) {
  const auto dir = test::scratchDir();
  const auto path = (dir / "scene_camera.json").string();
  writeText(path, R"({"0": {"cam_K": [1, 0, 0, 0, 1, 0, 0, 0], "depth_scale": 0.1}})");
  std::string message = test::inputErrorOf([&] { readSceneCamera(path); });
  EXPECT_NE(message.find("scene_camera.json"), std::string::npos) << message;
  EXPECT_NE(message.find("0.cam_K"), std::string::npos) << message;
  writeText(path, R"({"0": {"cam_K": [1, 0, 0, 0, 1, 0, 0, 0, 1]}})");
  EXPECT_NE(test::inputErrorOf([&] { readSceneCamera(path); }).find("0.depth_scale"), std::string::npos);
  writeText(path, R"({"x1": {}})");
  EXPECT_NE(test::inputErrorOf([&] { readSceneCamera(path); }).find("integer id"), std::string::npos);
  writeText(path, R"({"0": {"cam_K": [1, 0, 0, 0, 1, 0, 0, 0, 1], "depth_scale": 0.1},)");
  EXPECT_NE(test::inputErrorOf([&] { readSceneCamera(path); }).find("invalid JSON"), std::string::npos);
  const auto gt = (dir / "scene_gt.json").string();
  writeText(
      gt, R"({"3": [{"obj_id": 1, "cam_R_m2c": [1, 0, 0, 0, 1, 0, 0, 0, 1], "cam_t_m2c": [0, 0, "far"]}]})");
  message = test::inputErrorOf([&] { readSceneGt(gt); });
  EXPECT_NE(message.find("3[0].cam_t_m2c[2]"), std::string::npos) << message;
  const auto info = (dir / "models_info.json").string();
  writeText(info, R"({"1": {"diameter": 10, "min_x": 0, "min_y": 0, "min_z": 0, "size_x": 1, "size_y": 1}})");
  EXPECT_NE(test::inputErrorOf([&] { readModelsInfo(info); }).find("1.size_z"), std::string::npos);
  const auto csv = (dir / "results.csv").string();
  writeText(csv,
            "scene_id,im_id,obj_id,score,R,t,time\n48,1,2,0.5,1 0 0 0 1 0 0 0 1,0 0 500,0.1\n"
            "48,1,2,0.5,1 0 0 0 1 0 0 0,0 0 500,0.1\n");
  message = test::inputErrorOf([&] { readResults(csv); });
  EXPECT_NE(message.find("results.csv:3"), std::string::npos) << message;
  EXPECT_NE(message.find("'R'"), std::string::npos) << message;
  writeText(csv, "48,1,2,0.5,1 0 0 0 1 0 0 0 1,0 0 500\n");
  EXPECT_NE(test::inputErrorOf([&] { readResults(csv); }).find("7 comma-separated"), std::string::npos);
}

TEST(Bop, ReadsTheShippedYcbModelsInfo) {
  const auto path = test::sharedData("ycb/models_info.json");
  if (!path) GTEST_SKIP() << "../shared/data/ycb is absent: skipped";
  const ModelsInfo info = readModelsInfo(path->string());
  ASSERT_EQ(info.size(), 10u);
  EXPECT_NEAR(info.at(1).diameter, 171.972, 1e-9);
  ASSERT_EQ(info.at(1).symmetries_continuous.size(), 1u);
  EXPECT_EQ(symmetryTransformations(info.at(1)).size(), 315u);
}

}  // namespace
}  // namespace poseservo::bop
