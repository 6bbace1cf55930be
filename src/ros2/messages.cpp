#include "poseservo/ros2/messages.hpp"

#include <bit>
#include <cmath>
#include <cstring>
#include <limits>

#include <opencv2/imgproc.hpp>

#include "poseservo/core/error.hpp"

namespace poseservo::ros2 {

using detail::concat;

std::string ddsTopicName(std::string_view ros_name, std::string_view what) {
  std::string_view name = ros_name;
  if (!name.empty() && name.front() == '/') name.remove_prefix(1);
  auto bad = [&](const char* why) {
    return InvalidArgument(
        concat(what, ": '", std::string(ros_name), "' is not a ROS 2 topic name (", why, ")"));
  };
  if (name.empty()) throw bad("empty");
  if (name.back() == '/') throw bad("ends with '/'");
  bool token_start = true;
  for (const char ch : name) {
    if (ch == '/') {
      if (token_start) throw bad("empty token");
      token_start = true;
      continue;
    }
    const bool letter = (ch >= 'a' && ch <= 'z') || (ch >= 'A' && ch <= 'Z');
    const bool digit = ch >= '0' && ch <= '9';
    if (!letter && !digit && ch != '_') throw bad("only letters, digits, '_' and '/'");
    if (token_start && digit) throw bad("a token starts with a digit");
    token_start = false;
  }
  return "rt/" + std::string(name);
}

// Divides by 1e9 (exact in binary) so that a time exact in both forms (k / 32 s) round-trips exactly.
double toSeconds(const Stamp& stamp) { return double(stamp.sec) + double(stamp.nanosec) / 1e9; }

Stamp toStamp(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0 || seconds >= 2147483648.0)
    throw InvalidArgument(concat("ROS time stamp: ", seconds, " s is not in [0, 2^31) s"));
  Stamp stamp;
  stamp.sec = std::int32_t(std::floor(seconds));
  const double ns = std::round((seconds - double(stamp.sec)) * 1e9);
  if (ns >= 1e9) {
    ++stamp.sec;
    stamp.nanosec = 0;
  } else {
    stamp.nanosec = std::uint32_t(ns);
  }
  return stamp;
}

int bytesPerPixel(std::string_view encoding) {
  if (encoding == "rgb8" || encoding == "bgr8") return 3;
  if (encoding == "rgba8" || encoding == "bgra8") return 4;
  if (encoding == "mono8") return 1;
  if (encoding == "16UC1") return 2;
  if (encoding == "32FC1") return 4;
  return 0;
}

namespace {

// The largest image side accepted, checked before anything is allocated (as for BOP's PNGs).
constexpr std::uint32_t kMaxImageSide = 16384;

bool isDepthEncoding(std::string_view e) { return e == "16UC1" || e == "32FC1"; }

}  // namespace

std::string checkImage(const ImageView& image, bool depth) {
  const std::string encoding(image.encoding);
  const int bytes = bytesPerPixel(image.encoding);
  if (bytes == 0)
    return concat("encoding '", encoding,
                  "' is not one poseservo reads (colour: rgb8, bgr8, rgba8, bgra8, mono8; ",
                  "depth: 16UC1 in mm, 32FC1 in m)");
  if (depth != isDepthEncoding(image.encoding))
    return concat("encoding '", encoding, "' is not a ", depth ? "depth (16UC1, 32FC1)" : "colour",
                  " encoding");
  if (image.width == 0 || image.height == 0)
    return concat("size ", image.width, "x", image.height, " is empty");
  if (image.width > kMaxImageSide || image.height > kMaxImageSide)
    return concat("size ", image.width, "x", image.height, " is larger than ", kMaxImageSide,
                  " pixels a side");
  if (image.is_bigendian > 1) return concat("is_bigendian ", int(image.is_bigendian), " is not 0 or 1");
  const std::uint64_t row = std::uint64_t(image.width) * std::uint64_t(bytes);
  if (image.step < row)
    return concat("step ", image.step, " is less than width ", image.width, " x ", bytes, " bytes = ", row);
  const std::uint64_t need = std::uint64_t(image.step) * image.height;
  if (image.data.size() != need)
    return concat("data holds ", image.data.size(), " bytes, step ", image.step, " x height ", image.height,
                  " = ", need);
  return "";
}

namespace {

// One pixel value stored in the given byte order, in host order.
template <class T>
T readValue(const std::uint8_t* p, bool big_endian) {
  T value;
  std::memcpy(&value, p, sizeof(T));
  if (big_endian != (std::endian::native == std::endian::big)) {
    if constexpr (sizeof(T) == 2) {
      std::uint16_t u;
      std::memcpy(&u, &value, 2);
      u = std::uint16_t((u >> 8) | (u << 8));
      std::memcpy(&value, &u, 2);
    } else {
      std::uint32_t u;
      std::memcpy(&u, &value, 4);
      u = __builtin_bswap32(u);
      std::memcpy(&value, &u, 4);
    }
  }
  return value;
}

}  // namespace

