// ROS 2 topics over Cyclone DDS on loopback, in one process: a BOP sequence played as Image and
// CameraInfo messages comes out of the DdsCamera bit for bit and is tracked to the same poses as
// the direct path; malformed samples, unknown encodings and missing partners are statuses; the
// poses, quality and TF go out as the messages ROS 2 reads (checked on the raw wire structs);
// joint states are read by name. Each test has its own domain id (other test processes may run
// beside it).
#include <gtest/gtest.h>

#include <atomic>
#include <cstring>
#include <filesystem>
#include <map>
#include <thread>

#include <dds/dds.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "poseservo/core/error.hpp"
#include "poseservo/perception/tracker.hpp"
#include "poseservo/ros2/dds.hpp"
#include "poseservo/ros2/pose_stream.hpp"
#include "poseservo/runtime/recorded_camera.hpp"
#include "poseservo/sim/synthetic_sequence.hpp"
#include "ros2_messages.h"
#include "support/box_scene.hpp"
#include "support/data_fixtures.hpp"

namespace poseservo::ros2 {
namespace {

DdsParticipantConfig loopback(int domain) { return {domain, true}; }

Stamp stampOf(const geometry_msgs_msg_dds__PoseStamped_& m) {
  return {m.header_.stamp_.sec_, m.header_.stamp_.nanosec_};
}

CameraIntrinsics smallCamera() {
  CameraIntrinsics c;
  c.width = 320, c.height = 240, c.fx = c.fy = 300, c.cx = 159.5, c.cy = 119.5;
  return c;
}

// A slow synthetic BOP sequence of the textured box at 32 fps on the small camera (its folder).
std::filesystem::path smallSequence(int frames) {
  const auto root = test::scratchDir();
  SyntheticSequenceConfig synth;
  synth.frames = frames, synth.fps = 32, synth.camera = smallCamera(), synth.distance = 0.5;
  writeSyntheticSequence(root.string(), synth);
  return root;
}

// Opens a DdsCamera while another thread publishes `info` every 10 ms (a driver publishes it
// with every frame; here no frame comes before the camera is open).
std::unique_ptr<DdsCamera> openCamera(DdsParticipant& participant, DdsRgbdPublisher& publisher,
                                      const CameraInfoView& info, DdsCameraConfig config = {}) {
  std::atomic<bool> opened{false};
  std::thread driver([&] {
    while (!opened.load()) {
      publisher.publishInfo(info);
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
  });
  std::unique_ptr<DdsCamera> camera;
  try {
    camera = std::make_unique<DdsCamera>(participant, config);
  } catch (...) {
    opened.store(true);
    driver.join();
    throw;
  }
  opened.store(true);
  driver.join();
  return camera;
}

// The view borrows `data`'s D: keep `data` alive while the view is used.
CameraInfoView infoOf(const CameraIntrinsics& c, const CameraInfoData& data) {
  CameraInfoView v;
  v.width = std::uint32_t(c.width), v.height = std::uint32_t(c.height);
  v.distortion_model = "plumb_bob";
  v.d = data.d;
  v.k = data.k, v.r = data.r, v.p = data.p;
  return v;
}

TEST(Ros2Dds, ABopSequencePlayedOverDdsIsTrackedToTheSamePosesBitForBit) {
  const auto root = smallSequence(12);
  BopSceneCameraConfig play;
  play.dataset = root.string(), play.fps = 32, play.speed = 0;  // stamps k / 32 s: exact in ROS time
  BopSceneCamera direct(play);

  DdsParticipant participant(loopback(150));
  DdsRgbdPublisher publisher(participant, {});
  const CameraIntrinsics k = direct.intrinsics();
  const CameraInfoData data = cameraInfoOf(k);
  std::unique_ptr<DdsCamera> camera = openCamera(participant, publisher, infoOf(k, data));
  EXPECT_EQ(camera->intrinsics().fx, k.fx);
  EXPECT_EQ(camera->intrinsics().width, k.width);
  EXPECT_TRUE(camera->hasDepth());
  EXPECT_EQ(camera->frameId(), "camera_color_optical_frame");

  const auto model = test::boxModel(loadObject("textured_box"));
  Tracker on_direct{PinholeCamerad(k)}, on_dds{PinholeCamerad(k)};
  on_direct.addObject("box", model), on_dds.addObject("box", model);
  CameraFrame sent, received;
  int frames = 0;
  while (direct.next(sent)) {
    publisher.publish(*sent.rgbd, k);
    ASSERT_TRUE(camera->next(received)) << frames;
    const RgbdFrame& a = *sent.rgbd;
    const RgbdFrame& b = *received.rgbd;
    ASSERT_EQ(b.time, a.time) << frames;
    ASSERT_EQ(b.color.type(), CV_8UC3);
    ASSERT_EQ(b.depth.type(), CV_32FC1);
    ASSERT_EQ(b.color.size(), a.color.size());
    ASSERT_EQ(std::memcmp(b.color.data, a.color.data, a.color.total() * 3), 0) << frames;
    ASSERT_EQ(std::memcmp(b.depth.data, a.depth.data, a.depth.total() * 4), 0) << frames;
    if (frames == 0) {
      on_direct.initialize(0, sent.ground_truth.at(0).X_CO, a);
      on_dds.initialize(0, sent.ground_truth.at(0).X_CO, b);
    } else {
      const TrackedPose& p = on_direct.track(a)[0];
      const TrackedPose& q = on_dds.track(b)[0];
      EXPECT_EQ(p.X_CO.matrix(), q.X_CO.matrix()) << frames;
      EXPECT_EQ(p.quality, q.quality);
      // And it tracks: within 1 cm of the truth on this slow sequence.
      EXPECT_LT((p.X_CO.translation() - sent.ground_truth[0].X_CO.translation()).norm(), 0.01) << frames;
    }
    ++frames;
  }
  EXPECT_EQ(frames, 12);
  const DdsCameraStatus status = camera->status();
  EXPECT_EQ(status.frames, 12u);
  EXPECT_EQ(status.malformed + status.color_unpaired + status.depth_unpaired, 0u) << status.last_problem;
}

TEST(Ros2Dds, MalformedSamplesAndMissingPartnersAreStatusesAndGoodFramesStillCome) {
  DdsParticipant participant(loopback(151));
  DdsRgbdPublisherConfig pc;
  pc.depth_encoding = "16UC1";
  DdsRgbdPublisher publisher(participant, pc);
  const CameraIntrinsics k = smallCamera();
  const CameraInfoData data = cameraInfoOf(k);
  std::unique_ptr<DdsCamera> camera = openCamera(participant, publisher, infoOf(k, data));
  RgbdFrame good;
  good.color = cv::Mat(k.height, k.width, CV_8UC3, cv::Scalar(10, 20, 30));
  good.depth = cv::Mat(k.height, k.width, CV_32FC1, cv::Scalar(0.5));
  CameraFrame frame;
  auto sendGood = [&](double t) {
    good.time = t;
    publisher.publish(good, k);
  };

  // A colour image whose step is too short: rejected, named by topic and field.
  std::vector<std::uint8_t> bytes(std::size_t(k.width * k.height * 3));
  ImageView bad;
  bad.stamp = toStamp(1.0), bad.width = std::uint32_t(k.width), bad.height = std::uint32_t(k.height);
  bad.encoding = "bgr8", bad.step = std::uint32_t(k.width * 3 - 1), bad.data = bytes;
  publisher.publishRaw(bad, false);
  sendGood(1.1);
  ASSERT_TRUE(camera->next(frame));
  EXPECT_EQ(frame.rgbd->time, 1.1);
  EXPECT_FLOAT_EQ(frame.rgbd->depth.at<float>(5, 5), 0.5f);  // 16UC1 on the wire: 500 mm
  DdsCameraStatus s = camera->status();
  EXPECT_EQ(s.malformed, 1u);
  EXPECT_NE(s.last_problem.find("rt/camera/color/image_raw"), std::string::npos) << s.last_problem;
  EXPECT_NE(s.last_problem.find("step 959"), std::string::npos) << s.last_problem;

  // An unknown encoding, then a size other than the camera info's.
  bad.step = std::uint32_t(k.width * 3), bad.encoding = "yuv422";
  publisher.publishRaw(bad, false);
  sendGood(1.2);
  ASSERT_TRUE(camera->next(frame));
  s = camera->status();
  EXPECT_EQ(s.malformed, 2u);
  EXPECT_NE(s.last_problem.find("'yuv422'"), std::string::npos) << s.last_problem;
  bad.encoding = "bgr8", bad.width = std::uint32_t(k.width / 2), bad.step = std::uint32_t(k.width / 2 * 3);
  bad.data = {bytes.data(), bytes.size() / 2};
  publisher.publishRaw(bad, false);
  sendGood(1.3);
  ASSERT_TRUE(camera->next(frame));
  s = camera->status();
  EXPECT_EQ(s.malformed, 3u);
  EXPECT_NE(s.last_problem.find("size 160x240 is not the camera info's 320x240"), std::string::npos)
      << s.last_problem;

  // Depth without colour: the depth images are dropped once colour has moved past them.
  for (int i = 0; i < 3; ++i) {
    RgbdFrame depth_only;
    depth_only.time = 2.0 + 0.1 * i;
    depth_only.depth = good.depth;
    publisher.publish(depth_only, k);
  }
  sendGood(2.5);
  ASSERT_TRUE(camera->next(frame));
  EXPECT_EQ(frame.rgbd->time, 2.5);
  s = camera->status();
  EXPECT_EQ(s.depth_unpaired, 3u);
  EXPECT_NE(s.last_problem.find("depth image(s) had no colour image"), std::string::npos) << s.last_problem;
  EXPECT_EQ(s.frames, 4u);

  // A camera info that changes is counted and ignored.
  CameraIntrinsics other = k;
  other.fx = 310;
  good.time = 2.6;
  publisher.publish(good, other);  // colour and depth are fine; their info is not the first
  ASSERT_TRUE(camera->next(frame));
  EXPECT_GE(camera->status().info_changes, 1u);
  EXPECT_EQ(camera->intrinsics().fx, 300);

  // stop() from another thread ends a waiting next().
  std::thread stopper([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    camera->stop();
  });
  EXPECT_FALSE(camera->next(frame));
  stopper.join();
}

TEST(Ros2Dds, NoCameraInfoOrAnUnusableOneIsAnErrorNamingTheTopic) {
  DdsParticipant participant(loopback(152));
  DdsCameraConfig config;
  config.info_timeout = 0.3;
  try {
    DdsCamera camera(participant, config);
    ADD_FAILURE() << "opened without a camera info";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("rt/camera/color/camera_info"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("no sensor_msgs/CameraInfo within 0.3 s"), std::string::npos)
        << e.what();
  }
  DdsRgbdPublisher publisher(participant, {});
  const CameraIntrinsics k = smallCamera();
  const CameraInfoData data = cameraInfoOf(k);
  CameraInfoView info = infoOf(k, data);
  info.distortion_model = "equidistant";
  config.info_timeout = 2.0;
  try {
    openCamera(participant, publisher, info, config);
    ADD_FAILURE() << "opened on an equidistant camera";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("'equidistant'"), std::string::npos) << e.what();
  }
  config.pair_tolerance = -1;
  EXPECT_THROW(DdsCamera(participant, config), InvalidArgument);
  EXPECT_THROW(DdsParticipant(loopback(300)), InvalidArgument);
}

TEST(Ros2Dds, RationalPolynomialImagesAreUndistortedToThePinholeCamera) {
  DdsParticipant participant(loopback(153));
  DdsRgbdPublisher publisher(participant, {});
  const CameraIntrinsics k = smallCamera();
  const std::vector<double> d = {0.05, -0.02, 0.001, -0.001, 0.003, 0.2, -0.05, 0.01};
  const CameraInfoData data = cameraInfoOf(k);
  CameraInfoView info = infoOf(k, data);
  info.distortion_model = "rational_polynomial";
  info.d = d;
  DdsCameraConfig config;
  config.depth_topic = "";  // colour only
  std::unique_ptr<DdsCamera> camera = openCamera(participant, publisher, info, config);
  EXPECT_EQ(camera->intrinsics().distortion, (std::array<double, 5>{}));
  EXPECT_FALSE(camera->hasDepth());
  cv::Mat color(k.height, k.width, CV_8UC3);
  cv::randu(color, 0, 255);
  cv::GaussianBlur(color, color, cv::Size(9, 9), 3);
  const ImageView view = viewOf(color, toStamp(4.0));
  publisher.publishRaw(view, false);
  CameraFrame frame;
  ASSERT_TRUE(camera->next(frame));
  EXPECT_TRUE(frame.rgbd->depth.empty());
  // OpenCV's own undistort of the same image with the same K and D.
  const cv::Matx33d K(k.fx, 0, k.cx, 0, k.fy, k.cy, 0, 0, 1);
  cv::Mat expected;
  cv::undistort(color, expected, K, d);
  cv::Mat diff;
  cv::absdiff(frame.rgbd->color, expected, diff);
  const cv::Rect inner(20, 20, k.width - 40, k.height - 40);  // the border's fill may differ
  double worst;
  cv::minMaxLoc(diff(inner).reshape(1), nullptr, &worst);
  EXPECT_LE(worst, 2.0);
  EXPECT_GT(cv::norm(frame.rgbd->color(inner), color(inner), cv::NORM_L1), 0.0);  // it did change
}

// Raw readers of the wire structs, as a ROS 2 subscriber would receive them.
template <class Message>
struct RawReader {
  dds_entity_t reader;
  RawReader(const DdsParticipant& p, const dds_topic_descriptor_t* type, const char* topic) {
    dds_qos_t* qos = dds_create_qos();
    dds_qset_reliability(qos, DDS_RELIABILITY_RELIABLE, DDS_SECS(1));
    dds_qset_history(qos, DDS_HISTORY_KEEP_ALL, 0);
    const dds_entity_t t = dds_create_topic(p.entity(), type, topic, nullptr, nullptr);
    reader = dds_create_reader(p.entity(), t, qos, nullptr);
    dds_delete_qos(qos);
  }
  // Visits the valid samples taken (at most 64); false when none.
  template <class F>
  bool take(F visit) {
    void* samples[64] = {};
    dds_sample_info_t infos[64];
    const int n = dds_take(reader, samples, infos, 64, 64);
    bool found = false;
    for (int i = 0; i < n; ++i)
      if (infos[i].valid_data) visit(*static_cast<const Message*>(samples[i])), found = true;
    if (n > 0) dds_return_loan(reader, samples, n);
    return found;
  }
};

TEST(Ros2Dds, PosesQualityAndTfGoOutAsRos2Messages) {
  DdsParticipant participant(loopback(154));
  RawReader<geometry_msgs_msg_dds__PoseStamped_> pose(participant, &geometry_msgs_msg_dds__PoseStamped__desc,
                                                      "rt/poseservo/objects/mug/pose");
  RawReader<std_msgs_msg_dds__Float32_> quality(participant, &std_msgs_msg_dds__Float32__desc,
                                                "rt/poseservo/objects/mug/quality");
  RawReader<std_msgs_msg_dds__Bool_> lost(participant, &std_msgs_msg_dds__Bool__desc,
                                          "rt/poseservo/objects/mug/lost");
  RawReader<tf2_msgs_msg_dds__TFMessage_> tf(participant, &tf2_msgs_msg_dds__TFMessage__desc, "rt/tf");
  EXPECT_STREQ(geometry_msgs_msg_dds__PoseStamped__desc.m_typename, "geometry_msgs::msg::dds_::PoseStamped_");
  EXPECT_STREQ(tf2_msgs_msg_dds__TFMessage__desc.m_typename, "tf2_msgs::msg::dds_::TFMessage_");

  DdsPosePublisher publisher(participant, {});
  const SE3d X_CO(SO3d::exp(Eigen::Vector3d(0, 0.7, 0)), Eigen::Vector3d(0.05, -0.02, 0.6));
  publisher.publish("mug", {12, 34}, "camera_color_optical_frame", X_CO, 0.875, false);
  const Eigen::Quaterniond q(X_CO.rotation().matrix());
  const double sign = q.w() < 0 ? -1 : 1;
  EXPECT_TRUE(pose.take([&](const geometry_msgs_msg_dds__PoseStamped_& m) {
    EXPECT_EQ(m.header_.stamp_.sec_, 12);
    EXPECT_EQ(m.header_.stamp_.nanosec_, 34u);
    EXPECT_STREQ(m.header_.frame_id_, "camera_color_optical_frame");
    EXPECT_EQ(m.pose_.position_.z_, 0.6);
    EXPECT_NEAR(sign * m.pose_.orientation_.y_, q.y(), 1e-15);
    EXPECT_NEAR(sign * m.pose_.orientation_.w_, q.w(), 1e-15);
  }));
  EXPECT_TRUE(quality.take([](const std_msgs_msg_dds__Float32_& m) { EXPECT_EQ(m.data_, 0.875f); }));
  EXPECT_TRUE(lost.take([](const std_msgs_msg_dds__Bool_& m) { EXPECT_FALSE(m.data_); }));
  EXPECT_TRUE(tf.take([&](const tf2_msgs_msg_dds__TFMessage_& m) {
    ASSERT_EQ(m.transforms_._length, 1u);
    const geometry_msgs_msg_dds__TransformStamped_& t = m.transforms_._buffer[0];
    EXPECT_STREQ(t.header_.frame_id_, "camera_color_optical_frame");
    EXPECT_STREQ(t.child_frame_id_, "poseservo/mug");
    EXPECT_EQ(t.transform_.translation_.x_, 0.05);
  }));
  EXPECT_THROW(publisher.publish("a/b", {0, 0}, "c", X_CO, 1, false), InvalidArgument);
}

TEST(Ros2Dds, JointStatesAreReadByNameAndIncompleteOnesAreProblems) {
  DdsParticipant participant(loopback(155));
  DdsJointStateReader reader(participant, "/joint_states", {"j1", "j2", "j3"});
  DdsJointStatePublisher publisher(participant, "/joint_states");
  JointStateSample sample;
  EXPECT_FALSE(reader.latest(sample));
  publisher.publish({5, 0}, {"j3", "j1", "finger", "j2"}, Eigen::Vector4d(3, 1, 9, 2),
                    Eigen::Vector4d(30, 10, 90, 20), Eigen::VectorXd());
  ASSERT_TRUE(reader.latest(sample));
  EXPECT_EQ(sample.stamp.sec, 5);
  EXPECT_EQ(sample.position, Eigen::Vector3d(1, 2, 3));
  EXPECT_EQ(sample.velocity, Eigen::Vector3d(10, 20, 30));
  EXPECT_EQ(sample.effort.size(), 0);
  publisher.publish({6, 0}, {"j1", "j2"}, Eigen::Vector2d(1, 2), Eigen::VectorXd(), Eigen::VectorXd());
  EXPECT_FALSE(reader.latest(sample));
  EXPECT_NE(reader.lastProblem().find("no joint named 'j3'"), std::string::npos) << reader.lastProblem();
  EXPECT_EQ(sample.stamp.sec, 5);  // kept
  EXPECT_THROW(publisher.publish({7, 0}, {"j1"}, Eigen::Vector2d(1, 2), Eigen::VectorXd(), Eigen::VectorXd()),
               InvalidArgument);
}

// A localizer that finds the object exactly where it is (the truth by frame time).
class TruthLocalizer final : public Localizer {
 public:
  std::map<double, SE3d> truth;
  std::vector<Detection> localize(const LocalizerInput& input) override {
    return {{1, truth.at(input.frame->time), 1.0}};
  }
};

TEST(Ros2Dds, StreamPosesTracksARecordingAndPublishesEveryPoseWithItsStamp) {
  const auto root = smallSequence(40);
  BopSceneCameraConfig play;
  // Paced at real time, so that OLT's worker has the stream's time to land its first correction.
  play.dataset = root.string(), play.fps = 32, play.speed = 1, play.start_time = 100.0;
  TruthLocalizer localizer;
  {
    BopSceneCamera reader(play);
    CameraFrame f;
    while (reader.next(f)) localizer.truth[f.rgbd->time] = f.ground_truth.at(0).X_CO;
  }
  DdsParticipant participant(loopback(156));
  RawReader<geometry_msgs_msg_dds__PoseStamped_> poses(participant, &geometry_msgs_msg_dds__PoseStamped__desc,
                                                       "rt/poseservo/objects/obj_000001/pose");
  DdsPosePublisher publisher(participant, {});
  const auto model = test::boxModel(loadObject("textured_box"));
  BopSceneCamera camera(play);
  PoseStreamConfig config;
  config.frame_id = "hand_camera";
  const PoseStreamResult r = streamPoses(
      camera, localizer, [&](int) { return model; }, [](int id) { return "obj_00000" + std::to_string(id); },
      publisher, config);
  EXPECT_EQ(r.frames, 40);
  EXPECT_GE(r.published, 1);
  EXPECT_EQ(r.process_ms.size(), 40u);
  EXPECT_GE(r.olt.localizer_calls, 1);
  long received = 0;
  poses.take([&](const geometry_msgs_msg_dds__PoseStamped_& m) {
    ++received;
    EXPECT_STREQ(m.header_.frame_id_, "hand_camera");
    const double t = toSeconds(stampOf(m));
    ASSERT_TRUE(localizer.truth.count(t)) << t;  // the stamp is a frame's capture stamp
    const Eigen::Vector3d p(m.pose_.position_.x_, m.pose_.position_.y_, m.pose_.position_.z_);
    EXPECT_LT((p - localizer.truth.at(t).translation()).norm(), 0.01) << t;
  });
  EXPECT_EQ(received, r.published);
#ifndef POSESERVO_UNDER_SANITIZER
  EXPECT_GE(received, 30);  // tracked from soon after the first localization lands
#endif
}

}  // namespace
}  // namespace poseservo::ros2
