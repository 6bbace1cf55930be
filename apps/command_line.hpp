#pragma once
// Small command-line helpers shared by the apps.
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

/// "FROM,TO" as two numbers, or InvalidArgument naming the option.
inline std::pair<double, double> parseRange(const std::string& option, const std::string& text) {
  const auto parts = splitList(text);
  if (parts.size() != 2) throw InvalidArgument("option " + option + ": expected FROM,TO, got '" + text + "'");
  return {parseNumber<double>(option, parts[0]), parseNumber<double>(option, parts[1])};
}

}  // namespace poseservo::apps
