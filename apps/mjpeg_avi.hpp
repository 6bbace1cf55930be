#pragma once
// A minimal Motion-JPEG AVI writer (RIFF AVI 1.0: one video stream, JPEG frames from OpenCV's
// imgcodecs, an idx1 index), so that the apps can write a video that every player opens without
// depending on OpenCV's videoio.
#include <cstdint>
#include <fstream>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "poseservo/core/error.hpp"

namespace poseservo::apps {

class MjpegAviWriter {
 public:
  MjpegAviWriter(const std::string& path, int width, int height, double fps, int quality = 85)
      : path_(path), width_(width), height_(height), fps_(fps), quality_(quality) {
    require(width > 0 && height > 0 && fps > 0, "MjpegAviWriter: width, height and fps must be > 0");
  }

  /// Adds a CV_8UC3 BGR frame of the writer's size.
  void add(const cv::Mat& bgr) {
    require(bgr.type() == CV_8UC3 && bgr.cols == width_ && bgr.rows == height_,
            "MjpegAviWriter::add: expected a ", width_, "x", height_, " CV_8UC3 image");
    std::vector<uchar> jpeg;
    if (!cv::imencode(".jpg", bgr, jpeg, {cv::IMWRITE_JPEG_QUALITY, quality_}))
      throw InputError({path_, -1, {}}, "JPEG encoding failed");
    if (jpeg.size() % 2) jpeg.push_back(0);  // RIFF chunks are word-aligned
    frames_.push_back(std::move(jpeg));
  }

  /// Writes the file; throws InputError if it cannot.
  void close() {
    std::uint32_t movi_size = 4;
    std::uint32_t largest = 0;
    for (const auto& f : frames_)
      movi_size += 8 + std::uint32_t(f.size()), largest = std::max(largest, std::uint32_t(f.size()));
    const std::uint32_t n = std::uint32_t(frames_.size());
    const std::uint32_t strl_size = 4 + (8 + 56) + (8 + 40);
    const std::uint32_t hdrl_size = 4 + (8 + 56) + (8 + strl_size);
    const std::uint32_t idx_size = 16 * n;
    const std::uint32_t riff_size = 4 + (8 + hdrl_size) + (8 + movi_size) + (8 + idx_size);
    out_.clear();
    tag("RIFF"), u32(riff_size), tag("AVI ");
    tag("LIST"), u32(hdrl_size), tag("hdrl");
    tag("avih"), u32(56);
    u32(std::uint32_t(1e6 / fps_)), u32(largest * std::uint32_t(fps_ + 1)), u32(0),
        u32(0x10);  // us/frame, rate, pad, HASINDEX
    u32(n), u32(0), u32(1), u32(largest), u32(std::uint32_t(width_)), u32(std::uint32_t(height_));
    u32(0), u32(0), u32(0), u32(0);
    tag("LIST"), u32(strl_size), tag("strl");
    tag("strh"), u32(56), tag("vids"), tag("MJPG"), u32(0), u16(0), u16(0), u32(0);
    u32(1000), u32(std::uint32_t(fps_ * 1000 + 0.5)), u32(0), u32(n), u32(largest), u32(0xFFFFFFFFu), u32(0);
    u16(0), u16(0), u16(std::uint16_t(width_)), u16(std::uint16_t(height_));
    tag("strf"), u32(40), u32(40), u32(std::uint32_t(width_)), u32(std::uint32_t(height_)), u16(1), u16(24);
    tag("MJPG"), u32(std::uint32_t(width_ * height_ * 3)), u32(0), u32(0), u32(0), u32(0);
    tag("LIST"), u32(movi_size), tag("movi");
    std::vector<std::uint32_t> offsets;
    std::uint32_t offset = 4;  // from the 'movi' tag
    for (const auto& f : frames_) {
      offsets.push_back(offset);
      tag("00dc"), u32(std::uint32_t(f.size()));
      out_.insert(out_.end(), f.begin(), f.end());
      offset += 8 + std::uint32_t(f.size());
    }
    tag("idx1"), u32(idx_size);
    for (std::size_t i = 0; i < frames_.size(); ++i)
      tag("00dc"), u32(0x10), u32(offsets[i]), u32(std::uint32_t(frames_[i].size()));  // AVIIF_KEYFRAME
    std::ofstream file(path_, std::ios::binary);
    file.write(reinterpret_cast<const char*>(out_.data()), std::streamsize(out_.size()));
    if (!file) throw InputError({path_, -1, {}}, "cannot write the video");
  }

  std::size_t frameCount() const { return frames_.size(); }

 private:
  void tag(const char* t) { out_.insert(out_.end(), t, t + 4); }
  void u32(std::uint32_t v) {
    for (int i = 0; i < 4; ++i) out_.push_back(std::uint8_t(v >> (8 * i)));
  }
  void u16(std::uint16_t v) {
    for (int i = 0; i < 2; ++i) out_.push_back(std::uint8_t(v >> (8 * i)));
  }
  std::string path_;
  int width_, height_;
  double fps_;
  int quality_;
  std::vector<std::vector<uchar>> frames_;
  std::vector<std::uint8_t> out_;
};

/// Writes `frames` (8-bit BGR, one size) as an MJPEG AVI at `fps`; nothing for no frames.
inline void writeMjpegAvi(const std::string& path, const std::vector<cv::Mat>& frames, double fps) {
  if (frames.empty()) return;
  MjpegAviWriter video(path, frames.front().cols, frames.front().rows, fps);
  for (const cv::Mat& frame : frames) video.add(frame);
  video.close();
}

}  // namespace poseservo::apps
