// ROS 2 messages without DDS: topic names, stamps, image layouts and encodings (values by hand),
// camera infos, poses, and the pairing of colour and depth by stamp. Every malformed input gives a
// problem that names the field and its value.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <vector>

#include "poseservo/core/error.hpp"
#include "poseservo/ros2/messages.hpp"
#include "poseservo/ros2/stamp_pairer.hpp"

namespace poseservo::ros2 {
namespace {

bool contains(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

TEST(Ros2Names, TopicsGetTheRtPrefixAndBadNamesAreRefusedWithTheName) {
  EXPECT_EQ(ddsTopicName("/camera/color/image_raw", "t"), "rt/camera/color/image_raw");
  EXPECT_EQ(ddsTopicName("tf", "t"), "rt/tf");
  for (const char* bad : {"", "/", "a//b", "a/", "2d/points", "a/3b", "caméra", "a b"}) {
    try {
      ddsTopicName(bad, "DdsCameraConfig.color_topic");
      ADD_FAILURE() << "accepted '" << bad << "'";
    } catch (const InvalidArgument& e) {
      EXPECT_TRUE(contains(e.what(), "DdsCameraConfig.color_topic")) << e.what();
      EXPECT_TRUE(contains(e.what(), "'" + std::string(bad) + "'")) << e.what();
    }
  }
}

TEST(Ros2Stamps, RoundToTheNanosecondAndRefuseTimesRosCannotHold) {
  const Stamp s = toStamp(12.5);
  EXPECT_EQ(s.sec, 12);
  EXPECT_EQ(s.nanosec, 500000000u);
  const Stamp carry = toStamp(3.9999999999);  // rounds up into the next second
  EXPECT_EQ(carry.sec, 4);
  EXPECT_EQ(carry.nanosec, 0u);
  for (int k = 0; k < 200; ++k) EXPECT_EQ(toSeconds(toStamp(k / 32.0)), k / 32.0) << k;  // exact both ways
  for (int k = 0; k < 200; ++k) EXPECT_NEAR(toSeconds(toStamp(k / 30.0)), k / 30.0, 0.6e-9) << k;
  EXPECT_THROW(toStamp(-0.1), InvalidArgument);
  EXPECT_THROW(toStamp(std::nan("")), InvalidArgument);
  EXPECT_THROW(toStamp(3e9), InvalidArgument);
}

// A 2x2 image message over `bytes`, rows `step` bytes apart.
ImageView image(const std::vector<std::uint8_t>& bytes, const char* encoding, std::uint32_t step,
                std::uint8_t big_endian = 0) {
  ImageView v;
  v.width = 2, v.height = 2, v.encoding = encoding, v.step = step, v.is_bigendian = big_endian;
  v.data = bytes;
  return v;
}

TEST(Ros2Images, ColourEncodingsBecomeBgrAndRowPaddingIsSkipped) {
  // rgb8 with 2 padding bytes per row: pixels (R, G, B) = (1,2,3) (4,5,6) / (7,8,9) (10,11,12).
  const std::vector<std::uint8_t> rgb = {1, 2, 3, 4, 5, 6, 0, 0, 7, 8, 9, 10, 11, 12, 0, 0};
  cv::Mat bgr;
  ASSERT_EQ(decodeColor(image(rgb, "rgb8", 8), bgr), "");
  ASSERT_EQ(bgr.type(), CV_8UC3);
  EXPECT_EQ(bgr.at<cv::Vec3b>(0, 0), cv::Vec3b(3, 2, 1));
  EXPECT_EQ(bgr.at<cv::Vec3b>(1, 1), cv::Vec3b(12, 11, 10));
  ASSERT_EQ(decodeColor(image(rgb, "bgr8", 8), bgr), "");
  EXPECT_EQ(bgr.at<cv::Vec3b>(1, 0), cv::Vec3b(7, 8, 9));
  const std::vector<std::uint8_t> bgra = {1, 2, 3, 255, 4, 5, 6, 255, 7, 8, 9, 255, 10, 11, 12, 255};
  ASSERT_EQ(decodeColor(image(bgra, "bgra8", 8), bgr), "");
  EXPECT_EQ(bgr.at<cv::Vec3b>(1, 1), cv::Vec3b(10, 11, 12));
  const std::vector<std::uint8_t> mono = {9, 8, 7, 6};
  ASSERT_EQ(decodeColor(image(mono, "mono8", 2), bgr), "");
  EXPECT_EQ(bgr.at<cv::Vec3b>(1, 0), cv::Vec3b(7, 7, 7));
}

TEST(Ros2Images, DepthInMillimetresAndMetresInEitherByteOrder) {
  // 16UC1 little endian: 1234 mm, 0 (none), 65535 mm, 1 mm.
  const std::vector<std::uint8_t> mm = {0xD2, 0x04, 0, 0, 0xFF, 0xFF, 0x01, 0x00};
  cv::Mat depth;
  ASSERT_EQ(decodeDepth(image(mm, "16UC1", 4), depth), "");
  ASSERT_EQ(depth.type(), CV_32FC1);
  EXPECT_FLOAT_EQ(depth.at<float>(0, 0), 1.234f);
  EXPECT_EQ(depth.at<float>(0, 1), 0.0f);
  EXPECT_FLOAT_EQ(depth.at<float>(1, 0), 65.535f);
  EXPECT_FLOAT_EQ(depth.at<float>(1, 1), 0.001f);
  const std::vector<std::uint8_t> mm_big = {0x04, 0xD2, 0, 0, 0xFF, 0xFF, 0x00, 0x01};
  ASSERT_EQ(decodeDepth(image(mm_big, "16UC1", 4, 1), depth), "");
  EXPECT_FLOAT_EQ(depth.at<float>(0, 0), 1.234f);
  EXPECT_FLOAT_EQ(depth.at<float>(1, 1), 0.001f);
  // 32FC1: bit for bit, NaN kept; big endian swapped.
  const float metres[4] = {0.75f, std::numeric_limits<float>::quiet_NaN(), 0.0f, 2.5f};
  std::vector<std::uint8_t> f(16), f_big(16);
  std::memcpy(f.data(), metres, 16);
  for (int i = 0; i < 4; ++i)
    for (int b = 0; b < 4; ++b) f_big[std::size_t(4 * i + b)] = f[std::size_t(4 * i + 3 - b)];
  ASSERT_EQ(decodeDepth(image(f, "32FC1", 8), depth), "");
  EXPECT_EQ(std::memcmp(depth.ptr<float>(0), metres, 8), 0);
  EXPECT_EQ(std::memcmp(depth.ptr<float>(1), metres + 2, 8), 0);
  ASSERT_EQ(decodeDepth(image(f_big, "32FC1", 8, 1), depth), "");
  EXPECT_EQ(depth.at<float>(0, 0), 0.75f);
  EXPECT_TRUE(std::isnan(depth.at<float>(0, 1)));
  EXPECT_EQ(depth.at<float>(1, 1), 2.5f);
}

TEST(Ros2Images, MalformedImagesAreProblemsNamingTheFieldAndValue) {
  const std::vector<std::uint8_t> twelve(12, 0);
  cv::Mat out;
  EXPECT_TRUE(
      contains(decodeColor(image(twelve, "rgb8", 5), out), "step 5 is less than width 2 x 3 bytes = 6"));
  EXPECT_TRUE(
      contains(decodeColor(image(twelve, "rgb8", 8), out), "data holds 12 bytes, step 8 x height 2 = 16"));
  EXPECT_TRUE(contains(decodeColor(image(twelve, "yuv422", 6), out), "encoding 'yuv422'"));
  EXPECT_TRUE(contains(decodeColor(image(twelve, "32FC1", 6), out), "'32FC1' is not a colour encoding"));
  EXPECT_TRUE(contains(decodeDepth(image(twelve, "rgb8", 6), out), "'rgb8' is not a depth"));
  EXPECT_TRUE(contains(decodeDepth(image(twelve, "16UC1", 6, 7), out), "is_bigendian 7"));
  ImageView empty = image(twelve, "rgb8", 6);
  empty.width = 0;
  EXPECT_TRUE(contains(decodeColor(empty, out), "size 0x2 is empty"));
  ImageView huge = image(twelve, "rgb8", 6);
  huge.width = 100000, huge.height = 100000, huge.step = 300000;  // checked before allocating
  EXPECT_TRUE(contains(decodeColor(huge, out), "larger than 16384"));
}

TEST(Ros2Images, OpenCvImagesRoundTripThroughTheirMessageLayout) {
  cv::Mat color(3, 4, CV_8UC3), depth(3, 4, CV_32FC1);
  cv::randu(color, 0, 255);
  cv::randu(depth, 0.2, 3.0);
  depth.at<float>(1, 2) = 0.0f;
  const Stamp stamp{7, 25};
  const ImageView cv_view = viewOf(color, stamp);
  EXPECT_EQ(cv_view.encoding, "bgr8");
  EXPECT_EQ(cv_view.step, 12u);
  cv::Mat color_back, depth_back;
  ASSERT_EQ(decodeColor(cv_view, color_back), "");
  EXPECT_EQ(cv::norm(color, color_back, cv::NORM_INF), 0.0);
  ASSERT_EQ(decodeDepth(viewOf(depth, stamp), depth_back), "");
  EXPECT_EQ(std::memcmp(depth.data, depth_back.data, 48), 0);  // bit for bit
  // Millimetres: rounded to 1 mm; no measurement, NaN and beyond 65.535 m become 0.
  cv::Mat m(1, 4, CV_32FC1);
  m.at<float>(0, 0) = 1.2344f, m.at<float>(0, 1) = std::nanf(""), m.at<float>(0, 2) = 70.0f,
                 m.at<float>(0, 3) = 0.0016f;
  const cv::Mat mm = depthToMillimetres(m);
  EXPECT_EQ(mm.at<std::uint16_t>(0, 0), 1234);
  EXPECT_EQ(mm.at<std::uint16_t>(0, 1), 0);
  EXPECT_EQ(mm.at<std::uint16_t>(0, 2), 0);
  EXPECT_EQ(mm.at<std::uint16_t>(0, 3), 2);
  ASSERT_EQ(decodeDepth(viewOf(mm, stamp), depth_back), "");
  EXPECT_FLOAT_EQ(depth_back.at<float>(0, 0), 1.234f);
  EXPECT_THROW(viewOf(cv::Mat(2, 2, CV_64FC1), stamp), InvalidArgument);
}

CameraInfoView infoOf(const CameraInfoData& data, const std::vector<double>& d, const char* model) {
  CameraInfoView v;
  v.width = 640, v.height = 480, v.k = data.k, v.r = data.r, v.p = data.p, v.distortion_model = model;
  v.d = d;
  return v;
}

TEST(Ros2CameraInfo, IntrinsicsAndDistortionOfEachModelAndProblemsNamed) {
  CameraIntrinsics c;
  c.fx = 615.5, c.fy = 612.25, c.cx = 321.0, c.cy = 238.5, c.distortion = {0.1, -0.2, 0.001, 0.002, 0.05};
  const CameraInfoData data = cameraInfoOf(c);
  EXPECT_EQ(data.k[0], 615.5);
  EXPECT_EQ(data.p[6], 238.5);
  const std::vector<double> d5(c.distortion.begin(), c.distortion.end());
  CameraModelFromInfo m;
  ASSERT_EQ(cameraModelFromInfo(infoOf(data, d5, "plumb_bob"), false, m), "");
  EXPECT_EQ(m.intrinsics.fx, 615.5);
  EXPECT_EQ(m.intrinsics.fy, 612.25);
  EXPECT_EQ(m.intrinsics.cx, 321.0);
  EXPECT_EQ(m.intrinsics.cy, 238.5);
  EXPECT_EQ(m.intrinsics.distortion, c.distortion);
  EXPECT_FALSE(m.needs_undistortion);
  // rational_polynomial: k4..k6 zero is the 5-coefficient model; otherwise undistortion.
  std::vector<double> d8 = {0.1, -0.2, 0.001, 0.002, 0.05, 0, 0, 0};
  ASSERT_EQ(cameraModelFromInfo(infoOf(data, d8, "rational_polynomial"), false, m), "");
  EXPECT_EQ(m.intrinsics.distortion, c.distortion);
  EXPECT_FALSE(m.needs_undistortion);
  d8[6] = 0.3;
  ASSERT_EQ(cameraModelFromInfo(infoOf(data, d8, "rational_polynomial"), false, m), "");
  EXPECT_TRUE(m.needs_undistortion);
  EXPECT_EQ(m.undistort_from[6], 0.3);
  EXPECT_EQ(m.intrinsics.distortion, (std::array<double, 5>{}));
  // Rectified: P, no distortion.
  CameraInfoView rect = infoOf(data, d5, "plumb_bob");
  rect.p[0] = 600, rect.p[5] = 601;
  ASSERT_EQ(cameraModelFromInfo(rect, true, m), "");
  EXPECT_EQ(m.intrinsics.fx, 600);
  EXPECT_EQ(m.intrinsics.fy, 601);
  EXPECT_EQ(m.intrinsics.distortion, (std::array<double, 5>{}));
  ASSERT_EQ(cameraModelFromInfo(infoOf(data, {}, ""), false, m), "");  // no distortion at all
  // Problems.
  EXPECT_TRUE(contains(cameraModelFromInfo(infoOf(data, d8, "plumb_bob"), false, m), "plumb_bob has 8"));
  EXPECT_TRUE(contains(cameraModelFromInfo(infoOf(data, d5, "fisheye"), false, m), "'fisheye'"));
  CameraInfoView bad = infoOf(data, d5, "plumb_bob");
  bad.k[4] = -1;
  EXPECT_TRUE(contains(cameraModelFromInfo(bad, false, m), "fy = -1"));
  bad = infoOf(data, d5, "plumb_bob");
  bad.k[2] = std::nan("");
  EXPECT_TRUE(contains(cameraModelFromInfo(bad, false, m), "K[2] = nan"));
  bad = infoOf(data, d5, "plumb_bob");
  bad.binning_x = 2;
  EXPECT_TRUE(contains(cameraModelFromInfo(bad, false, m), "binning 2x0"));
  bad = infoOf(data, d5, "plumb_bob");
  bad.roi = {10, 20, 100, 200};
  EXPECT_TRUE(contains(cameraModelFromInfo(bad, false, m), "roi 200x100 at (10, 20)"));
  bad.roi = {0, 0, 480, 640};  // the full image is no region
  EXPECT_EQ(cameraModelFromInfo(bad, false, m), "");
  bad.width = 0;
  EXPECT_TRUE(contains(cameraModelFromInfo(bad, false, m), "size 0x480"));
}

TEST(Ros2Poses, FieldsRoundTripAndBadQuaternionsAreRefused) {
  const SE3d X(SO3d::exp(Eigen::Vector3d(1, -2, 0.5).normalized() * 2.0), Eigen::Vector3d(0.1, -0.2, 0.7));
  const PoseFields f = poseFields(X);
  EXPECT_EQ(f.position[2], 0.7);
  const Eigen::Quaterniond q(X.rotation().matrix());
  EXPECT_NEAR(std::abs(f.orientation[3]), std::abs(q.w()), 1e-15);
  EXPECT_NEAR(std::hypot(std::hypot(f.orientation[0], f.orientation[1]),
                         std::hypot(f.orientation[2], f.orientation[3])),
              1.0, 1e-15);
  const SE3d back = poseFromFields(f);
  EXPECT_LT((back.matrix() - X.matrix()).norm(), 1e-14);
  PoseFields bad = f;
  bad.orientation = {0, 0, 0, 2};
  EXPECT_THROW(poseFromFields(bad), InvalidArgument);
  bad = f;
  bad.position[1] = std::nan("");
  EXPECT_THROW(poseFromFields(bad), InvalidArgument);
}

cv::Mat tag(int value) { return cv::Mat(1, 1, CV_32SC1, cv::Scalar(value)); }

TEST(StampPairer, PairsWithinTheToleranceAndDropsImagesThatCanHaveNoPartner) {
  StampPairer pairer(0.005, 3);
  double t;
  cv::Mat color, depth;
  pairer.addColor(1.000, tag(1));
  EXPECT_FALSE(pairer.pop(t, color, depth));
  pairer.addDepth(1.003, tag(2));
  ASSERT_TRUE(pairer.pop(t, color, depth));
  EXPECT_EQ(t, 1.000);
  EXPECT_EQ(color.at<int>(0), 1);
  EXPECT_EQ(depth.at<int>(0), 2);
  // A colour image at 2.0 whose depth never came: dropped once depth has moved past 2.005.
  pairer.addColor(2.000, tag(3));
  pairer.addColor(2.033, tag(4));
  pairer.addDepth(2.034, tag(5));
  EXPECT_EQ(pairer.colorDropped(), 1u);
  ASSERT_TRUE(pairer.pop(t, color, depth));
  EXPECT_EQ(color.at<int>(0), 4);
  EXPECT_EQ(depth.at<int>(0), 5);
  // The closest depth of two within the tolerance is taken; the other is dropped with it.
  pairer.addDepth(3.000, tag(6));
  pairer.addDepth(3.004, tag(7));
  pairer.addColor(3.003, tag(8));
  ASSERT_TRUE(pairer.pop(t, color, depth));
  EXPECT_EQ(depth.at<int>(0), 7);
  EXPECT_EQ(pairer.depthDropped(), 1u);
  // Depth without colour: the queue holds 3, the oldest goes.
  for (int k = 0; k < 5; ++k) pairer.addDepth(4.0 + k, tag(10 + k));
  EXPECT_EQ(pairer.pendingDepth(), 3u);
  EXPECT_EQ(pairer.depthDropped(), 3u);
  EXPECT_FALSE(pairer.pop(t, color, depth));
  EXPECT_THROW(StampPairer(-1, 3), InvalidArgument);
  EXPECT_THROW(StampPairer(0.01, 0), InvalidArgument);
}

}  // namespace
}  // namespace poseservo::ros2
