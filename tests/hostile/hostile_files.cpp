// Hostile YAML configs, URDF files, PLY meshes and images, generated from a valid file with one
// mutation each.
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "hostile/hostile_case.hpp"
#include "poseservo/core/camera.hpp"
#include "poseservo/core/config.hpp"
#include "poseservo/dataset/bop.hpp"
#include "poseservo/geometry/mesh.hpp"
#include "poseservo/perception/olt.hpp"
#include "poseservo/perception/ppf_localizer.hpp"
#include "poseservo/perception/socket_localizer.hpp"
#include "poseservo/perception/tracker.hpp"
#include "poseservo/render/renderer.hpp"
#include "poseservo/render/sensor.hpp"
#include "poseservo/robot/model.hpp"
#include "poseservo/runtime/servo_runtime.hpp"

namespace poseservo::hostile {
namespace {

/// "a.b.c: value" as nested YAML after a comment line, so the value is on line 1 + depth.
std::pair<std::string, int> nestedYaml(const std::string& dotted, const std::string& value) {
  std::string yaml = "# hostile config\n", indent;
  std::size_t start = 0;
  int line = 1;
  for (std::size_t dot; (dot = dotted.find('.', start)) != std::string::npos; start = dot + 1) {
    yaml += indent + dotted.substr(start, dot - start) + ":\n";
    indent += "  ";
    ++line;
  }
  yaml += indent + dotted.substr(start) + ": " + value + "\n";
  return {yaml, line + 1};
}

struct YamlField {
  const char* key;
  std::vector<const char*> bad;
};

template <class Config>
void addYaml(std::vector<HostileCase>& cases, const char* name, const std::vector<YamlField>& fields) {
  auto read = [](const std::string& p) { (void)loadConfig<Config>(p); };
  for (const YamlField& f : fields)
    for (const char* value : f.bad) {
      auto [yaml, line] = nestedYaml(f.key, value);
      cases.push_back(
          {std::string("YAML ") + name, std::string(name) + ".yaml", yaml, read, f.key, {}, line});
    }
}

}  // namespace

std::vector<HostileCase> yamlConfigCases() {
  std::vector<HostileCase> cases;
  addYaml<TrackerConfig>(cases, "TrackerConfig",
                         {{"correspondence_iterations", {"0", "1000", "x", "[4]"}},
                          {"update_iterations", {"0", "-1"}},
                          {"tikhonov_rotation", {"-1", ".nan", ".inf"}},
                          {"tikhonov_translation", {"-5"}},
                          {"region.histogram_bins", {"1", "128", "2.5"}},
                          {"region.histogram_learning_rate", {"-0.1", "1.5"}},
                          {"region.function_amplitude", {"0", "0.7"}},
                          {"region.function_slope", {"0", "-1"}},
                          {"region.function_length", {"1", "1000"}},
                          {"region.distribution_length", {"0", "100000"}},
                          {"region.scales", {"[0, 1, 1, 1]", "[64, 4, 2, 1]", "x", "[6, 4]"}},
                          {"region.standard_deviations", {"[-1, 5, 3.5, 1.5]", "[0, 5, 3.5, 1.5]", "[15]"}},
                          {"region.max_pixels_per_segment", {"0"}},
                          {"region.histogram_line_length", {"0"}},
                          {"region.occlusion_offset", {"-1"}},
                          {"depth.considered_distances", {"[-0.1, 0.02, 0.01]", "[0, 0.02, 0.01]", "[0.05]"}},
                          {"depth.stride", {"0", "-0.01"}},
                          {"depth.max_search_samples", {"0"}},
                          {"quality.lost_threshold", {"1.5", "-1"}},
                          {"quality.min_visible_fraction", {"2"}},
                          {"quality.depth_inlier_distance", {"0"}},
                          {"quality.learning_threshold", {"1.01"}},
                          {"motion.velocity_factor", {"-0.5", "2", ".nan"}},
                          {"motion.max_gap", {"0"}},
                          {"motion.min_motion_px", {"-1"}},
                          {"motion.wide_scale", {"0", "33"}},
                          {"motion.wide_considered_distance", {"0"}}});
  addYaml<OltConfig>(cases, "OltConfig",
                     {{"frame_history", {"0", "-5", "1000000"}},
                      {"max_catch_up_frames", {"-1"}},
                      {"max_catch_up_seconds", {"-1"}},
                      {"association_distance", {"0", "-1"}},
                      {"max_misses", {"-1"}},
                      {"min_detection_score", {"5", "-0.5"}},
                      {"replace_margin", {"2"}},
                      {"max_replace_rotation", {"4"}},
                      {"turn_quality", {"1.5", "-0.1"}},
                      {"trust_localizer_score", {"-0.5", "high"}},
                      {"localizer_timeout", {"0", "yes"}}});
  addYaml<SocketLocalizerConfig>(cases, "SocketLocalizerConfig",
                                 {{"port", {"-1", "70000", "http"}},
                                  {"connect_timeout", {"0", "-1"}},
                                  {"request_timeout", {"0"}},
                                  {"reconnect_interval", {"-1"}},
                                  {"max_answer_mib", {"0", "-1", "100000"}}});
  addYaml<CameraIntrinsics>(cases, "CameraIntrinsics",
                            {{"width", {"0", "-640", "20000", "4294968000"}},
                             {"height", {"0"}},
                             {"fx", {"0", "-500", "1e12"}},
                             {"fy", {"0"}},
                             {"cx", {"1e9"}}});
  addYaml<PpfLocalizerConfig>(cases, "PpfLocalizerConfig",
                              {{"min_score", {"1.5", "-1"}},
                               {"scene_sampling_step", {"1e-7", "-1", "1"}},
                               {"max_depth", {"0"}},
                               {"reference_stride", {"0"}},
                               {"max_instances", {"0"}},
                               {"icp_iterations", {"-1"}},
                               {"time_budget_ms", {"-5"}},
                               {"threads", {"0", "65"}},
                               {"nms_distance", {"-1"}},
                               {"peak_fraction", {"0", "2"}},
                               {"color_gate_fraction", {"1.5", "-0.1"}},
                               {"score_weights", {"[1, 2]", "[1, 2, 3, 4, 5, .nan]", "x"}}});
  addYaml<ServoRuntimeConfig>(cases, "ServoRuntimeConfig",
                              {{"controller.mpc_rate", {"0", "-100"}},
                               {"controller.mpc_iterations", {"0"}},
                               {"controller.watchdog_timeout", {"0"}},
                               {"controller.ocp.knots", {"1"}},
                               {"controller.ocp.dt", {"0"}},
                               {"controller.ocp.threads", {"0"}},
                               {"duration", {"-1"}},
                               {"frame_queue", {"0"}},
                               {"log_rate", {"0"}},
                               {"estimate_timeout", {"0"}},
                               {"target_object", {"0"}},
                               {"target.gate.max_translation", {"0"}},
                               {"target.motion.window", {"0"}},
                               {"target.motion.min_samples", {"1"}}});
  addYaml<RenderSettings>(cases, "RenderSettings",
                          {{"threads", {"0"}},
                           {"ambient", {"-1"}},
                           {"background_color", {"[2, 0, 0]", "[0, 0]"}},
                           {"key_light.intensity", {"-1"}}});
  addYaml<ColorSensorConfig>(cases, "ColorSensorConfig",
                             {{"exposure_jitter", {"0.95", "-0.1"}},
                              {"white_balance", {"[1, 1]", "[1, -1, 1]"}},
                              {"noise_stddev", {"-1", "300"}}});
  // The documents themselves.
  auto read = [](const std::string& p) { (void)loadConfig<TrackerConfig>(p); };
  const std::string name = "TrackerConfig.yaml";
  cases.push_back(
      {"YAML document", name, "# big\n" + std::string(2 << 20, '#') + "\n", read, "", {"bytes"}, 0});
  cases.push_back({"YAML document",
                   name,
                   "update_iterations: " + std::string(100, '[') + std::string(100, ']') + "\n",
                   read,
                   "",
                   {"nested deeper"},
                   1});
  {
    std::string deep, indent;
    for (int i = 0; i < 100; ++i, indent += "  ") deep += indent + "k" + std::to_string(i) + ":\n";
    cases.push_back({"YAML document", name, deep, read, "", {"nested deeper"}, 0});
  }
  cases.push_back({"YAML document", name, "update_iterations: [1, 2\n", read, "", {"syntax"}, 0});
  cases.push_back({"YAML document",
                   name,
                   "update_iterations: 2\nupdate_iterations: 3\n",
                   read,
                   "",
                   {"duplicate key", "update_iterations"},
                   2});
  cases.push_back({"YAML document", name, "region:\n  histogram_binz: 16\n", read, "", {"unknown key"}, 2});
  cases.push_back({"YAML document", name, "- 1\n- 2\n", read, "", {"mapping"}, 0});
  cases.push_back({"YAML document", name, "region: 5\n", read, "region", {"mapping"}, 1});
  return cases;
}

namespace {

const char* kValidUrdf = R"(<?xml version="1.0"?>
<robot name="two_links">
  <link name="base"/>
  <link name="upper"><inertial><origin xyz="0 0 0.1"/><mass value="1.5"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.005"/></inertial></link>
  <link name="lower"><inertial><origin xyz="0 0 0.2"/><mass value="0.8"/><inertia ixx="0.004" ixy="0" ixz="0" iyy="0.004" iyz="0" izz="0.002"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="upper"/><origin xyz="0 0 0.3" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="-2.8" upper="2.8" effort="87" velocity="2.1"/><dynamics damping="0.1" friction="0.2"/></joint>
  <joint name="j2" type="prismatic"><parent link="upper"/><child link="lower"/><origin xyz="0 0 0.2"/><axis xyz="1 0 0"/><limit lower="0" upper="0.1" effort="20" velocity="0.5"/></joint>
</robot>
)";

std::string replaced(std::string text, const std::string& from, const std::string& to) {
  const auto at = text.find(from);
  if (at == std::string::npos) return "<!-- generator error: '" + from + "' not found -->";
  return text.replace(at, from.size(), to);
}

}  // namespace

