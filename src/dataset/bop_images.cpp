// BOP dataset folders and images: scene ids, file paths, depth and colour PNGs, checked before
// they are decoded.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>

#include <opencv2/imgcodecs.hpp>

#include "bop_detail.hpp"
#include "poseservo/core/error.hpp"
#include "poseservo/dataset/bop.hpp"

namespace poseservo::bop {

using bop_detail::fail;

namespace {
std::string imageName(int im_id) {
  char name[16];
  std::snprintf(name, sizeof name, "%06d", im_id);
  return name;
}
std::string maskName(int im_id, int instance) {
  char name[32];
  std::snprintf(name, sizeof name, "%06d_%06d", im_id, instance);
  return name;
}
}  // namespace

std::vector<int> listSceneIds(const std::string& root, const std::string& split) {
  const std::filesystem::path dir = std::filesystem::path(root) / split;
  std::error_code ec;
  if (!std::filesystem::is_directory(dir, ec))
    fail(dir.string(), {}, "no such folder (expected <dataset>/<split>)");
  std::vector<int> ids;
  for (const auto& entry : std::filesystem::directory_iterator(dir, ec)) {
    if (!entry.is_directory()) continue;
    const std::string name = entry.path().filename().string();
    const bool digits = !name.empty() && name.size() <= 9 &&
                        std::all_of(name.begin(), name.end(), [](char c) { return c >= '0' && c <= '9'; });
    if (!digits)
      fail(
          entry.path().string(), {},
          "not a scene folder (BOP names them by id: 000001, ...); move it away or choose scenes explicitly");
    ids.push_back(std::stoi(name));
  }
  if (ec) fail(dir.string(), {}, "cannot list the folder: " + ec.message());
  std::sort(ids.begin(), ids.end());
  return ids;
}

std::string ScenePaths::rgb(int im_id) const { return dir + "/rgb/" + imageName(im_id) + ".png"; }
std::string ScenePaths::depth(int im_id) const { return dir + "/depth/" + imageName(im_id) + ".png"; }
std::string ScenePaths::mask(int im_id, int instance) const {
  return dir + "/mask/" + maskName(im_id, instance) + ".png";
}
std::string ScenePaths::maskVisib(int im_id, int instance) const {
  return dir + "/mask_visib/" + maskName(im_id, instance) + ".png";
}

ScenePaths scenePaths(const std::string& root, const std::string& split, int scene_id) {
  return ScenePaths{root + "/" + split + "/" + imageName(scene_id)};
}

void writeDepthPng(const std::string& path, const cv::Mat& depth_m, double depth_scale) {
  require(depth_m.type() == CV_32F, "writeDepthPng: expected CV_32F metres");
  require(depth_scale > 0.0, "writeDepthPng: depth_scale must be positive");
  cv::Mat png(depth_m.size(), CV_16U);
  const double max_depth = 65535.0 * depth_scale / 1000.0;
  for (int y = 0; y < depth_m.rows; ++y)
    for (int x = 0; x < depth_m.cols; ++x) {
      const float z = depth_m.at<float>(y, x);
      if (!(z > 0.f)) {
        png.at<std::uint16_t>(y, x) = 0;
        continue;
      }
      require(double(z) <= max_depth, "writeDepthPng(", path, "): depth ", z, " m exceeds the 16-bit range ",
              max_depth, " m of depth_scale ", depth_scale);
      png.at<std::uint16_t>(y, x) = std::uint16_t(std::lround(1000.0 * double(z) / depth_scale));
    }
  if (!cv::imwrite(path, png)) fail(path, {}, "cannot write depth PNG");
}

namespace {
constexpr int kMaxImageSide = 16384;

std::string sizeText(cv::Size size) { return detail::concat(size.width, "x", size.height); }

// The PNG signature and IHDR chunk: the declared size, bit depth and colour type; false when the
// file does not start like a PNG.
bool pngHeader(const std::string& path, PngHeader& out) {
  std::ifstream in(path, std::ios::binary);
  if (!in) fail(path, {}, "cannot open the image");
  unsigned char b[26] = {};
  in.read(reinterpret_cast<char*>(b), sizeof b);
  static const unsigned char kSignature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  if (in.gcount() < 8 || std::memcmp(b, kSignature, 8) != 0) return false;
  if (in.gcount() < 26 || std::memcmp(b + 12, "IHDR", 4) != 0) fail(path, {}, "PNG without an IHDR chunk");
  auto be32 = [&](int at) {
    return (std::uint32_t(b[at]) << 24) | (std::uint32_t(b[at + 1]) << 16) | (std::uint32_t(b[at + 2]) << 8) |
           std::uint32_t(b[at + 3]);
  };
  const std::uint32_t width = be32(16), height = be32(20);
  if (width < 1 || height < 1 || width > kMaxImageSide || height > kMaxImageSide)
    fail(path, {},
         detail::concat("PNG declares ", width, "x", height, " pixels; each side must be in [1, ",
                        kMaxImageSide, "]"));
  out.size = cv::Size(int(width), int(height));
  out.bit_depth = b[24];
  out.color_type = b[25];
  return true;
}

void checkSize(const std::string& path, const char* what, cv::Size size, cv::Size expected,
               const char* whose) {
  if (!expected.empty() && size != expected)
    fail(path, {}, detail::concat(what, " is ", sizeText(size), ", ", whose, " says ", sizeText(expected)));
}
}  // namespace

cv::Mat readDepthPng(const std::string& path, double depth_scale, cv::Size expected) {
  if (!(depth_scale > 0) || !std::isfinite(depth_scale))
    throw InvalidArgument(
        detail::concat("readDepthPng(", path, "): depth_scale ", depth_scale, " is not positive"));
  // Checked before decoding: a hostile header cannot make the decoder allocate, and only PNG's
  // decoder sees the bytes (imread would pick any decoder by the file's signature).
  PngHeader header;
  if (!pngHeader(path, header)) fail(path, {}, "depth image is not a PNG file");
  if (header.bit_depth != 16 || header.color_type != 0)
    fail(path, {},
         detail::concat("depth image is not 16-bit grey (bit depth ", int(header.bit_depth), ", colour type ",
                        int(header.color_type), ")"));
  // `expected` is camera.json's size or, from readFrameImages, the colour image's.
  checkSize(path, "depth image", header.size, expected, "the caller (camera.json or the colour image)");
  const cv::Mat png = cv::imread(path, cv::IMREAD_ANYDEPTH);
  if (png.empty()) fail(path, {}, "cannot decode the depth image");
  if (png.type() != CV_16U) fail(path, {}, "depth image is not 16-bit");
  cv::Mat depth;
  png.convertTo(depth, CV_32F, depth_scale / 1000.0);
  return depth;
}

cv::Mat readColorImage(const std::string& path, cv::Size expected) {
  PngHeader header;
  if (pngHeader(path, header)) checkSize(path, "colour image", header.size, expected, "the camera");
  const cv::Mat color = cv::imread(path, cv::IMREAD_COLOR);
  if (color.empty()) fail(path, {}, "cannot read the colour image");
  checkSize(path, "colour image", color.size(), expected, "the camera");
  return color;
}

void readFrameImages(const ScenePaths& paths, const SceneCamera& cameras, int im_id, cv::Size expected,
                     cv::Mat& color, cv::Mat* depth) {
  const auto camera = cameras.find(im_id);
  if (camera == cameras.end())
    fail(paths.sceneCamera(), std::to_string(im_id),
         detail::concat("no entry for image ", im_id, " (its intrinsics and depth scale)"));
  color = readColorImage(paths.rgb(im_id), expected);
  if (depth) {
    const std::string path = paths.depth(im_id);
    *depth = readDepthPng(path, camera->second.depth_scale, color.size());
  }
}

}  // namespace poseservo::bop
