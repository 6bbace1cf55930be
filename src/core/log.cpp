#include "poseservo/core/log.hpp"

#include <atomic>
#include <cstdio>
#include <mutex>

namespace poseservo::log {
namespace {

std::atomic<int> g_level{static_cast<int>(Level::info)};

std::mutex& sinkMutex() {
  static std::mutex mutex;
  return mutex;
}

void stderrSink(Level lvl, std::string_view message) {
  std::fprintf(stderr, "[poseservo %s] %.*s\n", levelName(lvl).data(),
               static_cast<int>(message.size()), message.data());
}

Sink& currentSink() {
  static Sink sink = stderrSink;
  return sink;
}

}  // namespace

void setLevel(Level lvl) { g_level.store(static_cast<int>(lvl), std::memory_order_relaxed); }

Level level() { return static_cast<Level>(g_level.load(std::memory_order_relaxed)); }

bool enabled(Level lvl) {
  return lvl != Level::off && static_cast<int>(lvl) >= g_level.load(std::memory_order_relaxed);
}

Sink setSink(Sink sink) {
  std::lock_guard lock(sinkMutex());
  Sink previous = std::move(currentSink());
  currentSink() = sink ? std::move(sink) : Sink(stderrSink);
  return previous;
}

Level parseLevel(std::string_view name) {
  for (int i = 0; i <= static_cast<int>(Level::off); ++i) {
    if (levelName(static_cast<Level>(i)) == name) return static_cast<Level>(i);
  }
  throw InvalidArgument(detail::concat("unknown log level '", name,
                                       "' (expected trace, debug, info, warn, error or off)"));
}

std::string_view levelName(Level lvl) {
  switch (lvl) {
    case Level::trace: return "trace";
    case Level::debug: return "debug";
    case Level::info: return "info";
    case Level::warn: return "warn";
    case Level::error: return "error";
    case Level::off: return "off";
  }
  return "?";
}

void write(Level lvl, std::string_view message) {
  if (!enabled(lvl)) return;
  std::lock_guard lock(sinkMutex());
  currentSink()(lvl, message);
}

}  // namespace poseservo::log