std::vector<HostileCase> urdfCases() {
  struct Mutation {
    const char* from;
    std::vector<const char*> to;
    const char* expected;
  };
  const std::vector<Mutation> mutations = {
      {"<mass value=\"1.5\"/>",
       {"<mass value=\"-1\"/>", "<mass value=\"0\"/>", "<mass value=\"nan\"/>", "<mass value=\"1e308\"/>",
        "<mass value=\"abc\"/>", "<mass value=\"\"/>"},
       "mass"},
      {"ixx=\"0.01\"", {"ixx=\"-0.01\"", "ixx=\"1e9\"", "ixx=\"nan\"", "ixx=\"x\""}, "inerti"},
      {"izz=\"0.005\"", {"izz=\"0.5\""}, "inerti"},
      {"effort=\"87\"", {"effort=\"-20\"", "effort=\"nan\"", "effort=\"x\""}, "effort"},
      {"velocity=\"2.1\"", {"velocity=\"-1\"", "velocity=\"inf\""}, "velocity"},
      {"lower=\"-2.8\" upper=\"2.8\"", {"lower=\"3\" upper=\"2.8\""}, "lower"},
      {"<axis xyz=\"0 0 1\"/>",
       {"<axis xyz=\"0 0 0\"/>", "<axis xyz=\"1 2\"/>", "<axis xyz=\"a b c\"/>"},
       "axis"},
      {"<origin xyz=\"0 0 0.3\" rpy=\"0 0 0\"/>",
       {"<origin xyz=\"0 0 nan\" rpy=\"0 0 0\"/>", "<origin xyz=\"0 0\" rpy=\"0 0 0\"/>",
        "<origin xyz=\"1e308 0 0\" rpy=\"0 0 0\"/>", "<origin xyz=\"0 0 0.3\" rpy=\"x 0 0\"/>"},
       "origin"},
      {"type=\"revolute\"", {"type=\"bogus\""}, "bogus"},
      {"<parent link=\"base\"/>", {"<parent link=\"nosuch\"/>"}, "nosuch"},
      {"<link name=\"lower\">", {"<link name=\"upper\">"}, "upper"},
      {"<child link=\"upper\"/>", {"<child link=\"base\"/>"}, "base"},
      {"damping=\"0.1\"", {"damping=\"-0.1\""}, "damping"},
      {"friction=\"0.2\"", {"friction=\"-1\""}, "friction"},
  };
  std::vector<HostileCase> cases;
  auto read = [](const std::string& p) { (void)robot::buildModelFromUrdf(p); };
  for (const Mutation& m : mutations)
    for (const char* to : m.to)
      cases.push_back({"URDF", "robot.urdf", replaced(kValidUrdf, m.from, to), read, "", {m.expected}, 0});
  cases.push_back({"URDF", "robot.urdf", "<robot name=\"x\"", read, "", {}, 0});
  cases.push_back({"URDF", "robot.urdf", "", read, "", {}, 0});
  cases.push_back({"URDF", "robot.urdf", "<foo/>", read, "", {}, 0});
  cases.push_back({"URDF", "robot.urdf", std::string(kValidUrdf) + "<a\xc2", read, "", {"UTF-8"}, 0});
  cases.push_back(
      {"URDF", "robot.urdf", replaced(kValidUrdf, "two_links", "two\xff"), read, "", {"UTF-8"}, 2});
  std::string deep = "<robot name=\"x\">";
  for (int i = 0; i < 150000; ++i) deep += "<a>";
  cases.push_back({"URDF", "robot.urdf", deep, read, "", {"nested deeper"}, 0});
  return cases;
}

