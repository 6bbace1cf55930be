// The out-of-process localizer plug-in against a small mock server on a local TCP port: a round
// trip with hints, and a server that hangs, dies, answers garbage or an error.
#include "poseservo/perception/socket_localizer.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <thread>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "poseservo/core/error.hpp"

namespace poseservo {
namespace {

using Clock = std::chrono::steady_clock;
using nlohmann::json;

enum class Behaviour {
  answer,
  hang,
  die,
  garbage_bytes,
  not_json,
  wrong_id,
  error,
  bad_pose,
  deep_json,
  huge_error
};

// Answers each request as `behaviour` says; remembers the last request header.
class MockServer {
 public:
  std::atomic<Behaviour> behaviour{Behaviour::answer};
  std::atomic<int> requests{0};

  MockServer() {
    listen_fd_ = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    sockaddr_in address{};
    address.sin_family = AF_INET;
    address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    address.sin_port = 0;  // any free port
    EXPECT_EQ(::bind(listen_fd_, reinterpret_cast<sockaddr*>(&address), sizeof address), 0);
    socklen_t length = sizeof address;
    ::getsockname(listen_fd_, reinterpret_cast<sockaddr*>(&address), &length);
    port_ = ntohs(address.sin_port);
    ::listen(listen_fd_, 4);
    thread_ = std::thread([this] { run(); });
  }
  ~MockServer() {
    stop_ = true;
    thread_.join();
    ::close(listen_fd_);
  }
  int port() const { return port_; }
  json lastRequest() {
    std::lock_guard lock(mutex_);
    return last_;
  }
  std::size_t lastBinaryBytes() {
    std::lock_guard lock(mutex_);
    return last_binary_;
  }

