#include "poseservo/core/data_path.hpp"

#include <cstdlib>
#include <filesystem>
#include <vector>

#include "poseservo/core/error.hpp"

namespace poseservo {

std::string dataPath(const std::string& relative) {
  std::vector<std::filesystem::path> roots;
  if (const char* env = std::getenv("POSESERVO_DATA_DIR"); env && *env) roots.emplace_back(env);
  roots.emplace_back(POSESERVO_INSTALL_DATA_DIR);
  roots.emplace_back(POSESERVO_SOURCE_DATA_DIR);
  std::string searched;
  for (const auto& root : roots) {
    const auto candidate = root / relative;
    if (std::filesystem::exists(candidate)) return candidate.string();
    searched += (searched.empty() ? "" : ", ") + root.string();
  }
  throw InputError({relative, -1, {}}, "data file not found (searched " + searched +
                                           "; set POSESERVO_DATA_DIR to the folder that holds it)");
}

std::string sharedDataPath(const std::string& relative) {
  std::vector<std::filesystem::path> roots;
  if (const char* env = std::getenv("POSESERVO_SHARED_DATA"); env && *env) roots.emplace_back(env);
  roots.emplace_back("../shared/data");
  roots.emplace_back(std::filesystem::path(POSESERVO_SOURCE_DATA_DIR) / ".." / ".." / "shared" / "data");
  for (const auto& root : roots) {
    std::error_code ec;
    const auto candidate = root / relative;
    if (std::filesystem::exists(candidate, ec)) return candidate.lexically_normal().string();
  }
  return {};
}

}  // namespace poseservo
