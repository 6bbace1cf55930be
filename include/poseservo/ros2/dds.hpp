#pragma once
/// ROS 2 on the wire without ROS: a Cyclone DDS participant that ROS 2 nodes using
/// rmw_cyclonedds_cpp see as a peer. Topics follow ROS 2's naming (DDS topic "rt/<name>", type
/// "<pkg>::msg::dds_::<Name>_", plain CDR) and QoS: images and camera info with the sensor-data
/// profile (best effort, keep last `queue`, volatile), poses, quality and /tf with the default
/// profile (reliable, keep last 10, volatile).
///
/// - `DdsCamera` is a CameraSource on sensor_msgs/Image (colour and depth) and CameraInfo topics.
/// - `DdsRgbdPublisher` publishes RgbdFrames as such topics (a camera for tests and the player).
/// - `DdsPosePublisher` publishes each tracked object's PoseStamped, TF, quality and lost flag.
/// - `DdsJointStateReader` keeps the latest sensor_msgs/JointState of a robot driver.
///
/// Threads: each object belongs to the thread that calls it, except `DdsCamera::stop()` (any
/// thread). Cyclone's own threads receive the samples; nothing here runs in them.
#include <array>
#include <atomic>
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "poseservo/ros2/messages.hpp"
#include "poseservo/ros2/stamp_pairer.hpp"
#include "poseservo/runtime/camera_source.hpp"

namespace poseservo::ros2 {

struct DdsParticipantConfig {
  int domain_id = 0;  ///< ROS_DOMAIN_ID, 0..232
  /// Talk over 127.0.0.1 only, unicast discovery, 64 kB datagrams (loopback's MTU): for tests and
  /// for a ROS 2 graph on this machine. false: Cyclone's defaults or CYCLONEDDS_URI.
  bool loopback_only = false;
};

/// One DDS domain participant. Non-copyable; outlives every reader and writer made on it.
class DdsParticipant {
 public:
  /// Throws Error with Cyclone's reason when the participant cannot be created.
  explicit DdsParticipant(DdsParticipantConfig config = {});
  ~DdsParticipant();
  DdsParticipant(const DdsParticipant&) = delete;
  DdsParticipant& operator=(const DdsParticipant&) = delete;
  /// The Cyclone entity (dds_entity_t).
  std::int32_t entity() const { return participant_; }
  const DdsParticipantConfig& config() const { return config_; }

 private:
  void release();
  DdsParticipantConfig config_;
  std::int32_t domain_ = 0;  ///< created here when > 0
  std::int32_t participant_ = 0;
};

struct DdsCameraConfig {
  std::string color_topic = "/camera/color/image_raw";
  /// Depth registered to the colour camera (same size and intrinsics); "" for colour only.
  std::string depth_topic = "/camera/aligned_depth_to_color/image_raw";
  std::string info_topic = "/camera/color/camera_info";
  /// true: the images are rectified (image_rect): intrinsics from P, no distortion.
  bool rectified = false;
  double pair_tolerance = 0.005;  ///< s: largest stamp difference of a colour-depth pair
  double info_timeout = 5.0;      ///< s the constructor waits for the first CameraInfo
  /// s subtracted from the stamps to put frames on the robot's clock (RobotState::time).
  double time_offset = 0.0;
  int queue = 5;  ///< images held per topic (reader history and pairing)
};

/// What a DdsCamera received and rejected; every rejection also sets `last_problem`.
struct DdsCameraStatus {
  std::uint64_t frames = 0;          ///< delivered by next()
  std::uint64_t color_unpaired = 0;  ///< colour images dropped without a depth partner
  std::uint64_t depth_unpaired = 0;  ///< depth images dropped without a colour partner
  std::uint64_t malformed = 0;       ///< images rejected (layout, encoding, size, stamp)
  std::uint64_t info_changes = 0;    ///< camera infos that differ from the first (ignored)
  std::string last_problem;          ///< names the topic, field and value
};

/// A CameraSource on ROS 2 image topics. The first CameraInfo fixes the intrinsics (a later,
/// different one is counted and ignored); images that do not match it are rejected. Colour is
/// converted to BGR and depth to metres; with rational_polynomial distortion beyond k3 both are
/// undistorted (colour bilinear, depth nearest) to a pinhole camera with the same K.
class DdsCamera final : public CameraSource {
 public:
  /// Waits up to info_timeout for the CameraInfo; throws InputError naming the topic when none
  /// came or it is unusable, InvalidArgument for a bad config field.
  DdsCamera(DdsParticipant& participant, DdsCameraConfig config);
  ~DdsCamera() override;
  CameraIntrinsics intrinsics() const override;
  bool hasDepth() const override { return !config_.depth_topic.empty(); }
  bool next(CameraFrame& frame) override;
  void stop() override;
  /// The first CameraInfo's header.frame_id: the camera's optical frame (REP 103), for poses.
  const std::string& frameId() const;
  /// A copy, from the thread that calls next().
  DdsCameraStatus status() const { return status_; }

