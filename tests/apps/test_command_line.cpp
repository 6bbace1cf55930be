// OptionTable (apps/command_line.hpp): the options every tool parses. Values land in their
// targets; unknown options, missing values and values that are not wholly numbers are refused
// with the option's name.
#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include "command_line.hpp"

namespace poseservo::apps {
namespace {

/// parse() over the given words (argv[0] added), returning the InvalidArgument message or "".
std::string parseWords(OptionTable& table, std::vector<std::string> words) {
  words.insert(words.begin(), "tool");
  std::vector<char*> argv;
  for (auto& w : words) argv.push_back(w.data());
  try {
    EXPECT_TRUE(table.parse(int(argv.size()), argv.data()));
  } catch (const InvalidArgument& e) {
    return e.what();
  }
  return {};
}

struct Targets {
  bool verbose = false;
  int every = 1;
  double period = 0.033;
  std::string out;
  std::pair<double, double> range{0, 1};
  std::vector<std::string> names;
  std::vector<int> ids{7};
  OptionTable table{"tool [options]"};
  Targets() {
    table.flag("--verbose", verbose, "talk")
        .number("--every", every, "every n-th frame")
        .number("--period", period, "s")
        .text("--out", out, "file", "PATH")
        .range("--range", range, "from, to")
        .list("--names", names, "a,b")
        .numbers("--ids", ids, "1,2");
  }
};

TEST(OptionTable, ValuesLandInTheirTargets) {
  Targets t;
  EXPECT_EQ(parseWords(t.table, {"--verbose", "--every", "5", "--period", "-0.25", "--out", "a b.json",
                                 "--range", "0.5,2", "--names", "x,,y", "--names", "z", "--ids", "3,4"}),
            "");
  EXPECT_TRUE(t.verbose);
  EXPECT_EQ(t.every, 5);
  EXPECT_DOUBLE_EQ(t.period, -0.25);
  EXPECT_EQ(t.out, "a b.json");
  EXPECT_EQ(t.range, std::make_pair(0.5, 2.0));
  EXPECT_EQ(t.names, (std::vector<std::string>{"x", "y", "z"}));  // empty items dropped, lists append
  EXPECT_EQ(t.ids, (std::vector<int>{3, 4}));                     // numbers replace the default
  EXPECT_TRUE(t.table.given("--every"));
  EXPECT_FALSE(t.table.given("--verbose-not"));
}

TEST(OptionTable, BadWordsAreRefusedNamingTheOption) {
  const std::vector<std::pair<std::vector<std::string>, std::string>> cases = {
      {{"--evry", "5"}, "unknown option --evry"},
      {{"--every"}, "option --every needs a value (N)"},
      {{"--every", "abc"}, "option --every: expected a number, got 'abc'"},
      {{"--every", "1.5"}, "option --every: expected a number, got '1.5'"},
      {{"--every", "4294967297"}, "option --every: expected a number, got '4294967297'"},
      {{"--every", ""}, "option --every: expected a number, got ''"},
      {{"--every", "3x"}, "option --every: expected a number, got '3x'"},
      {{"--period", "1e999"}, "option --period: expected a number, got '1e999'"},
      {{"--period", "nan"}, "option --period: expected a number, got 'nan'"},
      {{"--range", "1"}, "option --range: expected FROM,TO, got '1'"},
      {{"--range", "1,2,3"}, "option --range: expected FROM,TO, got '1,2,3'"},
      {{"--range", "a,2"}, "option --range: expected a number, got 'a'"},
      {{"--ids", "1,x"}, "option --ids: expected a number, got 'x'"},
      {{"--out"}, "option --out needs a value (PATH)"},
      {{"positional"}, "unknown option positional"},
  };
  for (const auto& [words, expected] : cases) {
    Targets t;
    const std::string message = parseWords(t.table, words);
    EXPECT_NE(message.find(expected), std::string::npos) << "'" << message << "' lacks '" << expected << "'";
  }
}

TEST(OptionTable, HelpListsEveryOptionAndStopsTheRun) {
  Targets t;
  std::string help_word = "--help", tool = "tool";
  char* argv[] = {tool.data(), help_word.data()};
  testing::internal::CaptureStdout();
  EXPECT_FALSE(t.table.parse(2, argv));
  const std::string printed = testing::internal::GetCapturedStdout();
  for (const char* name : {"--verbose", "--every N", "--out PATH", "--range FROM,TO", "--ids N,M"})
    EXPECT_NE(printed.find(name), std::string::npos) << name;
  EXPECT_EQ(printed, t.table.help());
}

}  // namespace
}  // namespace poseservo::apps
