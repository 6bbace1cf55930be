#pragma once
// Small command-line helpers shared by the apps.
#include <algorithm>
#include <cmath>
#include <functional>
#include <iostream>
#include <set>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "poseservo/core/error.hpp"
#include "poseservo/core/quantile.hpp"
#include "poseservo/runtime/stop_signal.hpp"

namespace poseservo::apps {

/// 0, or 128 + the signal that stopped the run (130 after Ctrl-C, 143 after SIGTERM).
inline int exitStatus() { return stopSignal() ? 128 + stopSignal() : 0; }
/// One line on stderr when a signal cut the run short: what was kept.
inline void reportInterrupted(const char* app, const std::string& kept) {
  if (stopSignal()) std::cerr << app << ": interrupted by signal " << stopSignal() << "; " << kept << "\n";
}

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

/// A table of options: each entry names the option, its value's placeholder, where the value
/// goes and a line of help; parse() fills the targets, rejects unknown options and bad values
/// (naming the option), and prints the table on --help.
class OptionTable {
 public:
  explicit OptionTable(std::string synopsis) : synopsis_(std::move(synopsis)) {}

  OptionTable& flag(const std::string& name, bool& target, const std::string& help, bool value = true) {
    return add(name, "", help, [&target, value](const std::string&) { target = value; });
  }
  template <class T>
  OptionTable& number(const std::string& name, T& target, const std::string& help) {
    return add(name, "N", help, [&target, name](const std::string& v) { target = parseNumber<T>(name, v); });
  }
  OptionTable& text(const std::string& name, std::string& target, const std::string& help,
                    const std::string& placeholder = "S") {
    return add(name, placeholder, help, [&target](const std::string& v) { target = v; });
  }
  OptionTable& range(const std::string& name, std::pair<double, double>& target, const std::string& help) {
    return add(name, "FROM,TO", help,
               [&target, name](const std::string& v) { target = parseRange(name, v); });
  }
  /// "a,b,c" appended to `target`.
  OptionTable& list(const std::string& name, std::vector<std::string>& target, const std::string& help) {
    return add(name, "A,B", help, [&target](const std::string& v) {
      for (auto& item : splitList(v)) target.push_back(item);
    });
  }
  /// "1,2,3" replaces `target`.
  template <class T>
  OptionTable& numbers(const std::string& name, std::vector<T>& target, const std::string& help) {
    return add(name, "N,M", help, [&target, name](const std::string& v) {
      target.clear();
      for (const auto& item : splitList(v)) target.push_back(parseNumber<T>(name, item));
    });
  }
  /// Any other value type: `set` parses the text (and throws InvalidArgument naming the option).
  OptionTable& custom(const std::string& name, const std::string& placeholder, const std::string& help,
                      std::function<void(const std::string&)> set) {
    return add(name, placeholder, help, std::move(set));
  }

  /// False when --help was asked for (the table is printed); throws InvalidArgument otherwise.
  bool parse(int argc, char** argv) {
    for (int i = 1; i < argc; ++i) {
      const std::string a = argv[i];
      if (a == "--help" || a == "-h") {
        std::cout << help();
        return false;
      }
      const auto it =
          std::find_if(options_.begin(), options_.end(), [&](const Option& o) { return o.name == a; });
      if (it == options_.end()) throw InvalidArgument("unknown option " + a + " (see --help)");
      std::string value;
      if (!it->placeholder.empty()) {
        if (i + 1 >= argc) throw InvalidArgument("option " + a + " needs a value (" + it->placeholder + ")");
        value = argv[++i];
      }
      it->set(value);
      given_.insert(a);
    }
    return true;
  }
  bool given(const std::string& name) const { return given_.count(name) > 0; }

  std::string help() const {
    std::ostringstream out;
    out << synopsis_ << "\noptions:\n";
    for (const Option& o : options_) {
      std::string head = "  " + o.name + (o.placeholder.empty() ? "" : " " + o.placeholder);
      head.resize(std::max<std::size_t>(head.size() + 1, 30), ' ');
      out << head << o.help << "\n";
    }
    return out.str();
  }

 private:
  struct Option {
    std::string name, placeholder, help;
    std::function<void(const std::string&)> set;
  };
  OptionTable& add(const std::string& name, const std::string& placeholder, const std::string& help,
                   std::function<void(const std::string&)> set) {
    options_.push_back({name, placeholder, help, std::move(set)});
    return *this;
  }
  std::string synopsis_;
  std::vector<Option> options_;
  std::set<std::string> given_;
};

}  // namespace poseservo::apps
