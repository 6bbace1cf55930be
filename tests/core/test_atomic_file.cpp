// Files written complete or not at all: the text arrives whole, a path that cannot be written is
// an InputError naming it with no partial file left, and the probe of an output folder fails early.
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>
#include <vector>

#include "poseservo/core/atomic_file.hpp"
#include "poseservo/core/binary_cache.hpp"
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
  for (const auto& entry : fs::directory_iterator(dir)) EXPECT_EQ(entry.path(), file);  // no .part left
}

TEST(AtomicFile, AnUnwritablePathIsAnErrorNamingItAndLeavesNothing) {
  const fs::path dir = test::scratchDir();
  std::ofstream(dir / "plain_file") << "I am not a folder";
  const std::string path = (dir / "plain_file" / "out.json").string();
  const std::string message = test::inputErrorOf([&] { writeFileAtomically(path, "text"); });
  EXPECT_NE(message.find(path), std::string::npos) << message;
  for (const auto& entry : fs::directory_iterator(dir)) EXPECT_EQ(entry.path(), dir / "plain_file");
  const std::string folder = (dir / "plain_file" / "results").string();
  EXPECT_NE(test::inputErrorOf([&] { requireWritableFolder(folder); }).find(folder), std::string::npos);
  EXPECT_NE(test::inputErrorOf([&] { requireWritableParent(folder + "/scores.json"); }).find(folder),
            std::string::npos);
  // A folder that can be written passes and is left as it was (created, empty).
  requireWritableFolder((dir / "new" / "results").string());
  EXPECT_TRUE(fs::is_empty(dir / "new" / "results"));
}

// A path that can be written to but not renamed onto (a folder that holds files) gives the
// system's reason, not the cleanup's "Success", and leaves no temporary file.
TEST(AtomicFile, AFailedRenameSaysWhyAndLeavesNothing) {
  const fs::path dir = test::scratchDir(), target = dir / "results";
  fs::create_directories(target);
  std::ofstream(target / "kept.csv") << "1\n";
  const std::string message = test::inputErrorOf([&] { writeFileAtomically(target.string(), "text"); });
  EXPECT_NE(message.find(target.string()), std::string::npos) << message;
  EXPECT_EQ(message.find("Success"), std::string::npos) << message;
  EXPECT_NE(message.find(std::make_error_code(std::errc::is_a_directory).message()), std::string::npos)
      << message;
  for (const auto& entry : fs::directory_iterator(dir)) EXPECT_EQ(entry.path(), target);
  EXPECT_EQ(read(target / "kept.csv"), "1\n");
}

// Two runs writing into one results folder at once (two trackers started side by side) must not
// trip over each other's probe or temporary file: each writer has its own, and a file written by
// both at once is one of the two texts, whole.
TEST(AtomicFile, WritersOfOneFolderAtOnceDoNotCollide) {
  const fs::path dir = test::scratchDir(), file = dir / "shared.csv";
  const std::string a(200'000, 'a'), b(300'000, 'b');
  std::vector<std::string> errors(2);
  auto writer = [&](int k) {
    try {
      for (int round = 0; round < 100; ++round) {
        requireWritableFolder(dir.string());
        writeFileAtomically(file.string(), k == 0 ? a : b);
      }
    } catch (const std::exception& e) {
      errors[std::size_t(k)] = e.what();
    }
  };
  std::thread first(writer, 0), second(writer, 1);
  first.join(), second.join();
  EXPECT_EQ(errors[0], "");
  EXPECT_EQ(errors[1], "");
  const std::string text = read(file);
  EXPECT_TRUE(text == a || text == b) << text.size() << " bytes";
  std::vector<fs::path> entries;  // no probe or temporary file left behind
  for (const auto& entry : fs::directory_iterator(dir)) entries.push_back(entry.path());
  ASSERT_EQ(entries.size(), 1u);
  EXPECT_EQ(entries[0], file);
}

// Two runs building the same model cache at once (two trackers sharing a cache folder): the
// cache that is left is one writer's, whole, and reads back.
TEST(AtomicFile, ACacheWrittenByTwoWritersAtOnceReadsBackWhole) {
  const fs::path dir = test::scratchDir(), file = dir / "model.psvm";
  const char magic[4] = {'T', 'E', 'S', 'T'};
  auto writer = [&](std::uint64_t value) {
    for (int round = 0; round < 50; ++round) {
      binary_cache::Writer w;
      for (int k = 0; k < 20'000; ++k) w.put(value);
      w.write(file.string(), magic, 1, 7);
    }
  };
  std::thread first(writer, 1u), second(writer, 2u);
  first.join(), second.join();
  std::string why;
  auto reader = binary_cache::Reader::open(file.string(), magic, 1, 7, &why);
  ASSERT_TRUE(reader.has_value()) << why;
  std::uint64_t value = 0, first_value = 0;
  ASSERT_TRUE(reader->get(first_value));
  EXPECT_TRUE(first_value == 1u || first_value == 2u) << first_value;
  int count = 1;
  while (reader->get(value)) {
    EXPECT_EQ(value, first_value);
    ++count;
  }
  EXPECT_EQ(count, 20'000);
  for (const auto& entry : fs::directory_iterator(dir)) EXPECT_EQ(entry.path(), file);
}

}  // namespace
}  // namespace poseservo
