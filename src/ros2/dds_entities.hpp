#pragma once
// Private to src/ros2: Cyclone DDS entities owned RAII-style, the two QoS profiles of ROS 2, and
// the reading and writing of the generated message structs.
#include <sstream>
#include <string>

#include <dds/dds.h>

#include "poseservo/core/error.hpp"
#include "poseservo/ros2/messages.hpp"
#include "ros2_messages.h"

namespace poseservo::ros2::dds_detail {

/// Throws Error naming `what` when `ret` is a Cyclone error code.
inline dds_entity_t check(dds_entity_t ret, const std::string& what) {
  if (ret < 0) throw Error(what + ": " + dds_strretcode(ret));
  return ret;
}

/// Deletes a Cyclone entity (and its children) on destruction.
class Entity {
 public:
  Entity() = default;
  explicit Entity(dds_entity_t e) : e_(e) {}
  Entity(Entity&& o) noexcept : e_(o.e_) { o.e_ = 0; }
  Entity& operator=(Entity&& o) noexcept {
    if (this != &o) reset(), e_ = o.e_, o.e_ = 0;
    return *this;
  }
  ~Entity() { reset(); }
  void reset() {
    if (e_ > 0) dds_delete(e_);
    e_ = 0;
  }
  dds_entity_t get() const { return e_; }

 private:
  dds_entity_t e_ = 0;
};

/// ROS 2's QoS: rmw_qos_profile_sensor_data (best effort, keep last `depth`) or the default
/// (reliable, keep last 10); both volatile.
class Qos {
 public:
  enum class Profile { sensor_data, reliable };
  explicit Qos(Profile profile, int depth = 10) : qos_(dds_create_qos()) {
    dds_qset_durability(qos_, DDS_DURABILITY_VOLATILE);
    if (profile == Profile::sensor_data) {
      dds_qset_reliability(qos_, DDS_RELIABILITY_BEST_EFFORT, 0);
      dds_qset_history(qos_, DDS_HISTORY_KEEP_LAST, depth);
    } else {
      dds_qset_reliability(qos_, DDS_RELIABILITY_RELIABLE, DDS_SECS(1));
      dds_qset_history(qos_, DDS_HISTORY_KEEP_LAST, 10);
    }
  }
  Qos(const Qos&) = delete;
  Qos& operator=(const Qos&) = delete;
  ~Qos() { dds_delete_qos(qos_); }
  const dds_qos_t* get() const { return qos_; }

 private:
  dds_qos_t* qos_;
};

/// Short numbers in messages (0.005, not 0.0050000000000000001).
inline std::string shortNumber(double value) {
  std::ostringstream out;
  out << value;
  return out.str();
}

/// A topic and a writer or reader on it, created on `participant` with ROS 2's name for `ros_name`.
/// The QoS is the endpoint's; the topic keeps the default, so that every endpoint of this process
/// on that topic, whatever its QoS, shares it (Cyclone refuses a topic re-created with other QoS).
enum class Endpoint { writer, reader };
inline Entity makeEndpoint(Endpoint kind, dds_entity_t participant, const dds_topic_descriptor_t* type,
                           const std::string& ros_name, const Qos& qos, const std::string& what) {
  const std::string name = ddsTopicName(ros_name, what);
  const dds_entity_t topic =
      check(dds_create_topic(participant, type, name.c_str(), nullptr, nullptr), "DDS topic '" + name + "'");
  const dds_entity_t e = kind == Endpoint::writer ? dds_create_writer(participant, topic, qos.get(), nullptr)
                                                  : dds_create_reader(participant, topic, qos.get(), nullptr);
  return Entity(
      check(e, std::string(kind == Endpoint::writer ? "DDS writer" : "DDS reader") + " on '" + name + "'"));
}
inline Entity makeWriter(dds_entity_t participant, const dds_topic_descriptor_t* type,
                         const std::string& ros_name, const Qos& qos, const std::string& what) {
  return makeEndpoint(Endpoint::writer, participant, type, ros_name, qos, what);
}
inline Entity makeReader(dds_entity_t participant, const dds_topic_descriptor_t* type,
                         const std::string& ros_name, const Qos& qos, const std::string& what) {
  return makeEndpoint(Endpoint::reader, participant, type, ros_name, qos, what);
}

/// The samples a take() loaned, returned on destruction; only valid samples are visited.
template <class Message>
class Loan {
 public:
  static constexpr int capacity = 16;
  explicit Loan(dds_entity_t reader) : reader_(reader) {
    n_ = dds_take(reader_, samples_, infos_, capacity, capacity);
    if (n_ < 0) n_ = 0;
  }
  ~Loan() {
    if (n_ > 0) dds_return_loan(reader_, samples_, n_);
  }
  Loan(const Loan&) = delete;
  int size() const { return n_; }
  bool valid(int i) const { return infos_[i].valid_data; }
  const Message& operator[](int i) const { return *static_cast<const Message*>(samples_[i]); }

 private:
  dds_entity_t reader_;
  void* samples_[capacity] = {};
  dds_sample_info_t infos_[capacity];
  int n_ = 0;
};

inline Stamp stampOf(const builtin_interfaces_msg_dds__Time_& t) { return {t.sec_, t.nanosec_}; }
inline builtin_interfaces_msg_dds__Time_ timeOf(const Stamp& s) { return {s.sec, s.nanosec}; }
/// A string field of a message to be written: points into `s`, which must outlive the write.
inline char* field(const std::string& s) { return const_cast<char*>(s.c_str()); }

}  // namespace poseservo::ros2::dds_detail
