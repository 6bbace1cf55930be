#pragma once
/// One small logging facility: levels, a replaceable sink, thread-safe. Messages below the
/// current level cost one relaxed atomic load. Do not log from a 1 kHz loop at info level or
/// above on a real robot: the default sink writes to stderr under a mutex.

#include <functional>
#include <string>
#include <string_view>

#include "poseservo/core/error.hpp"

namespace poseservo::log {

enum class Level { trace = 0, debug = 1, info = 2, warn = 3, error = 4, off = 5 };

/// Receives every message at or above the current level.
using Sink = std::function<void(Level, std::string_view message)>;

void setLevel(Level level);
Level level();
bool enabled(Level level);
/// Replaces the sink (nullptr restores the default stderr sink). Returns the previous one.
Sink setSink(Sink sink);
/// Parses "trace", "debug", "info", "warn", "error" or "off"; throws InvalidArgument otherwise.
Level parseLevel(std::string_view name);
std::string_view levelName(Level level);

/// Sends an already formatted message to the sink (if the level is enabled).
void write(Level level, std::string_view message);

template <class... Args>
void message(Level lvl, const Args&... args) {
  if (enabled(lvl)) write(lvl, detail::concat(args...));
}
template <class... Args>
void debug(const Args&... args) { message(Level::debug, args...); }
template <class... Args>
void info(const Args&... args) { message(Level::info, args...); }
template <class... Args>
void warn(const Args&... args) { message(Level::warn, args...); }
template <class... Args>
void error(const Args&... args) { message(Level::error, args...); }

}  // namespace poseservo::log