namespace {

const char* kValidPly = R"(ply
format ascii 1.0
element vertex 3
property float x
property float y
property float z
element face 1
property list uchar int vertex_indices
end_header
0 0 0
0.1 0 0
0 0.1 0
3 0 1 2
)";

}  // namespace

std::vector<HostileCase> plyCases() {
  const std::vector<std::pair<const char*, const char*>> mutations = {
      {"element vertex 3", "element vertex 500000000"},
      {"element vertex 3", "element vertex -1"},
      {"element vertex 3", "element vertex abc"},
      {"element vertex 3", "element vertex 40"},
      {"element face 1", "element face 500"},
      {"3 0 1 2", "3 0 1 7"},
      {"3 0 1 2", "3 0 1 -1"},
      {"3 0 1 2", "0"},
      {"0.1 0 0\n", "nan 0 0\n"},
      {"0.1 0 0\n", "inf 0 0\n"},
      {"end_header\n", ""},
      {"end_header\n", "end_header\v"},
      {"end_header\n", "end_header 0 0 0\n"},
      {"format ascii 1.0", "format binary_little_endian 1.0"},
      {"format ascii 1.0", "format foo 1.0"},
      {"property float y", "property quux y"},
      {"0 0.1 0\n3 0 1 2\n", ""},
      {"ply\n", "plx\n"},
      {"ply\n", "ply\xff\xff\n"},
      {"property float z", "propert1 float z"},
      {"property float z", "property float w"},
      {"property float z", "property float"},
      {"property list uchar int vertex_indices", "property list uchar vertex_indices"},
  };
  std::vector<HostileCase> cases;
  auto read = [](const std::string& p) { (void)loadMesh(p); };
  for (const auto& [from, to] : mutations)
    cases.push_back({"PLY", "mesh.ply", replaced(kValidPly, from, to), read, "", {}, 0});
  cases.push_back({"PLY", "mesh.ply", "", read, "", {}, 0});
  cases.push_back(
      {"PLY", "mesh.ply", "ply\nformat ascii 1.0\n" + std::string(100000, 'c') + "\n", read, "", {}, 0});
  return cases;
}

