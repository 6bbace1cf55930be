// Files written complete or not at all: the text arrives whole, a path that cannot be written is
// an InputError naming it with no partial file left, and the probe of an output folder fails early.
#include <filesystem>
#include <fstream>
#include <sstream>

#include "poseservo/core/atomic_file.hpp"
#include "poseservo/core/error.hpp"
#include "support/data_fixtures.hpp"
#include "support/expect_error.hpp"

namespace poseservo {
namespace {

namespace fs = std::filesystem;

std::string read(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

TEST(AtomicFile, WritesTheWholeTextAndReplacesAnOldFile) {
  const fs::path dir = test::scratchDir(), file = dir / "out.json";
  writeFileAtomically(file.string(), "first\n");
  const std::string big(3'000'000, 'x');
  writeFileAtomically(file.string(), big);
  EXPECT_EQ(read(file), big);
  EXPECT_FALSE(fs::exists(dir / "out.json.part"));
}

TEST(AtomicFile, AnUnwritablePathIsAnErrorNamingItAndLeavesNothing) {
  const fs::path dir = test::scratchDir();
  std::ofstream(dir / "plain_file") << "I am not a folder";
  const std::string path = (dir / "plain_file" / "out.json").string();
  const std::string message = test::inputErrorOf([&] { writeFileAtomically(path, "text"); });
  EXPECT_NE(message.find(path), std::string::npos) << message;
  EXPECT_FALSE(fs::exists(path + ".part"));
  const std::string folder = (dir / "plain_file" / "results").string();
  EXPECT_NE(test::inputErrorOf([&] { requireWritableFolder(folder); }).find(folder), std::string::npos);
  EXPECT_NE(test::inputErrorOf([&] { requireWritableParent(folder + "/scores.json"); }).find(folder),
            std::string::npos);
  // A folder that can be written passes and is left as it was (created, empty).
  requireWritableFolder((dir / "new" / "results").string());
  EXPECT_TRUE(fs::is_empty(dir / "new" / "results"));
}

}  // namespace
}  // namespace poseservo
