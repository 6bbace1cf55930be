// The generated hostile-input suite: every case refused with an InputError that names the file
// (and the field or line where the case says), in a message short enough to read. The tally per
// input class is printed for docs/RELIABILITY.md.
#include <chrono>
#include <cstdio>
#include <fstream>
#include <map>
#include <string>

#include <gtest/gtest.h>

#include "hostile/hostile_case.hpp"
#include "poseservo/core/error.hpp"
#include "support/data_fixtures.hpp"

namespace poseservo::hostile {
namespace {

struct Tally {
  int cases = 0, refused_naming_culprit = 0;
};

std::string brief(const std::string& bytes) {
  return "'" + (bytes.size() > 300 ? bytes.substr(0, 300) + "..." : bytes) + "'";
}

/// What went wrong with one case, or "" when it was refused as it must be.
std::string judge(const HostileCase& c, const std::string& path) {
  try {
    c.read(path);
  } catch (const InputError& e) {
    const std::string message = e.what();
    if (message.find(path) == std::string::npos) return "the message does not name the file: " + message;
    if (!c.field.empty() && message.find(c.field) == std::string::npos)
      return "the message does not name the field '" + c.field + "': " + message;
    if (c.line > 0 && e.where().line != c.line)
      return "line " + std::to_string(e.where().line) + " instead of " + std::to_string(c.line) + ": " +
             message;
    for (const std::string& part : c.expected)
      if (message.find(part) == std::string::npos) return "the message lacks '" + part + "': " + message;
    if (message.size() > 600)
      return "the message echoes too much (" + std::to_string(message.size()) + " chars): " + message;
    return {};
  } catch (const std::exception& e) {
    return std::string("not an InputError: ") + e.what();
  }
  return "accepted silently";
}

void runSuite(const std::vector<HostileCase>& cases, const char* suite) {
  const auto dir = test::scratchDir();
  std::map<std::string, Tally> tally;
  int index = 0;
  for (const HostileCase& c : cases) {
    const std::string path = (dir / (std::to_string(index++) + "_" + c.file_name)).string();
    std::ofstream(path, std::ios::binary) << c.bytes;
    const auto start = std::chrono::steady_clock::now();
    const std::string problem = judge(c, path);
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    Tally& t = tally[c.input_class];
    ++t.cases;
    if (problem.empty()) ++t.refused_naming_culprit;
    EXPECT_EQ(problem, "") << suite << " case " << index - 1 << " (" << c.input_class << ", field '"
                           << c.field << "') of " << brief(c.bytes);
    // A hang shows as a case that takes far longer than parsing a small file.
    EXPECT_LT(seconds, 10.0) << suite << " case " << index - 1 << " took " << seconds << " s";
  }
  int total = 0;
  for (const auto& [name, t] : tally) {
    std::printf("%-32s %4d cases, %4d refused naming the culprit\n", name.c_str(), t.cases,
                t.refused_naming_culprit);
    total += t.cases;
  }
  std::printf("%-32s %4d cases\n", suite, total);
}

TEST(HostileSuite, BopJsonFiles) { runSuite(bopJsonCases(), "BOP JSON"); }
TEST(HostileSuite, ResultsCsv) { runSuite(resultsCsvCases(), "results CSV"); }
TEST(HostileSuite, YamlConfigs) { runSuite(yamlConfigCases(), "YAML"); }
TEST(HostileSuite, UrdfFiles) { runSuite(urdfCases(), "URDF"); }
TEST(HostileSuite, PlyMeshes) { runSuite(plyCases(), "PLY"); }
TEST(HostileSuite, Images) { runSuite(imageCases(), "images"); }

TEST(HostileSuite, HoldsAtLeast300Cases) {
  const std::size_t n = bopJsonCases().size() + resultsCsvCases().size() + yamlConfigCases().size() +
                        urdfCases().size() + plyCases().size() + imageCases().size();
  std::printf("hostile suite: %zu cases\n", n);
  EXPECT_GE(n, 300u);
}

}  // namespace
}  // namespace poseservo::hostile
