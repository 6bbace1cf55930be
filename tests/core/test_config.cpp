#include <cstdio>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include "poseservo/core/camera.hpp"
#include "poseservo/core/config.hpp"
#include "support/expect_error.hpp"

namespace poseservo {
namespace {

struct LineSearchConfig {
  double step = 0.5;
  int max_steps = 10;
};
void readConfig(ConfigMap& map, LineSearchConfig& c) {
  map.field("step", c.step).field("max_steps", c.max_steps);
}

struct SolverConfig {
  std::string name = "fddp";
  bool verbose = false;
  std::vector<double> weights{1.0, 2.0};
  Eigen::Vector3d gravity{0, 0, -9.81};
  LineSearchConfig line_search{};
  CameraIntrinsics camera{};
};
void readConfig(ConfigMap& map, SolverConfig& c) {
  map.field("name", c.name)
      .field("verbose", c.verbose)
      .field("weights", c.weights)
      .field("gravity", c.gravity)
      .field("line_search", c.line_search)
      .field("camera", c.camera);
}

const auto errorOf = [](auto&& body) { return test::inputErrorOf(body); };

TEST(Config, MissingKeysKeepDefaults) {
  const auto c = loadConfigFromString<SolverConfig>("verbose: true\n");
  EXPECT_TRUE(c.verbose);
  EXPECT_EQ(c.name, "fddp");
  EXPECT_EQ(c.line_search.max_steps, 10);
  EXPECT_EQ(c.camera.width, 640);
}

TEST(Config, ReadsScalarsListsVectorsAndNestedStructs) {
  const auto c = loadConfigFromString<SolverConfig>(R"(
name: ddp
weights: [0.3, 3, 0.1]
gravity: [0, 0, -9.8]
line_search:
  step: 0.25
camera:
  width: 1280
  fx: 900.5
  distortion: [0.1, -0.01, 0, 0, 0.001]
)");
  EXPECT_EQ(c.name, "ddp");
  EXPECT_EQ(c.weights, (std::vector<double>{0.3, 3, 0.1}));
  EXPECT_DOUBLE_EQ(c.gravity.z(), -9.8);
  EXPECT_DOUBLE_EQ(c.line_search.step, 0.25);
  EXPECT_EQ(c.line_search.max_steps, 10);
  EXPECT_EQ(c.camera.width, 1280);
  EXPECT_DOUBLE_EQ(c.camera.fx, 900.5);
  EXPECT_DOUBLE_EQ(c.camera.distortion[4], 0.001);
}

TEST(Config, UnknownKeysAreErrorsWithLineAndPath) {
  const std::string message = errorOf([] {
    loadConfigFromString<SolverConfig>("name: a\nline_search:\n  stepp: 0.1\n", "solver.yaml");
  });
  EXPECT_NE(message.find("solver.yaml:3"), std::string::npos) << message;
  EXPECT_NE(message.find("'line_search.stepp'"), std::string::npos) << message;
  EXPECT_NE(message.find("known keys here: max_steps, step"), std::string::npos) << message;
}

TEST(Config, WrongTypesNameFileLineAndField) {
  std::string m = errorOf([] { loadConfigFromString<SolverConfig>("verbose: maybe\n", "a.yaml"); });
  EXPECT_NE(m.find("a.yaml:1: field 'verbose': expected true or false, got 'maybe'"), std::string::npos) << m;
  m = errorOf([] { loadConfigFromString<SolverConfig>("\n\nline_search:\n  max_steps: 2.5\n", "b.yaml"); });
  EXPECT_NE(m.find("b.yaml:4: field 'line_search.max_steps': expected an integer"), std::string::npos) << m;
  m = errorOf([] { loadConfigFromString<SolverConfig>("weights: [1, x]\n", "c.yaml"); });
  EXPECT_NE(m.find("field 'weights[1]': expected a number, got 'x'"), std::string::npos) << m;
  m = errorOf([] { loadConfigFromString<SolverConfig>("gravity: [0, 0]\n", "d.yaml"); });
  EXPECT_NE(m.find("expected a list of 3 numbers, got 2"), std::string::npos) << m;
  m = errorOf([] { loadConfigFromString<SolverConfig>("line_search: 3\n", "e.yaml"); });
  EXPECT_NE(m.find("expected a mapping"), std::string::npos) << m;
  m = errorOf([] { loadConfigFromString<SolverConfig>("camera:\n  fx: .nan\n", "f.yaml"); });
  EXPECT_NE(m.find("f.yaml:2: field 'camera.fx': expected a finite number"), std::string::npos) << m;
}

TEST(Config, SyntaxErrorsAndMissingFiles) {
  std::string m = errorOf([] { loadConfigFromString<SolverConfig>("name: [unclosed\n", "g.yaml"); });
  EXPECT_NE(m.find("g.yaml"), std::string::npos) << m;
  EXPECT_NE(m.find("YAML syntax error"), std::string::npos) << m;
  m = errorOf([] { loadConfig<SolverConfig>("/nonexistent/dir/solver.yaml"); });
  EXPECT_NE(m.find("/nonexistent/dir/solver.yaml: cannot open config file"), std::string::npos) << m;
  m = errorOf([] { loadConfigFromString<SolverConfig>("- a\n- b\n", "h.yaml"); });
  EXPECT_NE(m.find("top level of a config file must be a mapping"), std::string::npos) << m;
}

TEST(Config, RequiredKeys) {
  struct Needs {
    double mass = 0;
  };
  auto map = ConfigMap::fromString("other: 1\n", "i.yaml");
  Needs n;
  const std::string m = errorOf([&] { map.required("mass", n.mass); });
  EXPECT_NE(m.find("field 'mass': required key is missing"), std::string::npos) << m;
}

TEST(Config, ReadsFromAFileOnDisk) {
  const auto dir = std::filesystem::temp_directory_path() / "poseservo_test_config";
  std::filesystem::create_directories(dir);
  const auto path = (dir / "solver.yaml").string();
  {
    std::ofstream out(path);
    out << "name: from_file\nline_search: {step: 0.125}\n";
  }
  const auto c = loadConfig<SolverConfig>(path);
  EXPECT_EQ(c.name, "from_file");
  EXPECT_DOUBLE_EQ(c.line_search.step, 0.125);
  std::filesystem::remove_all(dir);
}

TEST(Config, EmptyDocumentIsAllDefaults) {
  const auto c = loadConfigFromString<SolverConfig>("");
  EXPECT_EQ(c.name, "fddp");
}

}  // namespace
}  // namespace poseservo
