// MuJoCo's headless camera against the project's renderer on the same box and camera: depth
// within 1 mm where both see the box, and the same silhouette to a fraction of a pixel (its
// centroid and area), so both project the box's corners onto the same pixels. Skipped with the
// reason when no EGL/OpenGL context can be made on this machine.
#include <cmath>
#include <memory>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "poseservo/core/error.hpp"
#include "poseservo/eval/pose_error.hpp"
#include "poseservo/geometry/primitives.hpp"
#include "poseservo/perception/tracker.hpp"
#include "poseservo/render/renderer.hpp"
#include "poseservo/sim/mujoco_camera.hpp"
#include "support/box_scene.hpp"

namespace poseservo {
namespace {

PinholeCamerad testCamera() {
  CameraIntrinsics k;
  k.width = 320, k.height = 240, k.fx = k.fy = 300.0, k.cx = 159.5, k.cy = 119.5;
  return PinholeCamerad(k);
}

struct Silhouette {
  double area = 0;
  Eigen::Vector2d centroid = Eigen::Vector2d::Zero();
};

Silhouette silhouette(const cv::Mat& depth) {
  Silhouette s;
  for (int r = 0; r < depth.rows; ++r)
    for (int c = 0; c < depth.cols; ++c)
      if (depth.at<float>(r, c) > 0) s.area += 1, s.centroid += Eigen::Vector2d(c, r);
  if (s.area > 0) s.centroid /= s.area;
  return s;
}

class MujocoCamera : public ::testing::Test {
 protected:
  void SetUp() override {
    try {
      mujoco_ = std::make_unique<MujocoRenderer>(camera_, std::vector<const TriangleMesh*>{box_.get()});
    } catch (const Error& e) {
      GTEST_SKIP() << e.what();
    }
    scene_.addInstance(scene_.addMesh(box_), SE3d());
    scene_.commit();
  }
  // Both renderers' depth of the box at X_WO seen from X_WC.
  void renderBoth(const SE3d& X_WC, const SE3d& X_WO, cv::Mat& ours, cv::Mat& theirs, cv::Mat& color) {
    scene_.setPose(0, X_WO);
    scene_.commit();
    RenderImages images;
    Renderer().render(scene_, camera_, X_WC, RenderRequest{}, images);
    ours = images.depth;
    mujoco_->render(X_WC, {X_WO}, color, theirs);
  }

