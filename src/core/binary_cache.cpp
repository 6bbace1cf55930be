#include "poseservo/core/binary_cache.hpp"

#include <fstream>

#include "poseservo/core/atomic_file.hpp"
#include "poseservo/core/error.hpp"

namespace poseservo::binary_cache {

void Writer::write(const std::string& path, const char (&magic)[4], std::uint32_t version,
                   std::uint64_t key) const {
  std::string framed(magic, 4);
  framed.append(reinterpret_cast<const char*>(&version), sizeof version);
  framed.append(reinterpret_cast<const char*>(&key), sizeof key);
  framed += bytes_;
  Fnv1a checksum;
  checksum.add(framed.data(), framed.size());
  framed.append(reinterpret_cast<const char*>(&checksum.h), sizeof checksum.h);
  // Two processes building the same cache at once each write a temporary file of their own.
  writeFileAtomically(path, framed);
}

std::optional<Reader> Reader::open(const std::string& path, const char (&magic)[4], std::uint32_t version,
                                   std::uint64_t key, std::string* why) {
  auto reject = [why](const std::string& reason) -> std::optional<Reader> {
    if (why) *why = reason;
    return std::nullopt;
  };
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in) return reject("no cache file");
  Reader reader;
  const auto size = std::size_t(std::max<std::streamoff>(0, in.tellg()));
  reader.bytes_.assign(size, '\0');
  in.seekg(0);
  in.read(reader.bytes_.data(), std::streamsize(size));
  constexpr std::size_t header = 4 + sizeof(std::uint32_t) + sizeof(std::uint64_t),
                        footer = sizeof(std::uint64_t);
  if (!in || size < header + footer || std::memcmp(reader.bytes_.data(), magic, 4) != 0)
    return reject(std::string("not a ") + std::string(magic, 4) + " cache file");
  std::uint32_t file_version = 0;
  std::uint64_t file_key = 0, stored = 0;
  std::memcpy(&file_version, reader.bytes_.data() + 4, sizeof file_version);
  std::memcpy(&file_key, reader.bytes_.data() + 4 + sizeof file_version, sizeof file_key);
  std::memcpy(&stored, reader.bytes_.data() + size - footer, footer);
  if (file_version != version)
    return reject(detail::concat("cache version ", file_version, ", expected ", version));
  Fnv1a checksum;
  checksum.add(reader.bytes_.data(), size - footer);
  if (stored != checksum.h) return reject("checksum mismatch (corrupt or truncated)");
  if (file_key != key) return reject("cache is for another mesh or configuration");
  reader.at_ = header;
  reader.end_ = size - footer;
  return reader;
}

}  // namespace poseservo::binary_cache
