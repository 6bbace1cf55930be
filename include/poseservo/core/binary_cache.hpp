#pragma once
/// On-disk caches of precomputed models (view models, PPF tables): a 4-byte magic, a format
/// version, a key that identifies what the cache was built from, the payload, and a 64-bit FNV-1a
/// checksum of everything before it. Written by writeFileAtomically (a temporary file of the
/// writer's own, then a rename), so a crash never leaves half a cache behind and two processes
/// building one cache at once leave one whole copy; read back only when magic, version, key and
/// checksum all agree.
#include <cstdint>
#include <cstring>
#include <optional>
#include <string>
#include <type_traits>

namespace poseservo::binary_cache {

/// FNV-1a, 64 bit: a cheap checksum that catches truncation and flipped bytes (and a cache key hash).
struct Fnv1a {
  std::uint64_t h = 1469598103934665603ull;
  void add(const void* data, std::size_t n) {
    const auto* p = static_cast<const unsigned char*>(data);
    for (std::size_t i = 0; i < n; ++i) h = (h ^ p[i]) * 1099511628211ull;
  }
  template <class T>
  void add(const T& value) {
    static_assert(std::is_trivially_copyable_v<T>);
    add(&value, sizeof value);
  }
};

/// Collects a payload; `write` frames and stores it.
class Writer {
 public:
  void putBytes(const void* data, std::size_t n) { bytes_.append(static_cast<const char*>(data), n); }
  template <class T>
  void put(const T& value) {
    static_assert(std::is_trivially_copyable_v<T>);
    putBytes(&value, sizeof value);
  }
  /// Throws InputError naming the file when it cannot be written.
  void write(const std::string& path, const char (&magic)[4], std::uint32_t version, std::uint64_t key) const;

 private:
  std::string bytes_;
};

/// Reads a framed payload in order; every get returns false past the end.
class Reader {
 public:
  /// nullopt with `why` ("no cache file", "cache version 1, expected 2", "checksum mismatch ...",
  /// "cache is for another mesh or configuration") unless the file is an intact cache for `key`.
  static std::optional<Reader> open(const std::string& path, const char (&magic)[4], std::uint32_t version,
                                    std::uint64_t key, std::string* why);
  bool getBytes(void* data, std::size_t n) {
    if (n > end_ - at_) return false;
    std::memcpy(data, bytes_.data() + at_, n);
    at_ += n;
    return true;
  }
  template <class T>
  bool get(T& value) {
    static_assert(std::is_trivially_copyable_v<T>);
    return getBytes(&value, sizeof value);
  }
  /// True when the whole payload was read (no trailing bytes).
  bool atEnd() const { return at_ == end_; }
  std::size_t remaining() const { return end_ - at_; }

 private:
  std::string bytes_;
  std::size_t at_ = 0, end_ = 0;
};

}  // namespace poseservo::binary_cache
