#include "poseservo/ros2/stamp_pairer.hpp"

#include <cmath>

#include "poseservo/core/error.hpp"

namespace poseservo::ros2 {

StampPairer::StampPairer(double tolerance, std::size_t capacity)
    : tolerance_(tolerance), capacity_(capacity) {
  if (!std::isfinite(tolerance) || tolerance < 0)
    throw InvalidArgument(detail::concat("StampPairer: tolerance ", tolerance, " s must be finite and >= 0"));
  if (capacity == 0) throw InvalidArgument("StampPairer: capacity must be >= 1");
}

void StampPairer::addColor(double stamp, cv::Mat color) {
  color_.push_back({stamp, std::move(color)});
  dropHopeless();
}

void StampPairer::addDepth(double stamp, cv::Mat depth) {
  depth_.push_back({stamp, std::move(depth)});
  dropHopeless();
}

void StampPairer::dropHopeless() {
  // An image whose stamp + tolerance is before the other stream's newest stamp, with no partner
  // in that stream's queue, never gets one (streams arrive in order); so does the oldest of a
  // full queue.
  auto has_partner = [this](const Pending& p, const std::deque<Pending>& other) {
    for (const Pending& o : other)
      if (std::abs(o.stamp - p.stamp) <= tolerance_) return true;
    return false;
  };
  auto prune = [&](std::deque<Pending>& queue, const std::deque<Pending>& other, std::uint64_t& dropped) {
    while (!queue.empty()) {
      const Pending& front = queue.front();
      const bool overtaken = !other.empty() && other.back().stamp > front.stamp + tolerance_;
      if ((overtaken && !has_partner(front, other)) || queue.size() > capacity_) {
        queue.pop_front();
        ++dropped;
      } else {
        break;
      }
    }
  };
  prune(color_, depth_, color_dropped_);
  prune(depth_, color_, depth_dropped_);
}

bool StampPairer::pop(double& stamp, cv::Mat& color, cv::Mat& depth) {
  for (std::size_t c = 0; c < color_.size(); ++c) {
    std::size_t best = depth_.size();
    double best_gap = tolerance_;
    for (std::size_t d = 0; d < depth_.size(); ++d) {
      const double gap = std::abs(depth_[d].stamp - color_[c].stamp);
      if (gap <= best_gap) best = d, best_gap = gap;
    }
    if (best == depth_.size()) continue;
    stamp = color_[c].stamp;
    color = std::move(color_[c].image);
    depth = std::move(depth_[best].image);
    color_dropped_ += c;
    depth_dropped_ += best;
    color_.erase(color_.begin(), color_.begin() + std::ptrdiff_t(c + 1));
    depth_.erase(depth_.begin(), depth_.begin() + std::ptrdiff_t(best + 1));
    return true;
  }
  return false;
}

}  // namespace poseservo::ros2
