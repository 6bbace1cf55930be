#include "poseservo/core/config.hpp"

#include <cmath>
#include <fstream>
#include <set>
#include <sstream>

#include <yaml-cpp/yaml.h>

namespace poseservo {

struct ConfigMap::Impl {
  YAML::Node node;                       // a mapping (or null for an empty document)
  std::string source;                    // file name
  std::string prefix;                    // dotted path of this map, "" at the top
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
  if (document.IsNull() || !document.IsDefined()) return {YAML::Node(YAML::NodeType::Map), source, {}, {}, {}};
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

}  // namespace

ConfigMap::ConfigMap(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
ConfigMap::ConfigMap(ConfigMap&&) noexcept = default;
ConfigMap& ConfigMap::operator=(ConfigMap&&) noexcept = default;
ConfigMap::~ConfigMap() = default;

ConfigMap ConfigMap::fromString(const std::string& yaml, const std::string& source) {
  YAML::Node document;
  try {
    document = YAML::Load(yaml);
  } catch (const YAML::ParserException& e) {
    throw InputError({source, e.mark.line >= 0 ? e.mark.line + 1 : -1, {}},
                     "YAML syntax error: " + e.msg);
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
  for (const auto& entry : impl_->node) {
    const std::string key = entry.first.Scalar();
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
