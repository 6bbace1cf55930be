// The PPF localizer's scene interpretation: the objects' verified candidates become detections,
// most confident first, with one surface given to one object.
#include <algorithm>
#include <limits>
#include <utility>
#include <vector>

#include "poseservo/perception/ppf_localizer.hpp"
#include "ppf_localizer_impl.hpp"

namespace poseservo {

namespace {
// The supported pixels of a detection and the radius about each that its surface claims: 1.5 x the
// median distance from a pixel to its nearest neighbour (the view's points are spread evenly over
// the visible surface, so the disks cover it, and a concave object's gaps stay free).
struct Claim {
  std::vector<cv::Point2f> pixels;
  float radius2 = 0;
  explicit Claim(std::vector<cv::Point2f> p) : pixels(std::move(p)) {
    if (pixels.size() < 2) return;
    std::vector<float> nearest;
    for (const cv::Point2f& a : pixels) {
      float best = std::numeric_limits<float>::max();
      for (const cv::Point2f& b : pixels)
        if (&a != &b) best = std::min(best, (a - b).dot(a - b));
      nearest.push_back(best);
    }
    std::nth_element(nearest.begin(), nearest.begin() + std::ptrdiff_t(nearest.size() / 2), nearest.end());
    radius2 = 2.25f * nearest[nearest.size() / 2];
  }
  // The fraction of `other`'s pixels on this claim.
  double covers(const Claim& other) const {
    if (other.pixels.empty()) return 0.0;
    const auto inside = std::count_if(other.pixels.begin(), other.pixels.end(), [&](const cv::Point2f& q) {
      return std::any_of(pixels.begin(), pixels.end(),
                         [&](const cv::Point2f& p) { return (p - q).dot(p - q) <= radius2; });
    });
    return double(inside) / double(other.pixels.size());
  }
};
}  // namespace

// Each object's candidates in their order (best first, the partial faces after a confident
// cluster), the objects interleaved most confident first: an object takes at most max_instances
// detections, none within nms_distance of another of its own, and none that explains the surface of
// a more confident detection of another object (max_shared_support).
std::vector<std::pair<std::size_t, Candidate>> PpfLocalizer::Impl::interpretScene(
    const std::vector<std::pair<std::size_t, std::vector<Candidate>>>& per_object,
    const cv::Mat& depth) const {
  struct Taken {
    std::size_t object;
    Candidate candidate;
    Claim claim;
  };
  std::vector<Taken> taken;
  std::vector<std::size_t> next(per_object.size(), 0);
  const auto head = [&](std::size_t k) -> const Candidate* {
    const auto& list = per_object[k].second;
    if (next[k] >= list.size() || list[next[k]].check.confidence < config.min_score) return nullptr;
    return &list[next[k]];
  };
  const bool exclusive = config.max_shared_support < 1;
  for (;;) {
    std::size_t best = per_object.size();
    const Candidate* best_head = nullptr;
    for (std::size_t k = 0; k < per_object.size(); ++k) {
      const Candidate* h = head(k);
      if (h && (!best_head || h->check.confidence > best_head->check.confidence)) best = k, best_head = h;
    }
    if (!best_head) break;
    const Candidate& c = *best_head;
    ++next[best];
    const std::size_t index = per_object[best].first;
    const Object& object = objects[index];
    int own = 0;
    bool duplicate = false;
    for (const Taken& t : taken)
      if (t.object == index) {
        ++own;
        duplicate = duplicate || (t.candidate.X_CO.translation() - c.X_CO.translation()).norm() <
                                     config.nms_distance * object.model->diameter();
      }
    if (own >= config.max_instances) {
      next[best] = per_object[best].second.size();  // this object is done
      continue;
    }
    if (duplicate) continue;
    Claim claim(exclusive ? supportedPixels(object, c.X_CO, depth) : std::vector<cv::Point2f>{});
    if (exclusive && std::any_of(taken.begin(), taken.end(), [&](const Taken& t) {
          return t.object != index && t.claim.covers(claim) > config.max_shared_support;
        }))
      continue;  // another object's detection already explains this surface
    taken.push_back({index, c, std::move(claim)});
  }
  // In the objects' order, as each object's detections were listed before.
  std::stable_sort(taken.begin(), taken.end(),
                   [](const Taken& x, const Taken& y) { return x.object < y.object; });
  std::vector<std::pair<std::size_t, Candidate>> out;
  for (Taken& t : taken) out.push_back({t.object, std::move(t.candidate)});
  return out;
}

}  // namespace poseservo
