// libFuzzer target: ROS 2 image and camera-info messages as they come off the wire, whatever a
// driver (or an attacker on the network) sends. The input's first 32 bytes are the fields
// (width, height, step, is_bigendian, which encoding, colour or depth; a camera info's sizes,
// model, D length, binning and roi) and the rest the pixel data and D. Decoding must return an
// image of the announced size or a problem string, never crash, read out of bounds or allocate
// before the sizes are checked.
#include <cstring>
#include <vector>

#include "fuzz_input.hpp"
#include "poseservo/ros2/messages.hpp"

namespace {

template <class T>
T take(const std::uint8_t*& p, const std::uint8_t* end) {
  T value{};
  if (std::size_t(end - p) >= sizeof(T)) std::memcpy(&value, p, sizeof(T)), p += sizeof(T);
  return value;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace poseservo;
  using namespace poseservo::ros2;
  static const char* encodings[] = {"rgb8",  "bgr8",  "rgba8",  "bgra8", "mono8",
                                    "16UC1", "32FC1", "yuv422", ""};
  static const char* models[] = {"plumb_bob", "rational_polynomial", "none", "", "equidistant"};
  const std::uint8_t* p = data;
  const std::uint8_t* end = data + size;
  ImageView image;
  image.width = take<std::uint16_t>(p, end) % 20000u;  // up to past the 16384 limit
  image.height = take<std::uint16_t>(p, end) % 20000u;
  image.step = take<std::uint32_t>(p, end);
  image.is_bigendian = take<std::uint8_t>(p, end) % 3u;
  image.encoding = encodings[take<std::uint8_t>(p, end) % 9u];
  const bool depth = take<std::uint8_t>(p, end) & 1u;
  CameraInfoView info;
  info.width = take<std::uint16_t>(p, end);
  info.height = take<std::uint16_t>(p, end);
  info.distortion_model = models[take<std::uint8_t>(p, end) % 5u];
  const std::size_t d_count = take<std::uint8_t>(p, end) % 10u;
  info.binning_x = take<std::uint8_t>(p, end) % 3u;
  info.roi[3] = take<std::uint8_t>(p, end) % 2u ? info.width : 0u;
  info.roi[2] = info.roi[3] ? info.height : 0u;
  const bool rectified = take<std::uint8_t>(p, end) & 1u;
  std::vector<double> d;
  for (std::size_t i = 0; i < d_count; ++i) d.push_back(take<double>(p, end));
  for (double& k : info.k) k = double(take<std::int16_t>(p, end));
  for (double& q : info.p) q = double(take<std::int16_t>(p, end));
  info.d = d;
  image.data = {p, std::size_t(end - p)};

  cv::Mat out;
  const std::string problem = depth ? decodeDepth(image, out) : decodeColor(image, out);
  if (problem.empty()) {
    if (out.cols != int(image.width) || out.rows != int(image.height) ||
        out.type() != (depth ? CV_32FC1 : CV_8UC3))
      fuzz::finding("a decoded image is not of the announced size and type");
  }
  CameraModelFromInfo model;
  if (cameraModelFromInfo(info, rectified, model).empty()) {
    if (model.intrinsics.width != int(info.width) || !(model.intrinsics.fx > 0) || !(model.intrinsics.fy > 0))
      fuzz::finding("an accepted camera info gives a camera without size or focal length");
    fuzz::expectCleanOutcome([&] { (void)PinholeCamerad(model.intrinsics); }, "");
  }
  return 0;
}
