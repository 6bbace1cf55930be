// Hostile BOP files, one table row each: the file's text, the reader, and what the error must say
// (the file, the field, the value). Every row must fail with an InputError — none may be accepted,
// crash or hang.
#include <fstream>
#include <functional>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "poseservo/dataset/bop.hpp"
#include "support/data_fixtures.hpp"
#include "support/expect_error.hpp"

namespace poseservo::bop {
namespace {

struct HostileCase {
  const char* file;                    ///< file name the reader is given
  std::string text;                    ///< its contents
  std::vector<std::string> expected;  ///< substrings of the error message (besides the file name)
};

const std::string kI = "[1, 0, 0, 0, 1, 0, 0, 0, 1]";
const std::string kK = "[500, 0, 320, 0, 500, 240, 0, 0, 1]";
std::string gt(const std::string& obj, const std::string& R, const std::string& t) {
  return R"({"0": [{"obj_id": )" + obj + R"(, "cam_R_m2c": )" + R + R"(, "cam_t_m2c": )" + t + "}]}";
}
std::string camera(const std::string& K, const std::string& scale) {
  return R"({"0": {"cam_K": )" + K + R"(, "depth_scale": )" + scale + "}}";
}
std::string cameraInfo(const std::string& fx, const std::string& width) {
  return R"({"cx": 320, "cy": 240, "depth_scale": 1, "fx": )" + fx + R"(, "fy": 500, "height": 480, "width": )" +
         width + "}";
}
std::string modelsInfo(const std::string& diameter, const std::string& size_z = "1") {
  return R"({"1": {"diameter": )" + diameter +
         R"(, "min_x": 0, "min_y": 0, "min_z": 0, "size_x": 1, "size_y": 1, "size_z": )" + size_z + "}}";
}
std::string gtInfo(const std::string& visib, const std::string& px = "10") {
  return R"({"0": [{"bbox_obj": [0, 0, 1, 1], "bbox_visib": [0, 0, 1, 1], "px_count_all": )" + px +
         R"(, "px_count_valid": 10, "px_count_visib": 10, "visib_fract": )" + visib + "}]}";
}
std::string repeated(const std::string& text, int n) {
  std::string out;
  for (int i = 0; i < n; ++i) out += text;
  return out;
}
std::string nested(int depth) { return "{\"0\": " + std::string(std::size_t(depth), '[') + std::string(std::size_t(depth), ']') + "}"; }

std::vector<HostileCase> hostileCases() {
  return {
      // scene_gt.json
      {"scene_gt.json", "{}", {}},  // empty: accepted by the reader (no images); checked below
      {"scene_gt.json", gt("1", "[0, 0, 0, 0, 0, 0, 0, 0, 0]", "[0, 0, 500]"), {"0[0].cam_R_m2c", "not a rotation"}},
      {"scene_gt.json", gt("1", "[2, 0, 0, 0, 2, 0, 0, 0, 2]", "[0, 0, 500]"), {"0[0].cam_R_m2c", "not a rotation"}},
      {"scene_gt.json", gt("1", "[-1, 0, 0, 0, 1, 0, 0, 0, 1]", "[0, 0, 500]"), {"cam_R_m2c", "det -1"}},
      {"scene_gt.json", gt("1", kI, "[0, 0, 1e308]"), {"0[0].cam_t_m2c", "beyond 100 m"}},
      {"scene_gt.json", gt("1", kI, "[0, 0]"), {"0[0].cam_t_m2c", "list of 3"}},
      {"scene_gt.json", gt("0", kI, "[0, 0, 500]"), {"0[0].obj_id", "[1, "}},
      {"scene_gt.json", gt("-3", kI, "[0, 0, 500]"), {"0[0].obj_id", "-3"}},
      {"scene_gt.json", gt("4294967297", kI, "[0, 0, 500]"), {"0[0].obj_id", "4294967297"}},
      {"scene_gt.json", gt("1.5", kI, "[0, 0, 500]"), {"0[0].obj_id", "integer"}},
      {"scene_gt.json", gt("\"1\"", kI, "[0, 0, 500]"), {"0[0].obj_id", "integer"}},
      {"scene_gt.json", R"({"-1": []})", {"-1", "non-negative integer id"}},
      {"scene_gt.json", R"({"0": {}})", {"0", "list of instances"}},
      {"scene_gt.json", R"([1, 2])", {"keyed by im_id"}},
      {"scene_gt.json", nested(100), {"nested deeper than 32"}},
      {"scene_gt.json", nested(1000000), {"nested deeper than 32"}},
      {"scene_gt.json", R"({"0": [)", {"invalid JSON"}},
      {"scene_gt.json", "", {"invalid JSON"}},
      {"scene_gt.json", gt("1", "[" + repeated("1, ", 5000) + "1]", "[0, 0, 500]"), {"cam_R_m2c", "..."}},
      // scene_camera.json
      {"scene_camera.json", camera("[1e12, 0, 320, 0, 500, 240, 0, 0, 1]", "1"), {"0.cam_K", "pinhole"}},
      {"scene_camera.json", camera("[0, 0, 320, 0, 500, 240, 0, 0, 1]", "1"), {"0.cam_K", "pinhole"}},
      {"scene_camera.json", camera("[500, 0, 320, 0, 500, 240, 0, 0, 2]", "1"), {"0.cam_K", "0 0 1"}},
      {"scene_camera.json", camera(kK, "0"), {"0.depth_scale", "got 0"}},
      {"scene_camera.json", camera(kK, "-1"), {"0.depth_scale", "got -1"}},
      {"scene_camera.json", camera(kK, "1e9"), {"0.depth_scale"}},
      {"scene_camera.json",
       R"({"0": {"cam_K": )" + kK + R"(, "depth_scale": 1, "cam_R_w2c": [1, 1, 1, 1, 1, 1, 1, 1, 1]}})",
       {"0.cam_R_w2c", "not a rotation"}},
      {"scene_camera.json",
       R"({"0": {"cam_K": )" + kK + R"(, "depth_scale": 1, "cam_t_w2c": [1e9, 0, 0]}})",
       {"0.cam_t_w2c", "beyond 100 m"}},
      // camera.json
      {"camera.json", cameraInfo("1e12", "640"), {"fx", "1000000000000"}},
      {"camera.json", cameraInfo("-500", "640"), {"fx", "-500"}},
      {"camera.json", cameraInfo("500", "4294967936"), {"width", "4294967936"}},
      {"camera.json", cameraInfo("500", "0"), {"width", "got 0"}},
      {"camera.json", cameraInfo("500", "-640"), {"width", "-640"}},
      {"camera.json", R"({"fx": 500})", {"fy", "missing key"}},
      // models_info.json
      {"models_info.json", modelsInfo("0"), {"1.diameter", "got 0"}},
      {"models_info.json", modelsInfo("-12.5"), {"1.diameter", "-12.5"}},
      {"models_info.json", modelsInfo("1e300"), {"1.diameter"}},
      {"models_info.json", modelsInfo("10", "-1"), {"1.size_z", "-1"}},
      {"models_info.json", R"({"one": {}})", {"one", "integer id"}},
      // scene_gt_info.json
      {"scene_gt_info.json", gtInfo("1.5"), {"0[0].visib_fract", "1.5"}},
      {"scene_gt_info.json", gtInfo("-0.1"), {"0[0].visib_fract", "-0.1"}},
      {"scene_gt_info.json", gtInfo("0.5", "-10"), {"0[0].px_count_all", "-10"}},
      // test_targets_bop19.json
      {"test_targets_bop19.json",
       R"([{"scene_id": 1, "im_id": 2, "obj_id": 3, "inst_count": 1}, {"scene_id": 1, "im_id": 2, "obj_id": 3, "inst_count": 1}])",
       {"[1]", "duplicate target"}},
      {"test_targets_bop19.json", R"([{"scene_id": 1, "im_id": 2, "obj_id": 3, "inst_count": 0}])",
       {"[0].inst_count", "got 0"}},
      {"test_targets_bop19.json", R"([{"scene_id": -1, "im_id": 2, "obj_id": 3, "inst_count": 1}])",
       {"[0].scene_id", "-1"}},
      {"test_targets_bop19.json", R"({"scene_id": 1})", {"list of targets"}},
  };
}

void read(const std::string& file, const std::string& path) {
  if (file == std::string("scene_gt.json")) {
    const SceneGt gt = readSceneGt(path);
    if (gt.empty()) throw InputError({path, -1, {}}, "no images");  // what the tools do with an empty scene
  } else if (file == std::string("scene_camera.json")) {
    readSceneCamera(path);
  } else if (file == std::string("camera.json")) {
    readCameraInfo(path);
  } else if (file == std::string("models_info.json")) {
    readModelsInfo(path);
  } else if (file == std::string("scene_gt_info.json")) {
    readSceneGtInfo(path);
  } else {
    readTargets(path);
  }
}

TEST(BopHostile, EveryBadFileIsRefusedWithItsFileFieldAndValue) {
  const auto dir = test::scratchDir();
  int row = 0;
  for (const HostileCase& c : hostileCases()) {
    const std::string path = (dir / (std::to_string(row++) + "_" + c.file)).string();
    std::ofstream(path) << c.text;
    const std::string message = test::inputErrorOf([&] { read(c.file, path); });
    EXPECT_NE(message.find(path), std::string::npos) << "row " << row << ": " << message;
    for (const std::string& part : c.expected)
      EXPECT_NE(message.find(part), std::string::npos) << "row " << row << " lacks '" << part << "': " << message;
    EXPECT_LT(message.size(), 400u) << "row " << row << ": the message echoes too much";
  }
}

}  // namespace
}  // namespace poseservo::bop
