#pragma once
// Scratch folders and the reference data beside the project (../shared/data) for tests.

#include <filesystem>
#include <optional>
#include <string>

#include <gtest/gtest.h>

namespace poseservo::test {

/// A fresh, empty folder under gtest's temp dir, named after the running test.
inline std::filesystem::path scratchDir() {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  std::filesystem::path dir = std::filesystem::path(::testing::TempDir()) /
                              (std::string("poseservo_") + info->test_suite_name() + "_" + info->name());
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

/// `relative` inside the shared reference data ($POSESERVO_SHARED_DATA, else ../shared/data next
/// to the source tree), or nullopt when it is not there (the caller skips).
inline std::optional<std::filesystem::path> sharedData(const std::string& relative) {
  std::filesystem::path root;
  if (const char* env = std::getenv("POSESERVO_SHARED_DATA"); env && *env)
    root = env;
  else
    root = std::filesystem::path(POSESERVO_TEST_SOURCE_DIR) / ".." / "shared" / "data";
  const auto path = root / relative;
  if (!std::filesystem::exists(path)) return std::nullopt;
  return path;
}

}  // namespace poseservo::test
