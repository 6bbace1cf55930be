#pragma once
/// Out-of-process localizer plug-in: a learned estimator (CosyPose, MegaPose, FoundationPose...)
/// runs as a server in its own process and answers requests over a TCP or Unix-domain socket.
/// The protocol (docs/LOCALIZER.md) frames one JSON header and one binary block per message:
///
///     "PSLZ" | u32 version (1) | u32 header bytes | u64 binary bytes | JSON header | binary
///
/// (little endian). A request carries the frame (BGR8 colour, float32 depth in metres), the
/// intrinsics, the object names, and optional boxes and initial poses; the answer lists
/// (object, R, t, score). The client enforces a time budget per request, drops the connection
/// after a timeout or a malformed answer (so a late answer is never taken for the next one), and
/// reconnects on the next call. Failures give "no detection" and a status, never a crash.
#include <chrono>
#include <cstdint>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "poseservo/core/camera.hpp"
#include "poseservo/perception/localizer.hpp"

namespace poseservo {

class ConfigMap;

/// What happened to the last request.
enum class SocketStatus { ok, not_connected, timeout, connection_lost, bad_answer, server_error };
const char* socketStatusName(SocketStatus status);

namespace socket_protocol {
constexpr std::uint32_t kVersion = 1;
/// A frame: "PSLZ", version (u32), JSON header bytes (u32), binary bytes (u64), little endian.
constexpr std::size_t kFrameHeaderBytes = 20;
/// One framed message: the JSON header text and the binary block it refers to by offsets.
struct Message {
  std::string header;  ///< JSON
  std::string binary;
};
/// Writes a message to a connected socket, waiting at most until `deadline`. False on timeout or error.
bool send(int fd, const Message& message, std::chrono::steady_clock::time_point deadline, std::string* error);
/// Reads one message; false on timeout, a closed connection, a bad frame or a block over `max_bytes`.
bool receive(int fd, Message& message, std::chrono::steady_clock::time_point deadline, std::string* error,
             std::uint64_t max_bytes = 256ull << 20);
/// Checks the kFrameHeaderBytes at `frame` (magic, version, header + binary at most `max_bytes`,
/// without overflow) and gives the two lengths; false with `error` set otherwise.
bool decodeFrameHeader(const char* frame, std::uint64_t max_bytes, std::uint32_t& header_bytes,
                       std::uint64_t& binary_bytes, std::string* error);

/// An answer's JSON header, decoded. `drop_connection`: the answer is unusable as a whole (not
/// JSON, nested deeper than 32, another request_id, no detections list), so the stream is
/// out of step. Entries of "detections" that are unusable are left out and named in `error`
/// (status bad_answer); a server's "error" text is cut to 200 characters (status server_error).
struct DecodedAnswer {
  SocketStatus status = SocketStatus::ok;
  std::string error;
  bool drop_connection = false;
  std::vector<Detection> detections;
};
/// Never throws on any text; `object_ids` maps the server's names to this process's object ids.
DecodedAnswer decodeAnswer(const std::string& header, std::uint64_t request_id,
                           const std::map<std::string, int>& object_ids);
}  // namespace socket_protocol

/// readConfig keys = field names.
struct SocketLocalizerConfig {
  std::string host = "127.0.0.1";  ///< TCP server (used when unix_path is empty)
  int port = 0;
  std::string unix_path{};          ///< Unix-domain socket path; takes precedence over host / port
  double connect_timeout = 1.0;     ///< s
  double request_timeout = 2.0;     ///< s, whole request: send, server time, answer
  double reconnect_interval = 0.5;  ///< s, at least this long between connection attempts
  bool send_color = true;
  bool send_depth = true;
  std::uint64_t max_answer_bytes = 16ull << 20;
};
void readConfig(ConfigMap& map, SocketLocalizerConfig& config);

class SocketLocalizer : public Localizer {
 public:
  /// `objects` maps the object ids of this process to the names the server knows.
  SocketLocalizer(const SocketLocalizerConfig& config, const PinholeCamerad& camera,
                  std::map<int, std::string> objects);
  ~SocketLocalizer() override;
  SocketLocalizer(const SocketLocalizer&) = delete;
  SocketLocalizer& operator=(const SocketLocalizer&) = delete;

  /// Never throws for server trouble: returns no detection and sets status() / lastError().
  /// Throws InvalidArgument for a frame that does not match the camera.
  std::vector<Detection> localize(const LocalizerInput& input) override;
  std::vector<Detection> localize(const LocalizerInput& input, const std::vector<LocalizerHint>& hints);

  SocketStatus status() const;
  std::string lastError() const;
  int reconnects() const;  ///< connections made after the first

 private:
  bool ensureConnected(std::string* error);
  void disconnect();

  SocketLocalizerConfig config_;
  PinholeCamerad camera_;
  std::map<int, std::string> objects_;
  mutable std::mutex mutex_;  // one request at a time; guards everything below
  int fd_ = -1;
  std::uint64_t next_request_ = 1;
  int connections_ = 0;
  std::chrono::steady_clock::time_point last_attempt_{};
  SocketStatus status_ = SocketStatus::not_connected;
  std::string last_error_;
};

}  // namespace poseservo