namespace {

std::string pngBytes(const cv::Mat& image) {
  std::vector<std::uint8_t> buffer;
  cv::imencode(".png", image, buffer);
  return std::string(buffer.begin(), buffer.end());
}

/// A valid 4x3 16-bit depth PNG with its IHDR width or height replaced (CRC left stale: the
/// header check must not need it to refuse the size).
std::string forgedSide(std::uint32_t width, std::uint32_t height) {
  std::string png = pngBytes(cv::Mat(3, 4, CV_16UC1, cv::Scalar(1000)));
  for (int i = 0; i < 4; ++i) {
    png[std::size_t(16 + i)] = char((width >> (24 - 8 * i)) & 0xff);
    png[std::size_t(20 + i)] = char((height >> (24 - 8 * i)) & 0xff);
  }
  return png;
}

}  // namespace

std::vector<HostileCase> imageCases() {
  const cv::Size expected(4, 3);
  auto depth = [expected](const std::string& p) { (void)bop::readDepthPng(p, 0.1, expected); };
  auto color = [expected](const std::string& p) { (void)bop::readColorImage(p, expected); };
  const std::string depth_ok = pngBytes(cv::Mat(3, 4, CV_16UC1, cv::Scalar(1000)));
  std::vector<HostileCase> cases = {
      {"depth PNG", "depth.png", "not a png at all", depth, "", {"not a PNG"}, 0},
      {"depth PNG", "depth.png", "", depth, "", {}, 0},
      {"depth PNG", "depth.png", pngBytes(cv::Mat(3, 4, CV_8UC1, cv::Scalar(10))), depth, "", {"16-bit"}, 0},
      {"depth PNG",
       "depth.png",
       pngBytes(cv::Mat(3, 4, CV_16UC3, cv::Scalar(10, 10, 10))),
       depth,
       "",
       {"grey"},
       0},
      {"depth PNG", "depth.png", pngBytes(cv::Mat(3, 5, CV_16UC1, cv::Scalar(10))), depth, "", {"5x3"}, 0},
      {"depth PNG", "depth.png", pngBytes(cv::Mat(4, 4, CV_16UC1, cv::Scalar(10))), depth, "", {"4x4"}, 0},
      {"depth PNG", "depth.png", forgedSide(0, 3), depth, "", {}, 0},
      {"depth PNG", "depth.png", forgedSide(100000, 3), depth, "", {"100000"}, 0},
      {"depth PNG", "depth.png", forgedSide(4, 4294967295u), depth, "", {}, 0},
      {"depth PNG", "depth.png", depth_ok.substr(0, 33), depth, "", {}, 0},
      {"depth PNG", "depth.png", depth_ok.substr(0, 20), depth, "", {}, 0},
      {"depth PNG", "depth.png", depth_ok.substr(0, depth_ok.size() - 20), depth, "", {}, 0},
      {"colour image", "rgb.png", "not an image", color, "", {}, 0},
      {"colour image", "rgb.png", "", color, "", {}, 0},
      {"colour image",
       "rgb.png",
       pngBytes(cv::Mat(3, 5, CV_8UC3, cv::Scalar(1, 2, 3))),
       color,
       "",
       {"5x3"},
       0},
      {"colour image", "rgb.png", forgedSide(100000, 100000), color, "", {"100000"}, 0},
  };
  return cases;
}

}  // namespace poseservo::hostile
