#include <map>

#include "dds_entities.hpp"
#include "poseservo/ros2/dds.hpp"

namespace poseservo::ros2 {

using detail::concat;
using namespace dds_detail;

namespace {

std_msgs_msg_dds__Header_ headerOf(const Stamp& stamp, const std::string& frame_id) {
  std_msgs_msg_dds__Header_ h;
  h.stamp_ = timeOf(stamp);
  h.frame_id_ = field(frame_id);
  return h;
}

// An Image message that borrows `view`'s bytes, `frame_id` and `encoding` (which must outlive it).
sensor_msgs_msg_dds__Image_ imageMessage(const ImageView& view, const std::string& frame_id,
                                         const std::string& encoding) {
  sensor_msgs_msg_dds__Image_ m;
  m.header_ = headerOf(view.stamp, frame_id);
  m.height_ = view.height, m.width_ = view.width;
  m.encoding_ = field(encoding);
  m.is_bigendian_ = view.is_bigendian;
  m.step_ = view.step;
  m.data_._buffer = const_cast<std::uint8_t*>(view.data.data());
  m.data_._length = m.data_._maximum = std::uint32_t(view.data.size());
  m.data_._release = false;
  return m;
}

void write(const Entity& writer, const void* message, const std::string& what) {
  const dds_return_t ret = dds_write(writer.get(), message);
  if (ret < 0) throw Error(concat("DDS write on ", what, ": ", dds_strretcode(ret)));
}

}  // namespace

struct DdsRgbdPublisher::Impl {
  Entity color, depth, info;
};

DdsRgbdPublisher::DdsRgbdPublisher(DdsParticipant& participant, DdsRgbdPublisherConfig config)
    : config_(std::move(config)), impl_(std::make_unique<Impl>()) {
  if (config_.depth_encoding != "32FC1" && config_.depth_encoding != "16UC1")
    throw InvalidArgument(concat("DdsRgbdPublisherConfig.depth_encoding: '", config_.depth_encoding,
                                 "' is not 32FC1 or 16UC1"));
  if (config_.queue < 1 || config_.queue > 100)
    throw InvalidArgument(concat("DdsRgbdPublisherConfig.queue: ", config_.queue, " is not in 1..100"));
  const dds_entity_t p = participant.entity();
  const Qos qos(Qos::Profile::sensor_data, config_.queue);
  impl_->color = makeWriter(p, &sensor_msgs_msg_dds__Image__desc, config_.color_topic, qos, "color_topic");
  if (!config_.depth_topic.empty())
    impl_->depth = makeWriter(p, &sensor_msgs_msg_dds__Image__desc, config_.depth_topic, qos, "depth_topic");
  impl_->info = makeWriter(p, &sensor_msgs_msg_dds__CameraInfo__desc, config_.info_topic, qos, "info_topic");
}

DdsRgbdPublisher::~DdsRgbdPublisher() = default;

void DdsRgbdPublisher::publish(const RgbdFrame& frame, const CameraIntrinsics& intrinsics) {
  const Stamp stamp = toStamp(frame.time);
  const CameraInfoData data = cameraInfoOf(intrinsics);
  CameraInfoView info;
  info.stamp = stamp;
  info.height = std::uint32_t(intrinsics.height), info.width = std::uint32_t(intrinsics.width);
  info.distortion_model = "plumb_bob";
  info.d = data.d;
  info.k = data.k, info.r = data.r, info.p = data.p;
  publishInfo(info);
  if (!frame.color.empty()) {
    const cv::Mat color = frame.color.isContinuous() ? frame.color : frame.color.clone();
    publishRaw(viewOf(color, stamp), false);
  }
  if (!frame.depth.empty() && impl_->depth.get() > 0) {
    const cv::Mat depth = config_.depth_encoding == "16UC1" ? depthToMillimetres(frame.depth)
                          : frame.depth.isContinuous()      ? frame.depth
                                                            : frame.depth.clone();
    publishRaw(viewOf(depth, stamp), true);
  }
}

void DdsRgbdPublisher::publishRaw(const ImageView& image, bool depth) {
  const Entity& writer = depth ? impl_->depth : impl_->color;
  if (writer.get() <= 0) throw InvalidArgument("DdsRgbdPublisher::publishRaw: no depth topic configured");
  const std::string encoding(image.encoding);  // the message points into it until the write
  const sensor_msgs_msg_dds__Image_ m = imageMessage(image, config_.frame_id, encoding);
  write(writer, &m, depth ? config_.depth_topic : config_.color_topic);
}

void DdsRgbdPublisher::publishInfo(const CameraInfoView& view) {
  sensor_msgs_msg_dds__CameraInfo_ info{};
  info.header_ = headerOf(view.stamp, config_.frame_id);
  info.height_ = view.height, info.width_ = view.width;
  const std::string model(view.distortion_model);
  info.distortion_model_ = field(model);
  info.d_._buffer = const_cast<double*>(view.d.data());
  info.d_._length = info.d_._maximum = std::uint32_t(view.d.size());
  info.d_._release = false;
  std::copy(view.k.begin(), view.k.end(), info.k_);
  std::copy(view.r.begin(), view.r.end(), info.r_);
  std::copy(view.p.begin(), view.p.end(), info.p_);
  info.binning_x_ = view.binning_x, info.binning_y_ = view.binning_y;
  info.roi_.x_offset_ = view.roi[0], info.roi_.y_offset_ = view.roi[1];
  info.roi_.height_ = view.roi[2], info.roi_.width_ = view.roi[3];
  write(impl_->info, &info, config_.info_topic);
}

int DdsRgbdPublisher::colorSubscribers() const {
  dds_publication_matched_status_t status{};
  if (dds_get_publication_matched_status(impl_->color.get(), &status) < 0) return 0;
  return int(status.current_count);
}

struct DdsPosePublisher::Impl {
  struct ObjectWriters {
    Entity pose, quality, lost;
  };
  dds_entity_t participant = 0;
  std::map<std::string, ObjectWriters> objects;
  Entity tf;
};

DdsPosePublisher::DdsPosePublisher(DdsParticipant& participant, DdsPosePublisherConfig config)
    : config_(std::move(config)), impl_(std::make_unique<Impl>()) {
  impl_->participant = participant.entity();
  ddsTopicName(config_.prefix + "/x", "DdsPosePublisherConfig.prefix");
  if (!config_.tf_topic.empty())
    impl_->tf = makeWriter(impl_->participant, &tf2_msgs_msg_dds__TFMessage__desc, config_.tf_topic,
                           Qos(Qos::Profile::reliable), "DdsPosePublisherConfig.tf_topic");
}

DdsPosePublisher::~DdsPosePublisher() = default;

void DdsPosePublisher::publish(const std::string& name, const Stamp& stamp, const std::string& frame_id,
                               const SE3d& X_CO, double quality, bool lost) {
  auto it = impl_->objects.find(name);
  if (it == impl_->objects.end()) {
    if (name.empty() || name.find('/') != std::string::npos)
      throw InvalidArgument(concat("DdsPosePublisher: object name '", name, "' is not one ROS 2 name token"));
    const std::string base = config_.prefix + "/" + name;
    const Qos qos(Qos::Profile::reliable);
    Impl::ObjectWriters w;
    w.pose = makeWriter(impl_->participant, &geometry_msgs_msg_dds__PoseStamped__desc, base + "/pose", qos,
                        "object");
    w.quality =
        makeWriter(impl_->participant, &std_msgs_msg_dds__Float32__desc, base + "/quality", qos, "object");
    w.lost = makeWriter(impl_->participant, &std_msgs_msg_dds__Bool__desc, base + "/lost", qos, "object");
    it = impl_->objects.emplace(name, std::move(w)).first;
  }
  const PoseFields f = poseFields(X_CO);
  geometry_msgs_msg_dds__PoseStamped_ pose{};
  pose.header_ = headerOf(stamp, frame_id);
  pose.pose_.position_ = {f.position[0], f.position[1], f.position[2]};
  pose.pose_.orientation_ = {f.orientation[0], f.orientation[1], f.orientation[2], f.orientation[3]};
  write(it->second.pose, &pose, name + "/pose");
  const std_msgs_msg_dds__Float32_ q{float(quality)};
  write(it->second.quality, &q, name + "/quality");
  const std_msgs_msg_dds__Bool_ l{lost};
  write(it->second.lost, &l, name + "/lost");
  if (impl_->tf.get() <= 0) return;
  const std::string child = config_.child_frame_prefix + name;
  geometry_msgs_msg_dds__TransformStamped_ transform{};
  transform.header_ = headerOf(stamp, frame_id);
  transform.child_frame_id_ = field(child);
  transform.transform_.translation_ = {f.position[0], f.position[1], f.position[2]};
  transform.transform_.rotation_ = {f.orientation[0], f.orientation[1], f.orientation[2], f.orientation[3]};
  tf2_msgs_msg_dds__TFMessage_ tf{};
  tf.transforms_._buffer = &transform;
  tf.transforms_._length = tf.transforms_._maximum = 1;
  tf.transforms_._release = false;
  write(impl_->tf, &tf, config_.tf_topic);
}

struct DdsJointStateReader::Impl {
  Entity reader;
};

DdsJointStateReader::DdsJointStateReader(DdsParticipant& participant, std::string topic,
                                         std::vector<std::string> joint_names)
    : topic_(std::move(topic)), joint_names_(std::move(joint_names)), impl_(std::make_unique<Impl>()) {
  if (joint_names_.empty()) throw InvalidArgument("DdsJointStateReader: no joint names");
  impl_->reader = makeReader(participant.entity(), &sensor_msgs_msg_dds__JointState__desc, topic_,
                             Qos(Qos::Profile::sensor_data, 10), "DdsJointStateReader topic");
}

DdsJointStateReader::~DdsJointStateReader() = default;

bool DdsJointStateReader::latest(JointStateSample& sample) {
  Loan<sensor_msgs_msg_dds__JointState_> loan(impl_->reader.get());
  bool found = false;
  for (int i = 0; i < loan.size(); ++i) {
    if (!loan.valid(i)) continue;
    const sensor_msgs_msg_dds__JointState_& m = loan[i];
    const std::uint32_t n = m.name_._length;
    auto check_length = [&](const dds_sequence_double& s, const char* what) {
      if (s._length == 0 || s._length == n) return true;
      last_problem_ =
          concat(ddsTopicName(topic_, "topic"), ": ", what, " has ", s._length, " values for ", n, " names");
      return false;
    };
    if (!check_length(m.position_, "position") || !check_length(m.velocity_, "velocity") ||
        !check_length(m.effort_, "effort"))
      continue;
    std::vector<int> index(joint_names_.size(), -1);
    for (std::uint32_t k = 0; k < n; ++k)
      for (std::size_t j = 0; j < joint_names_.size(); ++j)
        if (m.name_._buffer[k] && joint_names_[j] == m.name_._buffer[k]) index[j] = int(k);
    bool complete = true;
    for (std::size_t j = 0; j < index.size() && complete; ++j)
      if (index[j] < 0) {
        complete = false;
        last_problem_ = concat(ddsTopicName(topic_, "topic"), ": no joint named '", joint_names_[j], "'");
      }
    if (!complete) continue;
    auto pick = [&](const dds_sequence_double& s) {
      Eigen::VectorXd out(s._length == 0 ? 0 : Eigen::Index(index.size()));
      for (Eigen::Index j = 0; j < out.size(); ++j) out[j] = s._buffer[index[std::size_t(j)]];
      return out;
    };
    sample.stamp = stampOf(m.header_.stamp_);
    sample.position = pick(m.position_);
    sample.velocity = pick(m.velocity_);
    sample.effort = pick(m.effort_);
    found = true;
  }
  return found;
}

struct DdsJointStatePublisher::Impl {
  Entity writer;
  std::string topic;
};

DdsJointStatePublisher::DdsJointStatePublisher(DdsParticipant& participant, std::string topic)
    : impl_(std::make_unique<Impl>()) {
  impl_->topic = std::move(topic);
  impl_->writer = makeWriter(participant.entity(), &sensor_msgs_msg_dds__JointState__desc, impl_->topic,
                             Qos(Qos::Profile::sensor_data, 10), "DdsJointStatePublisher topic");
}

DdsJointStatePublisher::~DdsJointStatePublisher() = default;

void DdsJointStatePublisher::publish(const Stamp& stamp, const std::vector<std::string>& names,
                                     const Eigen::VectorXd& position, const Eigen::VectorXd& velocity,
                                     const Eigen::VectorXd& effort) {
  for (const Eigen::VectorXd* v : {&position, &velocity, &effort})
    if (v->size() != 0 && std::size_t(v->size()) != names.size())
      throw InvalidArgument(
          concat("DdsJointStatePublisher: ", v->size(), " values for ", names.size(), " names"));
  std::vector<char*> name_fields;
  for (const std::string& name : names) name_fields.push_back(field(name));
  auto sequence = [](const Eigen::VectorXd& v) {
    dds_sequence_double s{};
    s._buffer = const_cast<double*>(v.data());
    s._length = s._maximum = std::uint32_t(v.size());
    s._release = false;
    return s;
  };
  sensor_msgs_msg_dds__JointState_ m{};
  static const std::string no_frame;
  m.header_ = headerOf(stamp, no_frame);
  m.name_._buffer = name_fields.data();
  m.name_._length = m.name_._maximum = std::uint32_t(name_fields.size());
  m.name_._release = false;
  m.position_ = sequence(position), m.velocity_ = sequence(velocity), m.effort_ = sequence(effort);
  write(impl_->writer, &m, impl_->topic);
}

}  // namespace poseservo::ros2
