#include "poseservo/core/config.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <set>
#include <sstream>

#include <yaml-cpp/yaml.h>

namespace poseservo {

struct ConfigMap::Impl {
  YAML::Node node;                        // a mapping (or null for an empty document)
  std::string source;                     // file name
  std::string prefix;                     // dotted path of this map, "" at the top
  mutable std::set<std::string> visited;  // keys read so far
  std::set<std::string> known;            // keys the reader asked for, present or not

  std::string path(std::string_view key) const {
    if (prefix.empty()) return std::string(key);
    if (key.empty()) return prefix;
    return prefix + "." + std::string(key);
  }
  YAML::Node lookup(std::string_view key) const {
    visited.insert(std::string(key));
    return node[std::string(key)];
  }
};

namespace {

int lineOf(const YAML::Node& node) {
  const YAML::Mark mark = node.Mark();
  return mark.line >= 0 ? mark.line + 1 : -1;
}

ConfigMap::Impl makeRoot(const YAML::Node& document, const std::string& source) {
  if (document.IsNull() || !document.IsDefined())
    return {YAML::Node(YAML::NodeType::Map), source, {}, {}, {}};
  if (!document.IsMap()) {
    throw InputError({source, lineOf(document), {}},
                     "top level of a config file must be a mapping (key: value lines)");
  }
  return {document, source, {}, {}, {}};
}

std::string describe(const YAML::Node& node) {
  if (node.IsScalar()) return "'" + node.Scalar() + "'";
  if (node.IsSequence()) return "a list";
  if (node.IsMap()) return "a mapping";
  return "nothing";
}

template <class T>
T scalarAs(const ConfigMap& map, std::string_view key, const YAML::Node& node, const char* expected) {
  if (!node.IsScalar()) map.fail(key, std::string("expected ") + expected + ", got " + describe(node));
  try {
    return node.as<T>();
  } catch (const YAML::Exception&) {
    map.fail(key, std::string("expected ") + expected + ", got " + describe(node));
  }
}

double finiteNumber(const ConfigMap& map, std::string_view key, const YAML::Node& node) {
  const auto value = scalarAs<double>(map, key, node, "a number");
  if (!std::isfinite(value)) map.fail(key, "expected a finite number, got " + describe(node));
  return value;
}

template <class T, class Convert>
void readList(const ConfigMap& map, std::string_view key, std::vector<T>& out, Convert convert) {
  const YAML::Node node = map.impl().lookup(key);
  if (!node.IsSequence()) map.fail(key, "expected a list, got " + describe(node));
  std::vector<T> values;
  values.reserve(node.size());
  for (std::size_t i = 0; i < node.size(); ++i) {
    values.push_back(convert(map, detail::concat(key, "[", i, "]"), node[i]));
  }
  out = std::move(values);
}

constexpr std::size_t kMaxConfigBytes = 1 << 20;
constexpr int kMaxConfigDepth = 32;

/// The first line at which flow brackets ([ {) or block indentation (in steps of one column)
/// exceed `max_depth`, or 0. Conservative: quoted text is skipped, comments end a line.
int lineNestedDeeperThan(const std::string& yaml, int max_depth) {
  int line = 1, flow = 0, column = 0;
  bool at_line_start = true, in_comment = false;
  char quote = 0;
  for (const char ch : yaml) {
    if (ch == '\n') {
      ++line, column = 0, at_line_start = true, in_comment = false;
      continue;
    }
    if (in_comment) continue;
    if (at_line_start && (ch == ' ' || ch == '-')) {
      // Indentation: ~2 columns a level; a list dash opens one more.
      if (++column > 2 * max_depth + 2) return line;
      continue;
    }
    at_line_start = false;
    if (quote) {
      if (ch == quote) quote = 0;
    } else if (ch == '#') {
      in_comment = true;
    } else if (ch == '"' || ch == '\'') {
      quote = ch;
    } else if (ch == '[' || ch == '{') {
      if (++flow > max_depth) return line;
    } else if (ch == ']' || ch == '}') {
      flow = std::max(0, flow - 1);
    }
  }
  return 0;
}

}  // namespace

std::string Range::describe() const {
  const bool no_hi = std::isinf(hi);
  if (no_hi) return detail::concat(open_lo ? "> " : ">= ", lo);
  return detail::concat("in ", open_lo ? "(" : "[", lo, ", ", hi, "]");
}

void ConfigMap::checkRange(std::string_view key, double value, const Range& range) const {
  if (!range.contains(value))
    fail(key, detail::concat("expected a number ", range.describe(), ", got ", value));
}

ConfigMap::ConfigMap(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
ConfigMap::ConfigMap(ConfigMap&&) noexcept = default;
ConfigMap& ConfigMap::operator=(ConfigMap&&) noexcept = default;
ConfigMap::~ConfigMap() = default;

ConfigMap ConfigMap::fromString(const std::string& yaml, const std::string& source) {
  // Configs are a few kilobytes; a larger or deeper document is a mistake (or an attack on the
  // parser's memory and stack), refused before yaml-cpp builds it.
  if (yaml.size() > kMaxConfigBytes)
    throw InputError({source, -1, {}}, detail::concat("config of ", yaml.size(), " bytes: at most ",
                                                      kMaxConfigBytes, " are read"));
  if (const int line = lineNestedDeeperThan(yaml, kMaxConfigDepth); line > 0)
    throw InputError({source, line, {}},
                     detail::concat("YAML nested deeper than ", kMaxConfigDepth, " levels"));
  YAML::Node document;
  try {
    document = YAML::Load(yaml);
  } catch (const YAML::ParserException& e) {
    throw InputError({source, e.mark.line >= 0 ? e.mark.line + 1 : -1, {}}, "YAML syntax error: " + e.msg);
  }
  return ConfigMap(std::make_unique<Impl>(makeRoot(document, source)));
}

ConfigMap ConfigMap::fromFile(const std::string& path) {
  std::ifstream file(path);
  if (!file) throw InputError({path, -1, {}}, "cannot open config file");
  std::stringstream text;
  text << file.rdbuf();
  return fromString(text.str(), path);
}

bool ConfigMap::has(std::string_view key) const {
  const YAML::Node node = impl_->node;  // operator[] on a const node does not insert
  return node[std::string(key)].IsDefined();
}

bool ConfigMap::expect(std::string_view key) {
  impl_->known.insert(std::string(key));
  return has(key);
}

SourceLocation ConfigMap::location(std::string_view key) const {
  const YAML::Node node = impl_->node;
  const YAML::Node at = key.empty() ? node : node[std::string(key)];
  return {impl_->source, at.IsDefined() ? lineOf(at) : lineOf(node), impl_->path(key)};
}

void ConfigMap::fail(std::string_view key, const std::string& message) const {
  // List elements come as "key[i]": locate the list itself.
  const auto bracket = key.find('[');
  SourceLocation where = location(key.substr(0, bracket));
  where.field = impl_->path(key);
  throw InputError(where, message);
}

ConfigMap ConfigMap::child(std::string_view key) const {
  const YAML::Node node = impl_->lookup(key);
  if (!node.IsMap() && !node.IsNull()) fail(key, "expected a mapping, got " + describe(node));
  auto sub = std::make_unique<Impl>();
  sub->node = node.IsNull() ? YAML::Node(YAML::NodeType::Map) : node;
  sub->source = impl_->source;
  sub->prefix = impl_->path(key);
  return ConfigMap(std::move(sub));
}

void ConfigMap::finish() const {
  std::vector<std::string> unknown;
  int first_line = -1;
  std::set<std::string> seen;
  for (const auto& entry : impl_->node) {
    const std::string key = entry.first.Scalar();
    // YAML forbids duplicate keys; yaml-cpp keeps both and reads the first.
    if (!seen.insert(key).second)
      throw InputError({impl_->source, lineOf(entry.first), impl_->path(key)}, "duplicate key");
    if (impl_->visited.count(key) == 0) {
      unknown.push_back(impl_->path(key));
      if (first_line < 0) first_line = lineOf(entry.first);
    }
  }
  if (unknown.empty()) return;
  std::string known;
  for (const auto& key : impl_->known) known += (known.empty() ? "" : ", ") + key;
  std::string list;
  for (const auto& key : unknown) list += (list.empty() ? "'" : ", '") + key + "'";
  throw InputError({impl_->source, first_line, {}},
                   "unknown key" + std::string(unknown.size() > 1 ? "s " : " ") + list +
                       (known.empty() ? std::string(" (this section reads no keys)")
                                      : " (known keys here: " + known + ")"));
}

void readValue(const ConfigMap& map, std::string_view key, double& out) {
  out = finiteNumber(map, key, map.impl().lookup(key));
}

void readValue(const ConfigMap& map, std::string_view key, float& out) {
  out = static_cast<float>(finiteNumber(map, key, map.impl().lookup(key)));
}

void readValue(const ConfigMap& map, std::string_view key, std::int64_t& out) {
  out = scalarAs<std::int64_t>(map, key, map.impl().lookup(key), "an integer");
}

void readValue(const ConfigMap& map, std::string_view key, int& out) {
  out = scalarAs<int>(map, key, map.impl().lookup(key), "an integer");
}

void readValue(const ConfigMap& map, std::string_view key, bool& out) {
  out = scalarAs<bool>(map, key, map.impl().lookup(key), "true or false");
}

void readValue(const ConfigMap& map, std::string_view key, std::string& out) {
  out = scalarAs<std::string>(map, key, map.impl().lookup(key), "a string");
}

void readValue(const ConfigMap& map, std::string_view key, std::vector<double>& out) {
  readList(map, key, out, [](const ConfigMap& m, const std::string& k, const YAML::Node& n) {
    return finiteNumber(m, k, n);
  });
}

void readValue(const ConfigMap& map, std::string_view key, std::vector<int>& out) {
  readList(map, key, out, [](const ConfigMap& m, const std::string& k, const YAML::Node& n) {
    return scalarAs<int>(m, k, n, "an integer");
  });
}

void readValue(const ConfigMap& map, std::string_view key, std::vector<std::string>& out) {
  readList(map, key, out, [](const ConfigMap& m, const std::string& k, const YAML::Node& n) {
    return scalarAs<std::string>(m, k, n, "a string");
  });
}

}  // namespace poseservo