  PinholeCamerad camera_ = testCamera();
  std::shared_ptr<const TriangleMesh> box_ = std::make_shared<TriangleMesh>(makeBox({0.12f, 0.08f, 0.05f}));
  std::unique_ptr<MujocoRenderer> mujoco_;
  RenderScene scene_;
};

TEST_F(MujocoCamera, DepthAndSilhouetteEqualTheProjectRenderers) {
  const SE3d X_WO(SO3d::fromRpy(0.3, -0.2, 0.7), Eigen::Vector3d(0.01, -0.02, 0.0));
  for (int view = 0; view < 4; ++view) {
    // Around the box, 0.45-0.6 m away, looking at it from off its axes.
    const SO3d R_WC = SO3d::fromRpy(M_PI + 0.25 * view - 0.3, 0.2 - 0.1 * view, 0.5 * view);
    const SE3d X_WC(R_WC, -(R_WC * Eigen::Vector3d(0.015 * view, -0.01, 0.45 + 0.05 * view)));
    cv::Mat ours, theirs, color;
    renderBoth(X_WC, X_WO, ours, theirs, color);
    ASSERT_EQ(theirs.size(), ours.size());
    // Depth on the pixels both see, away from the outline (one pixel in: a pixel the outline
    // crosses is sampled at its centre by one renderer and covered by the other).
    cv::Mat both = (ours > 0) & (theirs > 0);
    cv::erode(both, both, cv::Mat::ones(3, 3, CV_8U));
    double worst = 0;
    int compared = 0;
    for (int r = 0; r < ours.rows; ++r)
      for (int c = 0; c < ours.cols; ++c)
        if (both.at<unsigned char>(r, c))
          worst = std::max(worst, double(std::abs(ours.at<float>(r, c) - theirs.at<float>(r, c)))),
          ++compared;
    const Silhouette a = silhouette(ours), b = silhouette(theirs);
    const int disagree = cv::countNonZero((ours > 0) != (theirs > 0));
    std::printf(
        "view %d: %d pixels compared, worst depth difference %.3f mm; silhouettes %.0f / %.0f px, "
        "centroids %.3f px apart, %d pixels seen by one only\n",
        view, compared, 1000 * worst, a.area, b.area, (a.centroid - b.centroid).norm(), disagree);
    EXPECT_GT(compared, 2000) << view;
    EXPECT_LT(worst, 1e-3) << view;  // m (measured: 1 um, the 24-bit z-buffer's step)
    EXPECT_LT((a.centroid - b.centroid).norm(), 0.1) << view;  // px
    EXPECT_NEAR(b.area / a.area, 1.0, 0.002) << view;
    EXPECT_LE(disagree, 10) << view;  // pixels seen by one only: ties on an edge through a centre
    // The colour image sees the box where the depth does.
    int lit = 0;
    for (int r = 0; r < color.rows; ++r)
      for (int c = 0; c < color.cols; ++c)
        lit += theirs.at<float>(r, c) > 0 && color.at<cv::Vec3b>(r, c)[1] > 20;
    EXPECT_GT(lit, 0.9 * b.area) << view;
  }
}

// The textured box (data/objects/textured_box.yaml): MuJoCo's colour image matches the project
// renderer's where both see the box (their lighting differs, so the images are compared by the
// correlation of their grey levels: 0.88; with the texture upside down it was 0.38).
TEST(MujocoCameraTexture, TexturesLandWhereTheProjectRendererPutsThem) {
  const auto mesh = std::make_shared<TriangleMesh>(loadObject("textured_box"));
  ASSERT_TRUE(mesh->hasTexture());
  std::unique_ptr<MujocoRenderer> mujoco;
  try {
    mujoco = std::make_unique<MujocoRenderer>(testCamera(), std::vector<const TriangleMesh*>{mesh.get()});
  } catch (const Error& e) {
    GTEST_SKIP() << e.what();
  }
  RenderScene scene;
  const SE3d X_WO(SO3d::fromRpy(0.3, -0.2, 0.7), Eigen::Vector3d::Zero());
  scene.addInstance(scene.addMesh(mesh), X_WO);
  scene.commit();
  const SO3d R_WC = SO3d::fromRpy(M_PI - 0.3, 0.2, 0.2);
  const SE3d X_WC(R_WC, -(R_WC * Eigen::Vector3d(0, 0, 0.4)));
  RenderImages ours;
  RenderRequest request;
  request.color = true;
  Renderer().render(scene, testCamera(), X_WC, request, ours);
  cv::Mat color, depth, grey_ours, grey_theirs;
  mujoco->render(X_WC, {X_WO}, color, depth);
  cv::cvtColor(ours.color, grey_ours, cv::COLOR_BGR2GRAY);
  cv::cvtColor(color, grey_theirs, cv::COLOR_BGR2GRAY);
  const cv::Mat both = (ours.depth > 0) & (depth > 0);
  cv::Scalar mean_a, sd_a, mean_b, sd_b;
  cv::meanStdDev(grey_ours, mean_a, sd_a, both);
  cv::meanStdDev(grey_theirs, mean_b, sd_b, both);
  double sum = 0;
  int n = 0;
  for (int r = 0; r < both.rows; ++r)
    for (int c = 0; c < both.cols; ++c)
      if (both.at<unsigned char>(r, c))
        sum += (grey_ours.at<unsigned char>(r, c) - mean_a[0]) *
               (grey_theirs.at<unsigned char>(r, c) - mean_b[0]),
            ++n;
  const double correlation = sum / (n * sd_a[0] * sd_b[0]);
  std::printf("grey-level correlation on %d pixels: %.3f\n", n, correlation);
  EXPECT_GT(n, 3000);
  EXPECT_GT(correlation, 0.8);
}

// ADD-S AUC to 10 cm of a track: the mean of max(0, 1 - e / 0.1 m) over the frames (the area
// under the accuracy-versus-threshold curve, as the YCB-Video protocol).
double addsAuc(const std::vector<double>& errors) {
  double sum = 0;
  for (double e : errors) sum += std::max(0.0, 1.0 - e / 0.1);
  return sum / double(errors.size());
}

// The tracker follows the textured box on its table through an orbit in MuJoCo's images as it
// does in the project renderer's (same camera path, same start from the ground truth; MuJoCo's
// lighting has no shadows and other shading). Measured: ADD-S AUC 0.9926 own, 0.9931 MuJoCo;
// worst frame 3.5 / 3.9 mm.
TEST(MujocoCameraTracking, TheTrackerFollowsTheBoxInMujocosImagesAsInTheOwn) {
  test::BoxScene s;
  std::unique_ptr<MujocoRenderer> mujoco;
  try {
    mujoco = std::make_unique<MujocoRenderer>(s.camera, std::vector<const TriangleMesh*>{s.mesh.get()},
                                              MujocoRendererConfig{}, &*s.scene.backgroundPlane());
  } catch (const Error& e) {
    GTEST_SKIP() << e.what();
  }
  const auto model = test::boxModel(*s.mesh);
  const Eigen::Matrix3Xd points = s.mesh->vertices.cast<double>();
  const eval::NearestNeighbors index(points);
  const int frames = 40;
  auto cameraPose = [](int k) {
    return test::BoxScene::cameraPose(1.5 * k * M_PI / 180.0, 0.45 + 0.004 * k);
  };
  double auc[2] = {0, 0}, worst[2] = {0, 0};
  for (int which = 0; which < 2; ++which) {  // 0: the own renderer, 1: MuJoCo's
    Tracker tracker(s.camera);
    const int id = tracker.addObject("box", model);
    std::vector<double> errors;
    for (int k = 0; k < frames; ++k) {
      const SE3d X_WC = cameraPose(k);
      SE3d X_CO_gt;
      RgbdFrame frame = s.render(X_WC, &X_CO_gt);
      if (which == 1) mujoco->render(X_WC, {s.scene.pose(s.box)}, frame.color, frame.depth);
      frame.time = k / 30.0;
      if (k == 0) {
        tracker.initialize(id, X_CO_gt, frame);
        continue;
      }
      const TrackedPose& result = tracker.track(frame)[std::size_t(id)];
      EXPECT_FALSE(result.lost) << (which ? "MuJoCo" : "own") << " frame " << k;
      errors.push_back(eval::adds(result.X_CO, X_CO_gt, points, index));
      worst[which] = std::max(worst[which], errors.back());
    }
    auc[which] = addsAuc(errors);
  }
  std::printf("ADD-S AUC (to 10 cm): own renderer %.4f (worst %.2f mm), MuJoCo %.4f (worst %.2f mm)\n",
              auc[0], 1000 * worst[0], auc[1], 1000 * worst[1]);
  EXPECT_GT(auc[1], 0.97);
  EXPECT_NEAR(auc[1], auc[0], 0.01);
  EXPECT_LT(worst[1], 0.006);  // m
}

TEST_F(MujocoCamera, RefusesACameraItCannotModel) {
  CameraIntrinsics k = testCamera().intrinsics();
  k.fy = 310.0;
  const TriangleMesh* mesh = box_.get();
  EXPECT_THROW(MujocoRenderer(PinholeCamerad(k), {mesh}), InvalidArgument);
  k = testCamera().intrinsics();
  k.cx = 150.0;
  EXPECT_THROW(MujocoRenderer(PinholeCamerad(k), {mesh}), InvalidArgument);
  cv::Mat color, depth;
  EXPECT_THROW(mujoco_->render(SE3d(), {}, color, depth), InvalidArgument);
}

}  // namespace
}  // namespace poseservo
