#include <gtest/gtest.h>

#include "poseservo/core/camera.hpp"

#ifdef POSESERVO_HAVE_OPENCV
#include <opencv2/calib3d.hpp>
#endif

namespace poseservo {
namespace {

using Vector2 = Eigen::Vector2d;
using Vector3 = Eigen::Vector3d;

CameraIntrinsics ycbvIntrinsics() {
  CameraIntrinsics in;
  in.fx = 1066.778;
  in.fy = 1067.487;
  in.cx = 312.9869;
  in.cy = 241.3109;
  return in;
}

CameraIntrinsics distortedIntrinsics() {
  CameraIntrinsics in = ycbvIntrinsics();
  in.distortion = {-0.28, 0.09, 1.2e-3, -6e-4, -0.012};  // a typical wide-ish lens
  return in;
}

std::vector<Vector3> pointsAcrossTheImage(const PinholeCamerad& camera) {
  std::vector<Vector3> points;
  for (double u = 0; u < camera.width(); u += 63.7)
    for (double v = 0; v < camera.height(); v += 47.3)
      for (double depth : {0.2, 0.75, 3.0}) points.push_back(camera.unproject(Vector2(u, v), depth));
  return points;
}

TEST(Camera, ProjectsThePrincipalPointAndKnownOffsets) {
  const PinholeCamerad camera(ycbvIntrinsics());
  EXPECT_TRUE(camera.project(Vector3(0, 0, 1)).isApprox(Vector2(312.9869, 241.3109)));
  // 0.1 m right and 0.05 m down at 2 m: u = cx + fx * 0.05, v = cy + fy * 0.025.
  const Vector2 uv = camera.project(Vector3(0.1, 0.05, 2.0));
  EXPECT_NEAR(uv.x(), 312.9869 + 1066.778 * 0.05, 1e-10);
  EXPECT_NEAR(uv.y(), 241.3109 + 1067.487 * 0.025, 1e-10);
}

TEST(Camera, UnprojectInvertsProjectWithAndWithoutDistortion) {
  for (const auto& in : {ycbvIntrinsics(), distortedIntrinsics()}) {
    const PinholeCamerad camera(in);
    for (double u = 0; u < camera.width(); u += 31.9) {
      for (double v = 0; v < camera.height(); v += 29.1) {
        const Vector2 pixel(u, v);
        const Vector3 p = camera.unproject(pixel, 1.7);
        EXPECT_NEAR(p.z(), 1.7, 1e-15);
        EXPECT_LT((camera.project(p) - pixel).norm(), 1e-9) << u << "," << v;
      }
    }
  }
}

TEST(Camera, ProjectionJacobianMatchesFiniteDifferences) {
  const double h = 1e-6;
  for (const auto& in : {ycbvIntrinsics(), distortedIntrinsics()}) {
    const PinholeCamerad camera(in);
    for (const Vector3& p : pointsAcrossTheImage(camera)) {
      Eigen::Matrix<double, 2, 3> J, J_fd;
      const Vector2 uv = camera.project(p, &J);
      EXPECT_LT((uv - camera.project(p)).norm(), 1e-12);
      for (int i = 0; i < 3; ++i) {
        const Vector3 d = h * Vector3::Unit(i);
        J_fd.col(i) = (camera.project(p + d) - camera.project(p - d)) / (2 * h);
      }
      EXPECT_LT((J - J_fd).norm(), 1e-5 * (1 + J.norm())) << p.transpose();
    }
  }
}

TEST(Camera, DistortionJacobianMatchesFiniteDifferences) {
  const PinholeCamerad camera(distortedIntrinsics());
  const double h = 1e-7;
  for (double x = -0.3; x <= 0.3; x += 0.1) {
    for (double y = -0.25; y <= 0.25; y += 0.1) {
      Eigen::Matrix2d J, J_fd;
      camera.distort(Vector2(x, y), &J);
      for (int i = 0; i < 2; ++i) {
        const Vector2 d = h * Vector2::Unit(i);
        J_fd.col(i) = (camera.distort(Vector2(x, y) + d) - camera.distort(Vector2(x, y) - d)) / (2 * h);
      }
      EXPECT_TRUE(J.isApprox(J_fd, 1e-7));
    }
  }
}

#ifdef POSESERVO_HAVE_OPENCV
TEST(Camera, AgreesWithOpenCvProjectPoints) {
  const CameraIntrinsics in = distortedIntrinsics();
  const PinholeCamerad camera(in);
  const std::vector<Vector3> points = pointsAcrossTheImage(camera);
  std::vector<cv::Point3d> cv_points;
  for (const auto& p : points) cv_points.emplace_back(p.x(), p.y(), p.z());
  const cv::Matx33d K(in.fx, 0, in.cx, 0, in.fy, in.cy, 0, 0, 1);
  const std::vector<double> dist(in.distortion.begin(), in.distortion.end());
  std::vector<cv::Point2d> cv_pixels;
  cv::projectPoints(cv_points, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K, dist, cv_pixels);
  for (std::size_t i = 0; i < points.size(); ++i) {
    const Vector2 uv = camera.project(points[i]);
    EXPECT_NEAR(uv.x(), cv_pixels[i].x, 1e-9);
    EXPECT_NEAR(uv.y(), cv_pixels[i].y, 1e-9);
  }
}
#endif

TEST(Camera, TryProjectRejectsPointsBehind) {
  const PinholeCamerad camera(ycbvIntrinsics());
  Vector2 uv(-1, -1);
  EXPECT_FALSE(camera.tryProject(Vector3(0, 0, -1), uv));
  EXPECT_FALSE(camera.tryProject(Vector3(0, 0, 0), uv));
  EXPECT_TRUE(camera.tryProject(Vector3(0, 0, 0.5), uv));
}

TEST(Camera, ImageBoundsUsePixelCentres) {
  const PinholeCamerad camera(ycbvIntrinsics());
  EXPECT_TRUE(camera.isInImage(Vector2(0, 0)));
  EXPECT_TRUE(camera.isInImage(Vector2(-0.49, 479.49)));
  EXPECT_FALSE(camera.isInImage(Vector2(-0.51, 10)));
  EXPECT_FALSE(camera.isInImage(Vector2(639.5, 10)));
  EXPECT_FALSE(camera.isInImage(Vector2(5, 5), 6.0));
}

TEST(Camera, ScaledCameraKeepsPixelCentresConsistent) {
  const PinholeCamerad camera(ycbvIntrinsics());
  const PinholeCamerad half = camera.scaled(0.5);
  EXPECT_EQ(half.width(), 320);
  EXPECT_EQ(half.height(), 240);
  const Vector3 p(0.12, -0.07, 0.9);
  const Vector2 full_uv = camera.project(p);
  EXPECT_TRUE(half.project(p).isApprox(((full_uv.array() + 0.5) * 0.5 - 0.5).matrix()));
}

TEST(Camera, ChecksImageSizesWithAClearMessage) {
  const PinholeCamerad camera(ycbvIntrinsics());
  EXPECT_NO_THROW(camera.checkImageSize(640, 480, "depth image"));
  try {
    camera.checkImageSize(320, 240, "depth image");
    FAIL() << "expected a throw";
  } catch (const InvalidArgument& e) {
    EXPECT_STREQ(e.what(), "depth image is 320x240 but the camera is 640x480");
  }
}

TEST(Camera, RejectsInvalidIntrinsics) {
  CameraIntrinsics in = ycbvIntrinsics();
  in.fx = -1;
  EXPECT_THROW(PinholeCamerad{in}, InvalidArgument);
  in = ycbvIntrinsics();
  in.width = 0;
  EXPECT_THROW(PinholeCamerad{in}, InvalidArgument);
  in = ycbvIntrinsics();
  in.distortion[3] = std::nan("");
  try {
    PinholeCamerad{in};
    FAIL();
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("p2"), std::string::npos) << e.what();
  }
  Eigen::Matrix3d K = PinholeCamerad(ycbvIntrinsics()).K();
  EXPECT_TRUE(PinholeCamerad::fromK(K, 640, 480).K().isApprox(K));
  K(0, 1) = 0.5;
  EXPECT_THROW(PinholeCamerad::fromK(K, 640, 480), InvalidArgument);
}

}  // namespace
}  // namespace poseservo
