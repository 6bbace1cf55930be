#pragma once
// Small command-line helpers shared by the apps.
#include <algorithm>
#include <cmath>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "poseservo/core/error.hpp"

namespace poseservo::apps {

/// "a,b,,c" -> {"a", "b", "c"}.
inline std::vector<std::string> splitList(const std::string& text) {
  std::vector<std::string> items;
  std::stringstream in(text);
  for (std::string item; std::getline(in, item, ',');)
    if (!item.empty()) items.push_back(item);
  return items;
}

/// The whole of `text` as a number, or InvalidArgument naming the option.
template <class T>
T parseNumber(const std::string& option, const std::string& text) {
  std::istringstream in(text);
  T value{};
  if (!(in >> value) || !in.eof())
    throw InvalidArgument("option " + option + ": expected a number, got '" + text + "'");
  return value;
}

/// The q-quantile (0 = min, 0.5 = median, 1 = max, nearest rank) of the finite values; NaN if none.
inline double percentile(std::vector<double> values, double q) {
  std::erase_if(values, [](double x) { return !std::isfinite(x); });
  if (values.empty()) return std::nan("");
  std::sort(values.begin(), values.end());
  return values[std::min(values.size() - 1, std::size_t(q * double(values.size() - 1) + 0.5))];
}

/// "FROM,TO" as two numbers, or InvalidArgument naming the option.
inline std::pair<double, double> parseRange(const std::string& option, const std::string& text) {
  const auto parts = splitList(text);
  if (parts.size() != 2) throw InvalidArgument("option " + option + ": expected FROM,TO, got '" + text + "'");
  return {parseNumber<double>(option, parts[0]), parseNumber<double>(option, parts[1])};
}

}  // namespace poseservo::apps
