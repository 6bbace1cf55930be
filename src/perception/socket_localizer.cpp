#include "poseservo/perception/socket_localizer.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstring>

#include <nlohmann/json.hpp>

#include "poseservo/core/config.hpp"
#include "poseservo/core/error.hpp"

namespace poseservo {

using Clock = std::chrono::steady_clock;

namespace socket_protocol {
namespace {
constexpr char kMagic[4] = {'P', 'S', 'L', 'Z'};

int remainingMs(Clock::time_point deadline) {
  const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count();
  return int(std::max<long long>(0, left));
}

bool waitFor(int fd, short events, Clock::time_point deadline, std::string* error) {
  for (;;) {
    pollfd p{fd, events, 0};
    const int ready = ::poll(&p, 1, remainingMs(deadline));
    if (ready > 0) {
      if (p.revents & (POLLERR | POLLNVAL)) {
        if (error) *error = "socket error";
        return false;
      }
      return true;
    }
    if (ready == 0) {
      if (error) *error = "timed out";
      return false;
    }
    if (errno != EINTR) {
      if (error) *error = std::string("poll: ") + std::strerror(errno);
      return false;
    }
  }
}

bool sendAll(int fd, const char* data, std::size_t n, Clock::time_point deadline, std::string* error) {
  while (n > 0) {
    if (!waitFor(fd, POLLOUT, deadline, error)) return false;
    const ssize_t sent = ::send(fd, data, n, MSG_NOSIGNAL);
    if (sent < 0) {
      if (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR) continue;
      if (error) *error = std::string("send: ") + std::strerror(errno);
      return false;
    }
    data += sent, n -= std::size_t(sent);
  }
  return true;
}

bool receiveAll(int fd, char* data, std::size_t n, Clock::time_point deadline, std::string* error) {
  while (n > 0) {
    if (!waitFor(fd, POLLIN, deadline, error)) return false;
    const ssize_t got = ::recv(fd, data, n, 0);
    if (got == 0) {
      if (error) *error = "connection closed by the server";
      return false;
    }
    if (got < 0) {
      if (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR) continue;
      if (error) *error = std::string("recv: ") + std::strerror(errno);
      return false;
    }
    data += got, n -= std::size_t(got);
  }
  return true;
}
}  // namespace

bool send(int fd, const Message& message, Clock::time_point deadline, std::string* error) {
  char frame[kFrameHeaderBytes];
  const std::uint32_t version = kVersion, header_bytes = std::uint32_t(message.header.size());
  const std::uint64_t binary_bytes = message.binary.size();
  std::memcpy(frame, kMagic, 4);
  std::memcpy(frame + 4, &version, 4);
  std::memcpy(frame + 8, &header_bytes, 4);
  std::memcpy(frame + 12, &binary_bytes, 8);
  return sendAll(fd, frame, kFrameHeaderBytes, deadline, error) &&
         sendAll(fd, message.header.data(), message.header.size(), deadline, error) &&
         sendAll(fd, message.binary.data(), message.binary.size(), deadline, error);
}

bool decodeFrameHeader(const char* frame, std::uint64_t max_bytes, std::uint32_t& header_bytes,
                       std::uint64_t& binary_bytes, std::string* error) {
  std::uint32_t version = 0;
  std::memcpy(&version, frame + 4, 4);
  std::memcpy(&header_bytes, frame + 8, 4);
  std::memcpy(&binary_bytes, frame + 12, 8);
  if (std::memcmp(frame, kMagic, 4) != 0) {
    if (error) *error = "not a PSLZ message (bad magic)";
    return false;
  }
  if (version != kVersion) {
    if (error) *error = detail::concat("protocol version ", version, ", expected ", kVersion);
    return false;
  }
  // Compared without adding the two: a sum of lengths could wrap.
  if (binary_bytes > max_bytes || header_bytes > max_bytes - binary_bytes) {
    if (error)
      *error = detail::concat("message of ", header_bytes, " + ", binary_bytes,
                              " bytes is over the limit of ", max_bytes);
    return false;
  }
  return true;
}

bool receive(int fd, Message& message, Clock::time_point deadline, std::string* error,
             std::uint64_t max_bytes) {
  char frame[kFrameHeaderBytes];
  if (!receiveAll(fd, frame, kFrameHeaderBytes, deadline, error)) return false;
  std::uint32_t header_bytes = 0;
  std::uint64_t binary_bytes = 0;
  if (!decodeFrameHeader(frame, max_bytes, header_bytes, binary_bytes, error)) return false;
  message.header.resize(header_bytes);
  message.binary.resize(binary_bytes);
  return receiveAll(fd, message.header.data(), header_bytes, deadline, error) &&
         receiveAll(fd, message.binary.data(), binary_bytes, deadline, error);
}

namespace {
// A JSON array of `count` finite numbers under `key`.
bool finiteNumbers(const nlohmann::json& d, const char* key, std::size_t count, double* out) {
  if (!d.contains(key) || !d[key].is_array() || d[key].size() != count) return false;
  for (std::size_t i = 0; i < count; ++i) {
    if (!d[key][i].is_number()) return false;
    out[i] = d[key][i].get<double>();
    if (!std::isfinite(out[i])) return false;
  }
  return true;
}

// One entry of "detections"; false with `why` set when it is not usable.
bool decodeDetection(const nlohmann::json& d, const std::map<std::string, int>& object_ids, Detection& out,
                     std::string& why) {
  if (!d.is_object() || !d.contains("object") || !d["object"].is_string() ||
      !object_ids.count(d["object"].get<std::string>())) {
    why = "unknown or missing 'object'";
    return false;
  }
  double R[9], t[3], score = 1.0;
  if (!finiteNumbers(d, "R", 9, R) || !finiteNumbers(d, "t", 3, t)) {
    why = "'R' needs 9 and 't' 3 finite numbers";
    return false;
  }
  if (d.contains("score")) {
    if (!d["score"].is_number() || !std::isfinite(d["score"].get<double>())) {
      why = "'score' is not a finite number";
      return false;
    }
    score = d["score"].get<double>();
  }
  const Eigen::Matrix3d M = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(R);
  if ((M.transpose() * M - Eigen::Matrix3d::Identity()).norm() > 1e-3 || M.determinant() < 0) {
    why = "'R' is not a rotation";
    return false;
  }
  out = {object_ids.at(d["object"].get<std::string>()),
         SE3d(SO3d::projectFromMatrix(M), Eigen::Vector3d(t[0], t[1], t[2])), score};
  return true;
}
}  // namespace

DecodedAnswer decodeAnswer(const std::string& header, std::uint64_t request_id,
                           const std::map<std::string, int>& object_ids) {
  using nlohmann::json;
  DecodedAnswer answer;
  auto broken = [&](const std::string& why) {
    answer.status = SocketStatus::bad_answer;
    answer.error = why;
    answer.drop_connection = true;
    return answer;
  };
  json parsed;
  try {
    // Deep nesting is refused while parsing: printing or copying it would recurse per level.
    parsed = json::parse(header, [](int depth, json::parse_event_t, json&) {
      if (depth > 32) throw std::runtime_error("nested deeper than 32 levels");
      return true;
    });
  } catch (const std::exception& e) {
    return broken(std::string("answer header is not JSON: ") + e.what());
  }
  if (!parsed.is_object() || !parsed.contains("request_id") || !parsed["request_id"].is_number_unsigned() ||
      parsed["request_id"].get<std::uint64_t>() != request_id)
    return broken("answer has no or another request_id");
  if (parsed.contains("error")) {
    std::string text =
        parsed["error"].is_string() ? parsed["error"].get<std::string>() : parsed["error"].dump();
    if (text.size() > 200) text = text.substr(0, 197) + "...";  // a message, not a dump of the server
    answer.status = SocketStatus::server_error;
    answer.error = "server: " + text;
    return answer;
  }
  if (!parsed.contains("detections") || !parsed["detections"].is_array())
    return broken("answer has no 'detections' list");
  const json& list = parsed["detections"];
  for (std::size_t k = 0; k < list.size(); ++k) {
    Detection detection;
    std::string why;
    if (decodeDetection(list[k], object_ids, detection, why))
      answer.detections.push_back(detection);
    else
      answer.error += "detections[" + std::to_string(k) + "]: " + why + "; ";
  }
  answer.status = answer.error.empty() ? SocketStatus::ok : SocketStatus::bad_answer;
  return answer;
}
}  // namespace socket_protocol

void readConfig(ConfigMap& map, SocketLocalizerConfig& c) {
  map.field("host", c.host)
      .field("port", c.port, Range::closed(0, 65535))
      .field("unix_path", c.unix_path)
      .field("connect_timeout", c.connect_timeout, Range::positive(3600))
      .field("request_timeout", c.request_timeout, Range::positive(3600))
      .field("reconnect_interval", c.reconnect_interval, Range::closed(0, 3600))
      .field("send_color", c.send_color)
      .field("send_depth", c.send_depth);
  int max_mib = int(c.max_answer_bytes >> 20);
  map.field("max_answer_mib", max_mib, Range::closed(1, 4096));
  c.max_answer_bytes = std::uint64_t(max_mib) << 20;
}

const char* socketStatusName(SocketStatus status) {
  switch (status) {
    case SocketStatus::ok:
      return "ok";
    case SocketStatus::not_connected:
      return "not connected";
    case SocketStatus::timeout:
      return "timeout";
    case SocketStatus::connection_lost:
      return "connection lost";
    case SocketStatus::bad_answer:
      return "bad answer";
    case SocketStatus::server_error:
      return "server error";
  }
  return "?";
}

SocketLocalizer::SocketLocalizer(const SocketLocalizerConfig& config, const PinholeCamerad& camera,
                                 std::map<int, std::string> objects)
    : config_(config), camera_(camera), objects_(std::move(objects)) {
  require(!config_.unix_path.empty() || (config_.port > 0 && config_.port < 65536),
          "SocketLocalizerConfig: set unix_path or a port in [1, 65535], got port ", config_.port);
  require(config_.request_timeout > 0 && config_.connect_timeout > 0,
          "SocketLocalizerConfig: request_timeout and connect_timeout must be > 0");
  require(!objects_.empty(), "SocketLocalizer: no objects to ask for");
}

SocketLocalizer::~SocketLocalizer() { disconnect(); }

void SocketLocalizer::disconnect() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
}