std::string decodeColor(const ImageView& image, cv::Mat& bgr) {
  if (std::string problem = checkImage(image, false); !problem.empty()) return problem;
  const int bytes = bytesPerPixel(image.encoding);
  const int type = bytes == 1 ? CV_8UC1 : bytes == 3 ? CV_8UC3 : CV_8UC4;
  const cv::Mat wrapped(int(image.height), int(image.width), type,
                        const_cast<std::uint8_t*>(image.data.data()), image.step);
  if (image.encoding == "bgr8") {
    wrapped.copyTo(bgr);
  } else if (image.encoding == "rgb8") {
    cv::cvtColor(wrapped, bgr, cv::COLOR_RGB2BGR);
  } else if (image.encoding == "rgba8") {
    cv::cvtColor(wrapped, bgr, cv::COLOR_RGBA2BGR);
  } else if (image.encoding == "bgra8") {
    cv::cvtColor(wrapped, bgr, cv::COLOR_BGRA2BGR);
  } else {
    cv::cvtColor(wrapped, bgr, cv::COLOR_GRAY2BGR);
  }
  return "";
}

std::string decodeDepth(const ImageView& image, cv::Mat& depth_m) {
  if (std::string problem = checkImage(image, true); !problem.empty()) return problem;
  depth_m.create(int(image.height), int(image.width), CV_32FC1);
  const bool big = image.is_bigendian == 1;
  const bool millimetres = image.encoding != "32FC1";
  for (int v = 0; v < depth_m.rows; ++v) {
    const std::uint8_t* row = image.data.data() + std::size_t(v) * image.step;
    float* out = depth_m.ptr<float>(v);
    if (millimetres) {
      for (int u = 0; u < depth_m.cols; ++u)
        out[u] = 1e-3f * float(readValue<std::uint16_t>(row + 2 * u, big));
    } else if (big == (std::endian::native == std::endian::big)) {
      std::memcpy(out, row, std::size_t(depth_m.cols) * 4);  // bit for bit
    } else {
      for (int u = 0; u < depth_m.cols; ++u) out[u] = readValue<float>(row + 4 * u, big);
    }
  }
  return "";
}

ImageView viewOf(const cv::Mat& image, const Stamp& stamp) {
  if (!image.isContinuous() || image.empty())
    throw InvalidArgument("ros2::viewOf: the image is empty or not continuous");
  ImageView view;
  view.stamp = stamp;
  view.height = std::uint32_t(image.rows);
  view.width = std::uint32_t(image.cols);
  view.is_bigendian = std::endian::native == std::endian::big ? 1 : 0;
  view.step = std::uint32_t(image.step[0]);
  if (image.type() == CV_8UC3) {
    view.encoding = "bgr8";
  } else if (image.type() == CV_32FC1) {
    view.encoding = "32FC1";
  } else if (image.type() == CV_16UC1) {
    view.encoding = "16UC1";
  } else {
    throw InvalidArgument(
        concat("ros2::viewOf: OpenCV type ", image.type(), " is not CV_8UC3, CV_32FC1 or CV_16UC1"));
  }
  view.data = {image.data, image.step[0] * std::size_t(image.rows)};
  return view;
}

cv::Mat depthToMillimetres(const cv::Mat& depth_m) {
  if (depth_m.type() != CV_32FC1)
    throw InvalidArgument("ros2::depthToMillimetres: depth must be CV_32FC1 metres");
  cv::Mat mm(depth_m.size(), CV_16UC1);
  for (int v = 0; v < depth_m.rows; ++v) {
    const float* in = depth_m.ptr<float>(v);
    std::uint16_t* out = mm.ptr<std::uint16_t>(v);
    for (int u = 0; u < depth_m.cols; ++u) {
      const float m = in[u] * 1000.0f;
      out[u] = (std::isfinite(m) && m > 0 && m <= 65535.0f) ? std::uint16_t(std::lround(m)) : 0;
    }
  }
  return mm;
}

namespace {

std::string checkFiniteK(const std::array<double, 9>& k) {
  for (int i = 0; i < 9; ++i)
    if (!std::isfinite(k[i])) return concat("K[", i, "] = ", k[i], " is not finite");
  if (!(k[0] > 0) || !(k[4] > 0))
    return concat("K has fx = ", k[0], ", fy = ", k[4], ": focal lengths must be > 0");
  return "";
}

}  // namespace

