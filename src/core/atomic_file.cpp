#include "poseservo/core/atomic_file.hpp"

#include <unistd.h>

#include <atomic>
#include <filesystem>
#include <fstream>

#include "poseservo/core/error.hpp"

namespace poseservo {
namespace {

// "<pid>.<n>": a name no other writer uses at the same time, whether another thread of this
// process or another process writing into the same folder.
std::string writerTag() {
  static std::atomic<unsigned long> count{0};
  return std::to_string(long(::getpid())) + "." + std::to_string(count.fetch_add(1));
}

}  // namespace

void writeFileAtomically(const std::string& path, const std::string& text) {
  const std::string tmp = path + ".part." + writerTag();
  {
    std::ofstream out(tmp, std::ios::binary);
    out << text;
    out.flush();
    if (!out) {
      std::error_code ec;
      std::filesystem::remove(tmp, ec);
      throw InputError({path, -1, {}}, "cannot be written (no such folder, read-only or full disk?)");
    }
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::error_code ignored;  // the cleanup's own result must not replace the reason
    std::filesystem::remove(tmp, ignored);
    throw InputError({path, -1, {}}, "cannot be written: " + ec.message());
  }
}

void createFolder(const std::string& dir) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) throw InputError({dir, -1, {}}, "cannot create the output folder: " + ec.message());
}

void requireWritableFolder(const std::string& dir) {
  createFolder(dir);
  std::error_code ec;
  const std::string probe = (std::filesystem::path(dir) / (".poseservo_write_test." + writerTag())).string();
  writeFileAtomically(probe, "probe\n");
  std::filesystem::remove(probe, ec);
}

void requireWritableParent(const std::string& path) {
  const std::filesystem::path parent = std::filesystem::path(path).parent_path();
  requireWritableFolder(parent.empty() ? "." : parent.string());
}

}  // namespace poseservo