bool SocketLocalizer::ensureConnected(std::string* error) {
  if (fd_ >= 0) return true;
  const auto now = Clock::now();
  if (connections_ > 0 || last_attempt_ != Clock::time_point{})
    if (now - last_attempt_ < std::chrono::duration<double>(config_.reconnect_interval)) {
      if (error) *error = "waiting before the next connection attempt";
      return false;
    }
  last_attempt_ = now;
  const auto deadline = now + std::chrono::duration_cast<Clock::duration>(
                                  std::chrono::duration<double>(config_.connect_timeout));
  sockaddr_storage address{};
  socklen_t length = 0;
  int family = AF_INET;
  if (!config_.unix_path.empty()) {
    auto* un = reinterpret_cast<sockaddr_un*>(&address);
    if (config_.unix_path.size() >= sizeof un->sun_path) {
      if (error) *error = "unix_path is too long";
      return false;
    }
    un->sun_family = AF_UNIX;
    std::strncpy(un->sun_path, config_.unix_path.c_str(), sizeof un->sun_path - 1);
    length = sizeof(sockaddr_un);
    family = AF_UNIX;
  } else {
    auto* in = reinterpret_cast<sockaddr_in*>(&address);
    in->sin_family = AF_INET;
    in->sin_port = htons(std::uint16_t(config_.port));
    if (::inet_pton(AF_INET, config_.host.c_str(), &in->sin_addr) != 1) {
      addrinfo hints{}, *found = nullptr;
      hints.ai_family = AF_INET;
      if (::getaddrinfo(config_.host.c_str(), nullptr, &hints, &found) != 0 || !found) {
        if (error) *error = "cannot resolve host '" + config_.host + "'";
        return false;
      }
      in->sin_addr = reinterpret_cast<sockaddr_in*>(found->ai_addr)->sin_addr;
      ::freeaddrinfo(found);
    }
    length = sizeof(sockaddr_in);
  }
  const int fd = ::socket(family, SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
  if (fd < 0) {
    if (error) *error = std::string("socket: ") + std::strerror(errno);
    return false;
  }
  if (family == AF_INET) {
    const int one = 1;
    ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
  }
  if (::connect(fd, reinterpret_cast<sockaddr*>(&address), length) != 0 && errno != EINPROGRESS) {
    if (error) *error = std::string("connect: ") + std::strerror(errno);
    ::close(fd);
    return false;
  }
  pollfd p{fd, POLLOUT, 0};
  int so_error = 0;
  socklen_t so_length = sizeof so_error;
  const int left = int(std::max<long long>(
      0, std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count()));
  if (::poll(&p, 1, left) <= 0 || ::getsockopt(fd, SOL_SOCKET, SO_ERROR, &so_error, &so_length) != 0 ||
      so_error) {
    if (error) *error = so_error ? std::string("connect: ") + std::strerror(so_error) : "connect timed out";
    ::close(fd);
    return false;
  }
  fd_ = fd;
  ++connections_;
  return true;
}

std::vector<Detection> SocketLocalizer::localize(const LocalizerInput& input) { return localize(input, {}); }

std::vector<Detection> SocketLocalizer::localize(const LocalizerInput& input,
                                                 const std::vector<LocalizerHint>& hints) {
  require(input.frame != nullptr, "SocketLocalizer::localize: no frame");
  const RgbdFrame& frame = *input.frame;
  checkFrame(frame, camera_, false, false, "SocketLocalizer: frame");
  std::lock_guard lock(mutex_);
  const auto start = Clock::now();
  const auto deadline = start + std::chrono::duration_cast<Clock::duration>(
                                    std::chrono::duration<double>(config_.request_timeout));
  std::vector<Detection> detections;
  auto fail = [&](SocketStatus status, const std::string& why, bool drop) {
    status_ = status;
    last_error_ = why;
    if (drop) disconnect();  // a late or broken answer must never be read as the next one's
    return std::vector<Detection>{};
  };
  std::string error;
  if (!ensureConnected(&error)) return fail(SocketStatus::not_connected, error, false);

  // The request: JSON header, colour then depth in the binary block.
  using nlohmann::json;
  const std::uint64_t id = next_request_++;
  json header = {{"type", "estimate"},
                 {"request_id", id},
                 {"frame_index", input.frame_index},
                 {"time", frame.time},
                 {"camera",
                  {{"width", camera_.width()},
                   {"height", camera_.height()},
                   {"fx", camera_.fx()},
                   {"fy", camera_.fy()},
                   {"cx", camera_.cx()},
                   {"cy", camera_.cy()}}}};
  json names = json::array();
  for (const auto& [obj_id, name] : objects_) names.push_back(name);
  header["objects"] = names;
  socket_protocol::Message request;
  auto attach = [&](const char* key, const cv::Mat& image, const char* format) {
    const cv::Mat dense = image.isContinuous() ? image : image.clone();
    header[key] = {
        {"offset", request.binary.size()}, {"bytes", dense.total() * dense.elemSize()}, {"format", format}};
    request.binary.append(reinterpret_cast<const char*>(dense.data), dense.total() * dense.elemSize());
  };
  if (config_.send_color && !frame.color.empty()) attach("color", frame.color, "bgr8");
  if (config_.send_depth && !frame.depth.empty()) attach("depth", frame.depth, "float32_m");
  json hint_list = json::array();
  for (const auto& h : hints) {
    const auto name = objects_.find(h.obj_id);
    if (name == objects_.end()) continue;
    json entry = {{"object", name->second}};
    if (h.box) entry["box"] = *h.box;
    if (h.X_CO && h.X_CO->allFinite()) {
      const Eigen::Matrix3d R = h.X_CO->rotationMatrix();
      entry["R"] = {R(0, 0), R(0, 1), R(0, 2), R(1, 0), R(1, 1), R(1, 2), R(2, 0), R(2, 1), R(2, 2)};
      entry["t"] = {h.X_CO->translation().x(), h.X_CO->translation().y(), h.X_CO->translation().z()};
    }
    hint_list.push_back(entry);
  }
  if (!hint_list.empty()) header["hints"] = hint_list;
  request.header = header.dump();
  if (!socket_protocol::send(fd_, request, deadline, &error))
    return fail(error == "timed out" ? SocketStatus::timeout : SocketStatus::connection_lost,
                "sending: " + error, true);

  socket_protocol::Message answer;
  if (!socket_protocol::receive(fd_, answer, deadline, &error, config_.max_answer_bytes)) {
    const bool timed_out = error == "timed out";
    const bool lost = error.rfind("connection", 0) == 0 || error.rfind("recv", 0) == 0;
    return fail(timed_out ? SocketStatus::timeout
                : lost    ? SocketStatus::connection_lost
                          : SocketStatus::bad_answer,
                "answer: " + error, true);
  }
  std::map<std::string, int> ids;
  for (const auto& [obj_id, name] : objects_) ids[name] = obj_id;
  socket_protocol::DecodedAnswer decoded = socket_protocol::decodeAnswer(answer.header, id, ids);
  if (decoded.drop_connection || decoded.status == SocketStatus::server_error)
    return fail(decoded.status, decoded.error, decoded.drop_connection);
  status_ = decoded.status;
  last_error_ = decoded.error;
  return decoded.detections;
}

SocketStatus SocketLocalizer::status() const {
  std::lock_guard lock(mutex_);
  return status_;
}
std::string SocketLocalizer::lastError() const {
  std::lock_guard lock(mutex_);
  return last_error_;
}
int SocketLocalizer::reconnects() const {
  std::lock_guard lock(mutex_);
  return std::max(0, connections_ - 1);
}

}  // namespace poseservo
