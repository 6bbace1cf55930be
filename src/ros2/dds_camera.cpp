#include <chrono>
#include <cmath>
#include <deque>
#include <map>
#include <mutex>
#include <optional>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "dds_entities.hpp"
#include "poseservo/ros2/dds.hpp"

namespace poseservo::ros2 {

using detail::concat;
using namespace dds_detail;

namespace {

// Loopback only: unicast discovery of up to 32 participants on 127.0.0.1, and datagrams as large
// as loopback's MTU, so that a 640x480 depth image is ~20 datagrams rather than ~900 fragments.
constexpr const char* kLoopbackXml =
    "<CycloneDDS><Domain Id=\"any\"><General>"
    "<Interfaces><NetworkInterface address=\"127.0.0.1\"/></Interfaces>"
    "<AllowMulticast>false</AllowMulticast>"
    "<MaxMessageSize>65000B</MaxMessageSize><FragmentSize>64000B</FragmentSize>"
    "</General><Discovery><ParticipantIndex>auto</ParticipantIndex>"
    "<MaxAutoParticipantIndex>32</MaxAutoParticipantIndex>"
    "<Peers><Peer address=\"127.0.0.1\"/></Peers></Discovery>"
    "<Internal><SocketReceiveBufferSize min=\"default\" max=\"8MB\"/></Internal>"
    "</Domain></CycloneDDS>";

// Explicitly created domains, shared by the participants of this process on the same id.
struct DomainRegistry {
  std::mutex mutex;
  std::map<int, std::pair<dds_entity_t, int>> domains;  // id -> (domain, users)
};
DomainRegistry& domainRegistry() {
  static DomainRegistry registry;
  return registry;
}

}  // namespace

DdsParticipant::DdsParticipant(DdsParticipantConfig config) : config_(config) {
  if (config.domain_id < 0 || config.domain_id > 232)
    throw InvalidArgument(concat("DdsParticipantConfig.domain_id: ", config.domain_id, " is not in 0..232"));
  if (config.loopback_only) {
    DomainRegistry& registry = domainRegistry();
    std::lock_guard lock(registry.mutex);
    auto it = registry.domains.find(config.domain_id);
    if (it == registry.domains.end()) {
      const dds_entity_t domain = dds_create_domain(dds_domainid_t(config.domain_id), kLoopbackXml);
      if (domain < 0 && domain != DDS_RETCODE_PRECONDITION_NOT_MET)
        throw Error(concat("DDS domain ", config.domain_id, " on loopback: ", dds_strretcode(domain)));
      // PRECONDITION_NOT_MET: a participant made without loopback_only already created it.
      if (domain > 0) it = registry.domains.emplace(config.domain_id, std::make_pair(domain, 0)).first;
    }
    if (it != registry.domains.end()) {
      ++it->second.second;
      domain_ = it->second.first;
    }
  }
  participant_ = dds_create_participant(dds_domainid_t(config.domain_id), nullptr, nullptr);
  if (participant_ < 0) {
    const std::string reason = dds_strretcode(participant_);
    participant_ = 0;
    release();
    throw Error(concat("DDS participant on domain ", config.domain_id, ": ", reason));
  }
}

DdsParticipant::~DdsParticipant() { release(); }

void DdsParticipant::release() {
  if (participant_ > 0) dds_delete(participant_);
  participant_ = 0;
  if (domain_ > 0) {
    DomainRegistry& registry = domainRegistry();
    std::lock_guard lock(registry.mutex);
    auto it = registry.domains.find(config_.domain_id);
    if (it != registry.domains.end() && --it->second.second == 0) {
      dds_delete(it->second.first);
      registry.domains.erase(it);
    }
    domain_ = 0;
  }
}

struct DdsCamera::Impl {
  Impl(double tolerance, std::size_t capacity) : pairer(tolerance, capacity) {}
  Entity color_reader, depth_reader, info_reader;
  Entity waitset;
  std::optional<CameraModelFromInfo> model;
  std::string frame_id;      ///< of the first usable CameraInfo
  std::string info_problem;  ///< why the first usable CameraInfo has not come yet
  cv::Mat map1, map2;        ///< rational_polynomial undistortion
  StampPairer pairer;
  std::deque<std::pair<double, std::pair<cv::Mat, cv::Mat>>> ready;  ///< stamp, colour, depth
};

namespace {

CameraInfoView viewOf(const sensor_msgs_msg_dds__CameraInfo_& m) {
  CameraInfoView v;
  v.stamp = stampOf(m.header_.stamp_);
  v.height = m.height_, v.width = m.width_;
  v.distortion_model = m.distortion_model_ ? m.distortion_model_ : "";
  v.d = {m.d_._buffer, m.d_._buffer ? m.d_._length : 0u};
  std::copy(m.k_, m.k_ + 9, v.k.begin());
  std::copy(m.r_, m.r_ + 9, v.r.begin());
  std::copy(m.p_, m.p_ + 12, v.p.begin());
  v.binning_x = m.binning_x_, v.binning_y = m.binning_y_;
  v.roi = {m.roi_.x_offset_, m.roi_.y_offset_, m.roi_.height_, m.roi_.width_};
  return v;
}

ImageView viewOf(const sensor_msgs_msg_dds__Image_& m) {
  ImageView v;
  v.stamp = stampOf(m.header_.stamp_);
  v.height = m.height_, v.width = m.width_;
  v.encoding = m.encoding_ ? m.encoding_ : "";
  v.is_bigendian = m.is_bigendian_;
  v.step = m.step_;
  v.data = {m.data_._buffer, m.data_._buffer ? m.data_._length : 0u};
  return v;
}

bool sameIntrinsics(const CameraIntrinsics& a, const CameraIntrinsics& b) {
  return a.width == b.width && a.height == b.height && a.fx == b.fx && a.fy == b.fy && a.cx == b.cx &&
         a.cy == b.cy && a.distortion == b.distortion;
}

}  // namespace

DdsCamera::DdsCamera(DdsParticipant& participant, DdsCameraConfig config) : config_(std::move(config)) {
  if (!(config_.pair_tolerance >= 0) || !std::isfinite(config_.pair_tolerance))
    throw InvalidArgument(concat("DdsCameraConfig.pair_tolerance: ", config_.pair_tolerance, " s"));
  if (!(config_.info_timeout > 0) || !std::isfinite(config_.info_timeout))
    throw InvalidArgument(concat("DdsCameraConfig.info_timeout: ", config_.info_timeout, " s must be > 0"));
  if (!std::isfinite(config_.time_offset))
    throw InvalidArgument(concat("DdsCameraConfig.time_offset: ", config_.time_offset));
  if (config_.queue < 1 || config_.queue > 100)
    throw InvalidArgument(concat("DdsCameraConfig.queue: ", config_.queue, " is not in 1..100"));
  impl_ = std::make_unique<Impl>(config_.pair_tolerance, std::size_t(config_.queue));
  const dds_entity_t p = participant.entity();
  const Qos qos(Qos::Profile::sensor_data, config_.queue);
  impl_->color_reader = makeReader(p, &sensor_msgs_msg_dds__Image__desc, config_.color_topic, qos,
                                   "DdsCameraConfig.color_topic");
  if (hasDepth())
    impl_->depth_reader = makeReader(p, &sensor_msgs_msg_dds__Image__desc, config_.depth_topic, qos,
                                     "DdsCameraConfig.depth_topic");
  impl_->info_reader = makeReader(p, &sensor_msgs_msg_dds__CameraInfo__desc, config_.info_topic, qos,
                                  "DdsCameraConfig.info_topic");
  impl_->waitset = Entity(check(dds_create_waitset(p), "DDS waitset"));
  for (const Entity* reader : {&impl_->color_reader, &impl_->depth_reader, &impl_->info_reader}) {
    if (reader->get() <= 0) continue;
    const dds_entity_t condition =
        check(dds_create_readcondition(reader->get(), DDS_ANY_STATE), "DDS condition");
    check(dds_waitset_attach(impl_->waitset.get(), condition, condition), "DDS waitset attach");
  }
  // The intrinsics come first: wait for a usable CameraInfo.
  const auto deadline =
      std::chrono::steady_clock::now() + std::chrono::duration<double>(config_.info_timeout);
  while (!impl_->model && !stop_.load() && std::chrono::steady_clock::now() < deadline) {
    dds_waitset_wait(impl_->waitset.get(), nullptr, 0, DDS_MSECS(50));
    takeInfos();
    if (!impl_->model && !impl_->info_problem.empty())
      throw InputError({ddsTopicName(config_.info_topic, "info_topic"), -1, ""}, impl_->info_problem);
  }
  if (!impl_->model)
    throw InputError({ddsTopicName(config_.info_topic, "info_topic"), -1, ""},
                     concat("no sensor_msgs/CameraInfo within ", shortNumber(config_.info_timeout),
                            " s (is the camera driver publishing on this domain?)"));
}

DdsCamera::~DdsCamera() = default;

CameraIntrinsics DdsCamera::intrinsics() const { return impl_->model->intrinsics; }

const std::string& DdsCamera::frameId() const { return impl_->frame_id; }

void DdsCamera::stop() {
  stop_.store(true);
  if (impl_ && impl_->waitset.get() > 0) dds_waitset_set_trigger(impl_->waitset.get(), true);
}

void DdsCamera::reject(const std::string& topic, const std::string& problem) {
  ++status_.malformed;
  status_.last_problem = concat(ddsTopicName(topic, "topic"), ": ", problem);
}

void DdsCamera::takeInfos() {
  Loan<sensor_msgs_msg_dds__CameraInfo_> loan(impl_->info_reader.get());
  for (int i = 0; i < loan.size(); ++i) {
    if (!loan.valid(i)) continue;
    CameraModelFromInfo model;
    const std::string problem = cameraModelFromInfo(viewOf(loan[i]), config_.rectified, model);
    if (!impl_->model) {
      if (!problem.empty()) {
        impl_->info_problem = problem;
        continue;
      }
      impl_->model = model;
      impl_->frame_id = loan[i].header_.frame_id_ ? loan[i].header_.frame_id_ : "";
      if (model.needs_undistortion) {
        const CameraIntrinsics& c = model.intrinsics;
        const cv::Matx33d K(c.fx, 0, c.cx, 0, c.fy, c.cy, 0, 0, 1);
        const cv::Mat D(1, 8, CV_64F, model.undistort_from.data());
        cv::initUndistortRectifyMap(K, D, cv::Matx33d::eye(), K, cv::Size(c.width, c.height), CV_16SC2,
                                    impl_->map1, impl_->map2);
      }
    } else if (!problem.empty() || !sameIntrinsics(model.intrinsics, impl_->model->intrinsics) ||
               model.undistort_from != impl_->model->undistort_from) {
      ++status_.info_changes;
      status_.last_problem =
          concat(ddsTopicName(config_.info_topic, "topic"), ": a camera info differs from the first",
                 problem.empty() ? "" : " (", problem, problem.empty() ? "" : ")", "; the first is kept");
    }
  }
}

void DdsCamera::takeImages(bool depth) {
  const std::string& topic = depth ? config_.depth_topic : config_.color_topic;
  Loan<sensor_msgs_msg_dds__Image_> loan((depth ? impl_->depth_reader : impl_->color_reader).get());
  const CameraIntrinsics& c = impl_->model->intrinsics;
  for (int i = 0; i < loan.size(); ++i) {
    if (!loan.valid(i)) continue;
    const ImageView view = viewOf(loan[i]);
    if (int(view.width) != c.width || int(view.height) != c.height) {
      reject(topic, concat("size ", view.width, "x", view.height, " is not the camera info's ", c.width, "x",
                           c.height, depth ? " (subscribe to depth registered to the colour camera)" : ""));
      continue;
    }
    cv::Mat image;
    if (std::string problem = depth ? decodeDepth(view, image) : decodeColor(view, image); !problem.empty()) {
      reject(topic, problem);
      continue;
    }
    if (impl_->model->needs_undistortion) {
      cv::Mat undistorted;
      cv::remap(image, undistorted, impl_->map1, impl_->map2, depth ? cv::INTER_NEAREST : cv::INTER_LINEAR);
      image = undistorted;
    }
    const double t = toSeconds(view.stamp) - config_.time_offset;
    if (!hasDepth()) {
      impl_->ready.push_back({t, {image, cv::Mat()}});
      while (impl_->ready.size() > std::size_t(config_.queue))
        impl_->ready.pop_front(), ++status_.color_unpaired;
    } else if (depth) {
      impl_->pairer.addDepth(t, std::move(image));
    } else {
      impl_->pairer.addColor(t, std::move(image));
    }
  }
}

bool DdsCamera::next(CameraFrame& frame) {
  while (!stop_.load()) {
    if (!impl_->ready.empty()) {
      auto& [t, images] = impl_->ready.front();
      auto rgbd = std::make_shared<RgbdFrame>();
      rgbd->time = t;
      rgbd->color = std::move(images.first);
      rgbd->depth = std::move(images.second);
      impl_->ready.pop_front();
      frame.rgbd = std::move(rgbd);
      frame.ground_truth.clear();
      ++status_.frames;
      return true;
    }
    dds_waitset_wait(impl_->waitset.get(), nullptr, 0, DDS_MSECS(100));
    takeInfos();
    takeImages(false);
    if (!hasDepth()) continue;
    takeImages(true);
    double t;
    cv::Mat color, depth;
    while (impl_->pairer.pop(t, color, depth))
      impl_->ready.push_back({t, {std::move(color), std::move(depth)}});
    const std::uint64_t color_lost = impl_->pairer.colorDropped(), depth_lost = impl_->pairer.depthDropped();
    if (color_lost > status_.color_unpaired || depth_lost > status_.depth_unpaired) {
      const bool colour = color_lost > status_.color_unpaired;
      status_.last_problem =
          concat(ddsTopicName(colour ? config_.color_topic : config_.depth_topic, "topic"), ": ",
                 colour ? color_lost - status_.color_unpaired : depth_lost - status_.depth_unpaired,
                 colour ? " colour image(s) had no depth image" : " depth image(s) had no colour image",
                 " within ", shortNumber(config_.pair_tolerance), " s");
      status_.color_unpaired = color_lost, status_.depth_unpaired = depth_lost;
    }
  }
  return false;
}

}  // namespace poseservo::ros2
