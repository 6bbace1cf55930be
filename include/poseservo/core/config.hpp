#pragma once
/// Config structs are plain structs with defaults ({}), read from YAML by one function per
/// struct whose keys are the field names:
///
///   struct TrackerConfig { double learning_rate = 1.3; int iterations = 4; };
///   void readConfig(ConfigMap& map, TrackerConfig& c) {
///     map.field("learning_rate", c.learning_rate).field("iterations", c.iterations);
///   }
///   auto config = loadConfig<TrackerConfig>("tracker.yaml");
///
/// A missing key keeps its default; an unknown key, a wrong type, a non-finite number, a value
/// outside the field's Range (field(key, value, Range::positive())) or a YAML syntax error throws
/// InputError naming the file, the line and the dotted key path. Files over 1 MiB and YAML nested
/// deeper than 32 levels are refused before they are read.
/// Nested structs are fields too: field("tracker", c.tracker) calls readConfig for them.

#include <array>
#include <cstdint>
#include <limits>
#include <memory>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

#include <Eigen/Core>

#include "poseservo/core/error.hpp"

namespace poseservo {

class ConfigMap;

/// The values a numeric field may take: [lo, hi], or (lo, hi] with open_lo. Lists are checked
/// element by element.
struct Range {
  double lo = -std::numeric_limits<double>::infinity();
  double hi = std::numeric_limits<double>::infinity();
  bool open_lo = false;

  static constexpr Range closed(double lo, double hi) { return {lo, hi, false}; }
  /// (0, hi]: steps, rates, periods, lengths.
  static constexpr Range positive(double hi = std::numeric_limits<double>::infinity()) {
    return {0, hi, true};
  }
  /// [lo, inf): counts.
  static constexpr Range atLeast(double lo) { return {lo, std::numeric_limits<double>::infinity(), false}; }
  /// [0, 1]: fractions, scores, probabilities.
  static constexpr Range unit() { return {0, 1, false}; }
  bool contains(double value) const { return (open_lo ? value > lo : value >= lo) && value <= hi; }
  std::string describe() const;
};

template <class T>
concept ConfigStruct = requires(ConfigMap& map, T& value) {
  readConfig(map, value);
};

/// A YAML mapping being read; records which keys were read so that finish() can report the rest.
class ConfigMap {
 public:
  /// Parses a YAML file whose top level is a mapping (an empty file counts as an empty mapping).
  static ConfigMap fromFile(const std::string& path);
  /// Parses YAML text; `source` names it in error messages.
  static ConfigMap fromString(const std::string& yaml, const std::string& source = "<string>");

  ConfigMap(ConfigMap&&) noexcept;
  ConfigMap& operator=(ConfigMap&&) noexcept;
  ~ConfigMap();

  /// Reads key into `value` if present (keeps the default otherwise).
  template <class T>
  ConfigMap& field(std::string_view key, T& value);
  /// Like field() for a number or a list of numbers that must lie in `range`.
  template <class T>
  ConfigMap& field(std::string_view key, T& value, const Range& range);
  /// Like field() but a missing key is an error.
  template <class T>
  ConfigMap& required(std::string_view key, T& value);

  bool has(std::string_view key) const;
  /// Notes `key` as one this map's reader knows (for finish()'s message) and returns has(key).
  bool expect(std::string_view key);
  /// Throws InputError listing every key that no field() call read.
  void finish() const;

  /// Where `key` is (or where this map is, for an empty key).
  SourceLocation location(std::string_view key = {}) const;
  /// Throws InputError at `key` unless `value` lies in `range`.
  void checkRange(std::string_view key, double value, const Range& range) const;
  /// Throws InputError at `key` with `message`.
  [[noreturn]] void fail(std::string_view key, const std::string& message) const;

  /// The sub-mapping at `key` (marks it read). Throws if it is not a mapping.
  ConfigMap child(std::string_view key) const;

  struct Impl;
  const Impl& impl() const { return *impl_; }

 private:
  explicit ConfigMap(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// Scalar and list readers (one per supported type); mark the key as read.
void readValue(const ConfigMap& map, std::string_view key, double& out);
void readValue(const ConfigMap& map, std::string_view key, float& out);
void readValue(const ConfigMap& map, std::string_view key, int& out);
void readValue(const ConfigMap& map, std::string_view key, std::int64_t& out);
void readValue(const ConfigMap& map, std::string_view key, bool& out);
void readValue(const ConfigMap& map, std::string_view key, std::string& out);
void readValue(const ConfigMap& map, std::string_view key, std::vector<double>& out);
void readValue(const ConfigMap& map, std::string_view key, std::vector<int>& out);
void readValue(const ConfigMap& map, std::string_view key, std::vector<std::string>& out);

/// Fixed-size numeric lists: the YAML sequence must have exactly N numbers.
template <std::size_t N>
void readValue(const ConfigMap& map, std::string_view key, std::array<double, N>& out) {
  std::vector<double> values;
  readValue(map, key, values);
  if (values.size() != N)
    map.fail(key, detail::concat("expected a list of ", N, " numbers, got ", values.size()));
  for (std::size_t i = 0; i < N; ++i) out[i] = values[i];
}
template <int N>
void readValue(const ConfigMap& map, std::string_view key, Eigen::Matrix<double, N, 1>& out) {
  std::vector<double> values;
  readValue(map, key, values);
  if (N != Eigen::Dynamic && values.size() != std::size_t(N))
    map.fail(key, detail::concat("expected a list of ", N, " numbers, got ", values.size()));
  out = Eigen::Map<const Eigen::VectorXd>(values.data(), Eigen::Index(values.size()));
}

template <class T>
ConfigMap& ConfigMap::field(std::string_view key, T& value) {
  if (!expect(key)) return *this;
  if constexpr (ConfigStruct<T>) {
    ConfigMap sub = child(key);
    readConfig(sub, value);
    sub.finish();
  } else {
    readValue(*this, key, value);
  }
  return *this;
}

template <class T>
ConfigMap& ConfigMap::field(std::string_view key, T& value, const Range& range) {
  if (!field(key, value).has(key)) return *this;
  if constexpr (std::is_arithmetic_v<T>) {
    checkRange(key, double(value), range);
  } else {
    for (decltype(value.size()) i = 0; i < value.size(); ++i)
      checkRange(detail::concat(key, "[", i, "]"), double(value[i]), range);
  }
  return *this;
}

template <class T>
ConfigMap& ConfigMap::required(std::string_view key, T& value) {
  if (!expect(key)) fail(key, "required key is missing");
  return field(key, value);
}

/// Reads a whole config struct from a YAML file, rejecting unknown keys.
template <ConfigStruct T>
T loadConfig(const std::string& path) {
  ConfigMap root = ConfigMap::fromFile(path);
  T config{};
  readConfig(root, config);
  root.finish();
  return config;
}

/// Same from YAML text.
template <ConfigStruct T>
T loadConfigFromString(const std::string& yaml, const std::string& source = "<string>") {
  ConfigMap root = ConfigMap::fromString(yaml, source);
  T config{};
  readConfig(root, config);
  root.finish();
  return config;
}

}  // namespace poseservo