 private:
  struct Impl;
  void takeImages(bool depth);
  void takeInfos();
  void reject(const std::string& topic, const std::string& problem);
  DdsCameraConfig config_;
  std::unique_ptr<Impl> impl_;
  DdsCameraStatus status_;
  std::atomic<bool> stop_{false};
};

struct DdsRgbdPublisherConfig {
  std::string color_topic = "/camera/color/image_raw";
  std::string depth_topic = "/camera/aligned_depth_to_color/image_raw";  ///< "" for none
  std::string info_topic = "/camera/color/camera_info";
  std::string frame_id = "camera_color_optical_frame";
  std::string depth_encoding = "32FC1";  ///< or "16UC1" (millimetres)
  int queue = 5;
};

/// Publishes frames as a ROS 2 camera driver does: colour (bgr8), depth, camera info, one stamp.
class DdsRgbdPublisher {
 public:
  DdsRgbdPublisher(DdsParticipant& participant, DdsRgbdPublisherConfig config);
  ~DdsRgbdPublisher();
  /// Publishes `frame` (colour CV_8UC3, depth CV_32FC1 or empty) stamped `frame.time`.
  void publish(const RgbdFrame& frame, const CameraIntrinsics& intrinsics);
  /// Publishes a raw image message on the colour (`depth` false) or depth topic: for tests of
  /// malformed input.
  void publishRaw(const ImageView& image, bool depth);
  /// Publishes a camera info as it is (tests of other distortion models and malformed infos).
  void publishInfo(const CameraInfoView& info);
  /// Readers matched on the colour topic (0 until discovery found them).
  int colorSubscribers() const;

 private:
  struct Impl;
  DdsRgbdPublisherConfig config_;
  std::unique_ptr<Impl> impl_;
};

struct DdsPosePublisherConfig {
  /// Topics <prefix>/<name>/pose (PoseStamped), .../quality (std_msgs/Float32), .../lost
  /// (std_msgs/Bool).
  std::string prefix = "/poseservo/objects";
  std::string tf_topic = "/tf";                   ///< "" for no TF
  std::string child_frame_prefix = "poseservo/";  ///< TF child frame = prefix + name
};

class DdsPosePublisher {
 public:
  DdsPosePublisher(DdsParticipant& participant, DdsPosePublisherConfig config);
  ~DdsPosePublisher();
  /// One tracked object at `stamp` (the image's capture stamp) in `frame_id` (the camera's optical
  /// frame). `name`: a ROS 2 name token (throws InvalidArgument otherwise).
  void publish(const std::string& name, const Stamp& stamp, const std::string& frame_id, const SE3d& X_CO,
               double quality, bool lost);

 private:
  struct Impl;
  DdsPosePublisherConfig config_;
  std::unique_ptr<Impl> impl_;
};

/// The latest JointState of a robot driver, ordered as asked.
struct JointStateSample {
  Stamp stamp;
  Eigen::VectorXd position, velocity, effort;  ///< empty where the message had none
};

class DdsJointStateReader {
 public:
  /// `joint_names`: the order of the returned vectors (e.g. the model's joints).
  DdsJointStateReader(DdsParticipant& participant, std::string topic, std::vector<std::string> joint_names);
  ~DdsJointStateReader();
  /// Takes what arrived; true and the newest sample when one arrived that names every joint.
  /// A message missing a joint, or with arrays of the wrong length, is skipped and described in
  /// lastProblem().
  bool latest(JointStateSample& sample);
  const std::string& lastProblem() const { return last_problem_; }

 private:
  struct Impl;
  std::string topic_;
  std::vector<std::string> joint_names_;
  std::unique_ptr<Impl> impl_;
  std::string last_problem_;
};

/// Publishes sensor_msgs/JointState (for tests and bridges).
class DdsJointStatePublisher {
 public:
  DdsJointStatePublisher(DdsParticipant& participant, std::string topic);
  ~DdsJointStatePublisher();
  void publish(const Stamp& stamp, const std::vector<std::string>& names, const Eigen::VectorXd& position,
               const Eigen::VectorXd& velocity, const Eigen::VectorXd& effort);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace poseservo::ros2
