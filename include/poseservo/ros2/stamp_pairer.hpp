#pragma once
/// Pairs colour and depth images that arrive on separate topics by their capture stamps, as
/// message_filters' ApproximateTime does for two streams of one camera: a colour image and a depth
/// image pair when their stamps differ by at most `tolerance`; each stream is assumed to arrive
/// in stamp order. An image that can no longer find a partner (the other stream has moved past
/// its stamp + tolerance, or its queue is full) is dropped and counted.
#include <cstddef>
#include <cstdint>
#include <deque>

#include <opencv2/core.hpp>

namespace poseservo::ros2 {

class StampPairer {
 public:
  /// `tolerance` s >= 0, `capacity` >= 1 images held per stream. Throws InvalidArgument otherwise.
  StampPairer(double tolerance, std::size_t capacity);

  void addColor(double stamp, cv::Mat color);
  void addDepth(double stamp, cv::Mat depth);

  /// The oldest pair, if any: true and the colour's stamp, the two images. Images older than the
  /// pair's on either stream are dropped (they had no partner).
  bool pop(double& stamp, cv::Mat& color, cv::Mat& depth);

  std::uint64_t colorDropped() const { return color_dropped_; }
  std::uint64_t depthDropped() const { return depth_dropped_; }
  std::size_t pendingColor() const { return color_.size(); }
  std::size_t pendingDepth() const { return depth_.size(); }

 private:
  struct Pending {
    double stamp;
    cv::Mat image;
  };
  void dropHopeless();

  double tolerance_;
  std::size_t capacity_;
  std::deque<Pending> color_, depth_;
  std::uint64_t color_dropped_ = 0, depth_dropped_ = 0;
};

}  // namespace poseservo::ros2
