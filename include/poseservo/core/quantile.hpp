#pragma once
/// Order statistics for reports (medians, p90, p99 of timings and errors).
#include <algorithm>
#include <cmath>
#include <vector>

namespace poseservo {

/// The q-quantile (0 = min, 0.5 = median, 1 = max, nearest rank) of the finite values; NaN if none.
inline double quantile(std::vector<double> values, double q) {
  std::erase_if(values, [](double x) { return !std::isfinite(x); });
  if (values.empty()) return std::nan("");
  std::sort(values.begin(), values.end());
  return values[std::min(values.size() - 1, std::size_t(q * double(values.size() - 1) + 0.5))];
}

}  // namespace poseservo