 private:
  void run() {
    while (!stop_) {
      pollfd p{listen_fd_, POLLIN, 0};
      if (::poll(&p, 1, 20) <= 0) continue;
      const int fd = ::accept(listen_fd_, nullptr, nullptr);
      if (fd < 0) continue;
      serve(fd);
      ::close(fd);
    }
  }
  void serve(int fd) {
    while (!stop_) {
      pollfd p{fd, POLLIN, 0};
      if (::poll(&p, 1, 20) <= 0) continue;
      socket_protocol::Message request;
      if (!socket_protocol::receive(fd, request, Clock::now() + std::chrono::seconds(2), nullptr)) return;
      ++requests;
      const json header = json::parse(request.header);
      {
        std::lock_guard lock(mutex_);
        last_ = header;
        last_binary_ = request.binary.size();
      }
      json answer = {{"request_id", header["request_id"]}};
      answer["detections"] = json::array({{{"object", "box"},
                                           {"R", {0, -1, 0, 1, 0, 0, 0, 0, 1}},
                                           {"t", {0.01, -0.02, 0.5}},
                                           {"score", 0.8}}});
      const auto deadline = Clock::now() + std::chrono::seconds(1);
      switch (behaviour.load()) {
        case Behaviour::answer:
          break;
        case Behaviour::hang:
          for (int i = 0; i < 60 && !stop_; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
          break;
        case Behaviour::die:
          return;
        case Behaviour::garbage_bytes: {
          const char junk[] = "HTTP/1.1 200 OK\r\n\r\nhello, this is not a frame at all";
          (void)!::send(fd, junk, sizeof junk, MSG_NOSIGNAL);
          return;
        }
        case Behaviour::not_json:
          socket_protocol::send(fd, {"{\"request_id\": 1, ", ""}, deadline, nullptr);
          continue;
        case Behaviour::wrong_id:
          answer["request_id"] = header["request_id"].get<std::uint64_t>() + 100;
          break;
        case Behaviour::error:
          answer = {{"request_id", header["request_id"]}, {"error", "CUDA out of memory"}};
          break;
        case Behaviour::deep_json: {  // an answer nested a million levels deep
          const std::string deep = "{\"request_id\": " + header["request_id"].dump() +
                                   ", \"error\": " + std::string(1000000, '[') + std::string(1000000, ']') +
                                   "}";
          socket_protocol::send(fd, {deep, ""}, deadline, nullptr);
          continue;
        }
        case Behaviour::huge_error:
          answer = {{"request_id", header["request_id"]}, {"error", std::string(100000, 'x')}};
          break;
        case Behaviour::bad_pose:
          answer["detections"].push_back(
              {{"object", "box"}, {"R", {1, 0, 0, 0, 1, 0, 0, 0, 2}}, {"t", {0, 0, 0.5}}});
          answer["detections"].push_back(
              {{"object", "toaster"}, {"R", {1, 0, 0, 0, 1, 0, 0, 0, 1}}, {"t", {0, 0, 1}}});
          break;
      }
      socket_protocol::send(fd, {answer.dump(), ""}, deadline, nullptr);
    }
  }

  int listen_fd_ = -1, port_ = 0;
  std::atomic<bool> stop_{false};
  std::thread thread_;
  std::mutex mutex_;
  json last_;
  std::size_t last_binary_ = 0;
};

struct Fixture : ::testing::Test {
  MockServer server;
  PinholeCamerad camera{CameraIntrinsics{64, 48, 60, 60, 31.5, 23.5, {}}};
  LocalizerInput input;
  SocketLocalizerConfig config;
  Fixture() {
    auto frame = std::make_shared<RgbdFrame>();
    frame->time = 1.25;
    frame->color = cv::Mat(48, 64, CV_8UC3, cv::Scalar(10, 20, 30));
    frame->depth = cv::Mat(48, 64, CV_32F, cv::Scalar(0.7));
    input.frame = frame;
    input.frame_index = 42;
    config.port = server.port();
    config.request_timeout = 0.2;
    config.reconnect_interval = 0.05;
  }
};

TEST_F(Fixture, RoundTripCarriesTheFrameHintsAndReturnsPoses) {
  SocketLocalizer localizer(config, camera, {{3, "box"}, {5, "can"}});
  LocalizerHint hint;
  hint.obj_id = 5;
  hint.box = std::array<int, 4>{4, 5, 20, 10};
  hint.X_CO = SE3d::fromTranslation({0, 0, 0.6});
  const auto detections = localizer.localize(input, {hint});
  ASSERT_EQ(localizer.status(), SocketStatus::ok) << localizer.lastError();
  ASSERT_EQ(detections.size(), 1u);
  EXPECT_EQ(detections[0].obj_id, 3);
  EXPECT_NEAR(detections[0].score, 0.8, 1e-12);
  EXPECT_TRUE(detections[0].X_CO.translation().isApprox(Eigen::Vector3d(0.01, -0.02, 0.5)));
  EXPECT_TRUE(detections[0].X_CO.rotationMatrix().isApprox(SO3d::rotZ(M_PI / 2).matrix(), 1e-9));
  const json request = server.lastRequest();
  EXPECT_EQ(request["type"], "estimate");
  EXPECT_EQ(request["frame_index"], 42);
  EXPECT_EQ(request["camera"]["width"], 64);
  EXPECT_EQ(request["objects"], json::array({"box", "can"}));
  EXPECT_EQ(request["color"]["bytes"], 64 * 48 * 3);
  EXPECT_EQ(request["depth"]["offset"], 64 * 48 * 3);
  EXPECT_EQ(request["depth"]["bytes"], 64 * 48 * 4);
  EXPECT_EQ(server.lastBinaryBytes(), std::size_t(64 * 48 * 7));
  EXPECT_EQ(request["hints"][0]["object"], "can");
  EXPECT_EQ(request["hints"][0]["box"], json::array({4, 5, 20, 10}));
  EXPECT_DOUBLE_EQ(request["hints"][0]["t"][2].get<double>(), 0.6);
  EXPECT_EQ(localizer.reconnects(), 0);
  // The next request reuses the connection.
  localizer.localize(input);
  EXPECT_EQ(localizer.reconnects(), 0);
  EXPECT_EQ(server.requests.load(), 2);
}

TEST_F(Fixture, AHangingServerTimesOutAndTheNextRequestReconnects) {
  SocketLocalizer localizer(config, camera, {{3, "box"}});
  server.behaviour = Behaviour::hang;
  const auto start = Clock::now();
  EXPECT_TRUE(localizer.localize(input).empty());
  const double waited = std::chrono::duration<double>(Clock::now() - start).count();
  EXPECT_EQ(localizer.status(), SocketStatus::timeout) << localizer.lastError();
  EXPECT_GE(waited, 0.19);
  EXPECT_LT(waited, 0.5);  // the budget, not the server (0.6 s), decides
  server.behaviour = Behaviour::answer;
  std::this_thread::sleep_for(std::chrono::milliseconds(700));  // the mock finishes its hang
  EXPECT_EQ(localizer.localize(input).size(), 1u) << localizer.lastError();
  EXPECT_EQ(localizer.reconnects(), 1);
}

TEST_F(Fixture, ADyingServerIsReconnectedAfterTheInterval) {
  config.reconnect_interval = 0.3;
  SocketLocalizer localizer(config, camera, {{3, "box"}});
  server.behaviour = Behaviour::die;
  EXPECT_TRUE(localizer.localize(input).empty());
  EXPECT_EQ(localizer.status(), SocketStatus::connection_lost) << localizer.lastError();
  server.behaviour = Behaviour::answer;
  EXPECT_TRUE(localizer.localize(input).empty());  // too soon: waits reconnect_interval
  EXPECT_EQ(localizer.status(), SocketStatus::not_connected);
  std::this_thread::sleep_for(std::chrono::milliseconds(320));
  EXPECT_EQ(localizer.localize(input).size(), 1u) << localizer.lastError();
  EXPECT_EQ(localizer.reconnects(), 1);
}

TEST_F(Fixture, GarbageAnswersAreRejectedWithAReason) {
  SocketLocalizer localizer(config, camera, {{3, "box"}});
  const std::pair<Behaviour, const char*> cases[] = {{Behaviour::garbage_bytes, "magic"},
                                                     {Behaviour::not_json, "not JSON"},
                                                     {Behaviour::wrong_id, "request_id"}};
  for (const auto& [behaviour, reason] : cases) {
    server.behaviour = behaviour;
    std::this_thread::sleep_for(std::chrono::milliseconds(60));
    EXPECT_TRUE(localizer.localize(input).empty());
    EXPECT_EQ(localizer.status(), SocketStatus::bad_answer) << reason;
    EXPECT_NE(localizer.lastError().find(reason), std::string::npos) << localizer.lastError();
  }
  server.behaviour = Behaviour::error;
  std::this_thread::sleep_for(std::chrono::milliseconds(60));
  EXPECT_TRUE(localizer.localize(input).empty());
  EXPECT_EQ(localizer.status(), SocketStatus::server_error);
  EXPECT_NE(localizer.lastError().find("CUDA out of memory"), std::string::npos);
  // A server's error text is cut to a line; JSON nested past 32 levels is refused, not recursed into.
  server.behaviour = Behaviour::huge_error;
  std::this_thread::sleep_for(std::chrono::milliseconds(60));
  EXPECT_TRUE(localizer.localize(input).empty());
  EXPECT_EQ(localizer.status(), SocketStatus::server_error);
  EXPECT_LT(localizer.lastError().size(), 300u);
  server.behaviour = Behaviour::deep_json;
  std::this_thread::sleep_for(std::chrono::milliseconds(60));
  EXPECT_TRUE(localizer.localize(input).empty());
  EXPECT_EQ(localizer.status(), SocketStatus::bad_answer);
  EXPECT_NE(localizer.lastError().find("nested deeper than 32"), std::string::npos) << localizer.lastError();
  // Bad entries are dropped one by one; the good one stays.
  server.behaviour = Behaviour::bad_pose;
  const auto detections = localizer.localize(input);
  EXPECT_EQ(detections.size(), 1u);
  EXPECT_EQ(localizer.status(), SocketStatus::bad_answer);
  EXPECT_NE(localizer.lastError().find("detections[1]: 'R' is not a rotation"), std::string::npos)
      << localizer.lastError();
  EXPECT_NE(localizer.lastError().find("detections[2]: unknown"), std::string::npos) << localizer.lastError();
}

TEST(SocketLocalizer, NoServerMeansNoDetectionAndBadSetupIsAnError) {
  SocketLocalizerConfig config;
  config.port = 1;  // nothing listens there
  const PinholeCamerad camera(CameraIntrinsics{64, 48, 60, 60, 31.5, 23.5, {}});
  SocketLocalizer localizer(config, camera, {{1, "box"}});
  LocalizerInput input;
  input.frame = std::make_shared<RgbdFrame>(RgbdFrame{0, cv::Mat(48, 64, CV_8UC3), cv::Mat(48, 64, CV_32F)});
  EXPECT_TRUE(localizer.localize(input).empty());
  EXPECT_EQ(localizer.status(), SocketStatus::not_connected);
  EXPECT_NE(localizer.lastError().find("connect"), std::string::npos) << localizer.lastError();
  input.frame = std::make_shared<RgbdFrame>(RgbdFrame{0, cv::Mat(10, 10, CV_8UC3), {}});
  EXPECT_THROW(localizer.localize(input), InvalidArgument);  // the frame does not match the camera
  SocketLocalizerConfig no_port;
  EXPECT_THROW(SocketLocalizer(no_port, camera, {{1, "box"}}), InvalidArgument);
  EXPECT_THROW(SocketLocalizer(config, camera, {}), InvalidArgument);
}

static_assert(LocalizerLike<SocketLocalizer>);

}  // namespace
}  // namespace poseservo