std::string cameraModelFromInfo(const CameraInfoView& info, bool rectified, CameraModelFromInfo& model) {
  if (info.width == 0 || info.height == 0 || info.width > kMaxImageSide || info.height > kMaxImageSide)
    return concat("size ", info.width, "x", info.height, " is empty or larger than ", kMaxImageSide,
                  " pixels a side");
  if (info.binning_x > 1 || info.binning_y > 1)
    return concat("binning ", info.binning_x, "x", info.binning_y,
                  " is not supported (publish unbinned images)");
  if (info.roi[2] != 0 || info.roi[3] != 0)
    if (info.roi[0] != 0 || info.roi[1] != 0 || info.roi[2] != info.height || info.roi[3] != info.width)
      return concat("roi ", info.roi[3], "x", info.roi[2], " at (", info.roi[0], ", ", info.roi[1],
                    ") is not supported (publish the full image)");
  CameraModelFromInfo out;
  out.intrinsics.width = int(info.width);
  out.intrinsics.height = int(info.height);
  if (rectified) {
    for (int i = 0; i < 12; ++i)
      if (!std::isfinite(info.p[i])) return concat("P[", i, "] = ", info.p[i], " is not finite");
    if (!(info.p[0] > 0) || !(info.p[5] > 0))
      return concat("P has fx = ", info.p[0], ", fy = ", info.p[5], ": focal lengths must be > 0");
    out.intrinsics.fx = info.p[0], out.intrinsics.cx = info.p[2];
    out.intrinsics.fy = info.p[5], out.intrinsics.cy = info.p[6];
    model = out;
    return "";
  }
  if (std::string problem = checkFiniteK(info.k); !problem.empty()) return problem;
  out.intrinsics.fx = info.k[0], out.intrinsics.cx = info.k[2];
  out.intrinsics.fy = info.k[4], out.intrinsics.cy = info.k[5];
  for (std::size_t i = 0; i < info.d.size(); ++i)
    if (!std::isfinite(info.d[i])) return concat("D[", i, "] = ", info.d[i], " is not finite");
  const std::string name(info.distortion_model);
  if ((name.empty() || name == "none") && info.d.empty()) {
    model = out;
    return "";
  }
  if (name == "plumb_bob") {
    if (info.d.size() != 5) return concat("plumb_bob has ", info.d.size(), " coefficients in D, not 5");
    for (int i = 0; i < 5; ++i) out.intrinsics.distortion[i] = info.d[i];
  } else if (name == "rational_polynomial") {
    if (info.d.size() != 8)
      return concat("rational_polynomial has ", info.d.size(), " coefficients in D, not 8");
    if (info.d[5] == 0 && info.d[6] == 0 && info.d[7] == 0) {
      for (int i = 0; i < 5; ++i) out.intrinsics.distortion[i] = info.d[i];
    } else {
      for (int i = 0; i < 8; ++i) out.undistort_from[i] = info.d[i];
      out.needs_undistortion = true;
    }
  } else {
    return concat("distortion_model '", name, "' is not plumb_bob, rational_polynomial or none");
  }
  model = out;
  return "";
}

CameraInfoData cameraInfoOf(const CameraIntrinsics& c) {
  CameraInfoData info;
  info.k = {c.fx, 0, c.cx, 0, c.fy, c.cy, 0, 0, 1};
  info.r = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  info.p = {c.fx, 0, c.cx, 0, 0, c.fy, c.cy, 0, 0, 0, 1, 0};
  info.d = c.distortion;
  return info;
}

PoseFields poseFields(const SE3d& X_AB) {
  PoseFields f;
  const Eigen::Quaterniond q = Eigen::Quaterniond(X_AB.rotation().matrix()).normalized();
  const Eigen::Vector3d& t = X_AB.translation();
  f.position = {t.x(), t.y(), t.z()};
  f.orientation = {q.x(), q.y(), q.z(), q.w()};
  return f;
}

SE3d poseFromFields(const PoseFields& f) {
  for (int i = 0; i < 3; ++i)
    if (!std::isfinite(f.position[i]))
      throw InvalidArgument(concat("pose: position[", i, "] = ", f.position[i]));
  for (int i = 0; i < 4; ++i)
    if (!std::isfinite(f.orientation[i]))
      throw InvalidArgument(concat("pose: orientation[", i, "] = ", f.orientation[i]));
  const Eigen::Quaterniond q(f.orientation[3], f.orientation[0], f.orientation[1], f.orientation[2]);
  if (std::abs(q.norm() - 1.0) > 1e-3)
    throw InvalidArgument(concat("pose: the orientation quaternion has norm ", q.norm(), ", not 1"));
  return SE3d(SO3d::fromMatrix(q.normalized().toRotationMatrix(), 1e-9),
              Eigen::Vector3d(f.position[0], f.position[1], f.position[2]));
}

}  // namespace poseservo::ros2
