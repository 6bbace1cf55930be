// Hostile BOP JSON files and results CSVs, generated: a valid file, then each field replaced by
// every value its kind forbids.
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "hostile/hostile_case.hpp"
#include "poseservo/dataset/bop.hpp"

namespace poseservo::hostile {
namespace {

using json = nlohmann::json;

/// What a field holds; each kind has the values it must refuse.
enum class Kind {
  id0,
  id1,
  count,
  positive,
  length,
  fraction,
  pixels,
  side,
  rotation,
  translation,
  intrinsics,
  box
};

std::vector<std::pair<std::string, json>> badValues(Kind kind) {
  const json I = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  std::vector<std::pair<std::string, json>> common = {
      {"a string", "1"}, {"null", nullptr}, {"an object", json::object()}, {"true", true}};
  std::vector<std::pair<std::string, json>> specific;
  switch (kind) {
    case Kind::id0:
      specific = {{"-1", -1}, {"1.5", 1.5}, {"2^32+1", 4294967297LL}, {"1e20", 1e20}, {"a list", {1}}};
      break;
    case Kind::id1:
      specific = {{"0", 0}, {"-3", -3}, {"2.5", 2.5}, {"2^31", 2147483648LL}, {"a list", {1}}};
      break;
    case Kind::count:
      specific = {{"0", 0}, {"-1", -1}, {"2.5", 2.5}, {"2^40", 1099511627776LL}};
      break;
    case Kind::positive:
      specific = {{"0", 0}, {"-1", -1}, {"1e300", 1e300}, {"-1e300", -1e300}, {"a list", {1}}};
      break;
    case Kind::length:  // >= 0: a flat model has one size 0
      specific = {{"-1", -1}, {"1e300", 1e300}, {"-1e300", -1e300}, {"a list", {1}}};
      break;
    case Kind::fraction:
      specific = {{"-0.1", -0.1}, {"1.5", 1.5}, {"1e308", 1e308}};
      break;
    case Kind::pixels:
      specific = {{"-10", -10}, {"1.5", 1.5}, {"2^32", 4294967296LL}};
      break;
    case Kind::side:
      specific = {{"0", 0}, {"-640", -640}, {"4294968000", 4294968000LL}, {"100000", 100000}, {"1.5", 1.5}};
      break;
    case Kind::rotation:
      specific = {{"zeros", json(std::vector<double>(9, 0.0))},
                  {"2 I", {2, 0, 0, 0, 2, 0, 0, 0, 2}},
                  {"a reflection", {-1, 0, 0, 0, 1, 0, 0, 0, 1}},
                  {"1.001 I", {1.001, 0, 0, 0, 1, 0, 0, 0, 1}},
                  {"8 numbers", {1, 0, 0, 0, 1, 0, 0, 0}},
                  {"10 numbers", {1, 0, 0, 0, 1, 0, 0, 0, 1, 0}},
                  {"a string inside", {1, 0, 0, 0, "1", 0, 0, 0, 1}},
                  {"a 3x3 list of lists", {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}}};
      break;
    case Kind::translation:
      specific = {{"1e308", {0, 0, 1e308}},
                  {"-1e6 mm", {-1e6, 0, 0}},
                  {"2 numbers", {0, 0}},
                  {"4 numbers", {0, 0, 0, 0}},
                  {"a null inside", {0, nullptr, 500}}};
      break;
    case Kind::intrinsics:
      specific = {{"fx 0", {0, 0, 320, 0, 500, 240, 0, 0, 1}},
                  {"fx -500", {-500, 0, 320, 0, 500, 240, 0, 0, 1}},
                  {"fy 1e12", {500, 0, 320, 0, 1e12, 240, 0, 0, 1}},
                  {"last row 0 0 2", {500, 0, 320, 0, 500, 240, 0, 0, 2}},
                  {"row 1 not 0", {500, 0, 320, 7, 500, 240, 0, 0, 1}},
                  {"cx 1e9", {500, 0, 1e9, 0, 500, 240, 0, 0, 1}},
                  {"8 numbers", {500, 0, 320, 0, 500, 240, 0, 0}}};
      break;
    case Kind::box:
      specific = {{"3 numbers", {0, 0, 1}},           {"a string inside", {0, "0", 1, 1}},
                  {"1.5 inside", {0, 0, 1.5, 1}},     {"width -5", {0, 0, -5, 1}},
                  {"1e300 inside", {0, 0, 1e300, 1}}, {"-1 -1 -1 0", {-1, -1, -1, 0}}};
      break;
  }
  if (kind == Kind::rotation || kind == Kind::translation || kind == Kind::intrinsics || kind == Kind::box)
    common.pop_back();  // 'true' adds nothing for lists beyond 'a string'
  specific.insert(specific.end(), common.begin(), common.end());
  return specific;
}

struct BopFile {
  const char* name;
  json valid;
  std::function<void(const std::string&)> read;
  /// JSON pointer of each checked field, its dotted name in messages, its kind, and whether it
  /// is required (a missing one must be an error).
  struct Field {
    const char* pointer;
    const char* dotted;
    Kind kind;
    bool required;
  };
  std::vector<Field> fields;
  /// Top-level keys that are not ids (the files keyed by im_id or obj_id).
  bool keyed = true;
};

std::vector<BopFile> bopFiles() {
  const json I = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  const json K = {500, 0, 320, 0, 500, 240, 0, 0, 1};
  return {
      {"scene_gt.json",
       {{"0", {{{"obj_id", 1}, {"cam_R_m2c", I}, {"cam_t_m2c", {0, 0, 500}}}}}},
       [](const std::string& p) { (void)bop::readSceneGt(p); },
       {{"/0/0/obj_id", "0[0].obj_id", Kind::id1, true},
        {"/0/0/cam_R_m2c", "0[0].cam_R_m2c", Kind::rotation, true},
        {"/0/0/cam_t_m2c", "0[0].cam_t_m2c", Kind::translation, true}}},
      {"scene_camera.json",
       {{"0", {{"cam_K", K}, {"depth_scale", 1.0}, {"cam_R_w2c", I}, {"cam_t_w2c", {0, 0, 0}}}}},
       [](const std::string& p) { (void)bop::readSceneCamera(p); },
       {{"/0/cam_K", "0.cam_K", Kind::intrinsics, true},
        {"/0/depth_scale", "0.depth_scale", Kind::positive, false},
        {"/0/cam_R_w2c", "0.cam_R_w2c", Kind::rotation, false},
        {"/0/cam_t_w2c", "0.cam_t_w2c", Kind::translation, false}}},
      {"camera.json",
       {{"cx", 320},
        {"cy", 240},
        {"depth_scale", 1},
        {"fx", 500},
        {"fy", 500},
        {"height", 480},
        {"width", 640}},
       [](const std::string& p) { (void)bop::readCameraInfo(p); },
       {{"/fx", "fx", Kind::positive, true},
        {"/fy", "fy", Kind::positive, true},
        {"/depth_scale", "depth_scale", Kind::positive, false},
        {"/width", "width", Kind::side, true},
        {"/height", "height", Kind::side, true}},
       false},
      {"models_info.json",
       {{"1",
         {{"diameter", 100},
          {"min_x", -50},
          {"min_y", -50},
          {"min_z", -50},
          {"size_x", 100},
          {"size_y", 100},
          {"size_z", 100}}}},
       [](const std::string& p) { (void)bop::readModelsInfo(p); },
       {{"/1/diameter", "1.diameter", Kind::positive, true},
        {"/1/size_x", "1.size_x", Kind::length, false},
        {"/1/size_y", "1.size_y", Kind::length, false},
        {"/1/size_z", "1.size_z", Kind::length, false}}},
      {"scene_gt_info.json",
       {{"0",
         {{{"bbox_obj", {0, 0, 10, 10}},
           {"bbox_visib", {0, 0, 10, 10}},
           {"px_count_all", 100},
           {"px_count_valid", 90},
           {"px_count_visib", 80},
           {"visib_fract", 0.8}}}}},
       [](const std::string& p) { (void)bop::readSceneGtInfo(p); },
       {{"/0/0/bbox_obj", "0[0].bbox_obj", Kind::box, false},
        {"/0/0/bbox_visib", "0[0].bbox_visib", Kind::box, false},
        {"/0/0/px_count_all", "0[0].px_count_all", Kind::pixels, false},
        {"/0/0/px_count_valid", "0[0].px_count_valid", Kind::pixels, false},
        {"/0/0/px_count_visib", "0[0].px_count_visib", Kind::pixels, false},
        {"/0/0/visib_fract", "0[0].visib_fract", Kind::fraction, true}}},
      {"test_targets_bop19.json",
       json::array({{{"scene_id", 1}, {"im_id", 2}, {"obj_id", 3}, {"inst_count", 1}}}),
       [](const std::string& p) { (void)bop::readTargets(p); },
       {{"/0/scene_id", "[0].scene_id", Kind::id0, true},
        {"/0/im_id", "[0].im_id", Kind::id0, true},
        {"/0/obj_id", "[0].obj_id", Kind::id1, true},
        {"/0/inst_count", "[0].inst_count", Kind::count, true}},
       false},
  };
}

}  // namespace

std::vector<HostileCase> bopJsonCases() {
  std::vector<HostileCase> cases;
  for (const BopFile& file : bopFiles()) {
    auto add = [&](const json& doc, const std::string& field, const std::string& what) {
      cases.push_back({file.name, file.name, doc.dump(), file.read, field, {}, 0});
      (void)what;
    };
    for (const auto& f : file.fields) {
      const json::json_pointer pointer(f.pointer);
      for (const auto& [what, value] : badValues(f.kind)) {
        json doc = file.valid;
        doc[pointer] = value;
        add(doc, f.dotted, what);
      }
      if (f.required) {
        json doc = file.valid;
        doc[pointer.parent_pointer()].erase(pointer.back());
        add(doc, f.dotted, "missing");
      }
    }
    if (file.keyed) {
      const std::string first = file.valid.begin().key();
      for (const char* key : {"-1", "x", "1.5", "4294967297", ""}) {
        json doc;
        doc[key] = file.valid[first];
        add(doc, key, "a key that is no id");
      }
      json duplicate_value = file.valid;
      duplicate_value[first] = 5;
      add(duplicate_value, first, "an entry that is a number");
    }
    for (const char* text : {"[", "{\"0\": [}", "\xff\xfe", "nul", "{\"0\": [1e999]}"})
      cases.push_back({file.name, file.name, text, file.read, "", {"invalid JSON"}, 0});
    cases.push_back({file.name,
                     file.name,
                     std::string(100000, '[') + std::string(100000, ']'),
                     file.read,
                     "",
                     {"nested deeper"},
                     0});
  }
  return cases;
}

std::vector<HostileCase> resultsCsvCases() {
  const std::vector<std::string> valid = {"1", "2", "3", "0.9", "1 0 0 0 1 0 0 0 1", "0 0 500", "0.05"};
  const std::vector<std::string> columns = {"scene_id", "im_id", "obj_id", "score", "R", "t", "time"};
  // Per column, values that must be refused.
  const std::vector<std::vector<std::string>> bad = {
      {"-1", "1.5", "x", "", "4294967297", "nan", "1 2"},
      {"-1", "2.5", "y", "", "1e20", "inf"},
      {"0", "-3", "3.5", "", "2147483648", "z"},
      {"", "nan", "inf", "high", "0.9 0.8"},
      {"", "0 0 0 0 0 0 0 0 0", "2 0 0 0 2 0 0 0 2", "-1 0 0 0 1 0 0 0 1", "1 0 0 0 1 0 0 0",
       "1 0 0 0 1 0 0 0 1 0", "1 0 0 0 x 0 0 0 1", std::string(5000, '1')},
      {"", "0 0", "0 0 1e308", "0 0 nan", "1e9 0 0", "0 0 500 1"},
      {"-5", "nan", "soon", "-0.5"}};
  std::vector<HostileCase> cases;
  auto read = [](const std::string& p) { (void)bop::readResults(p); };
  const std::string header = "scene_id,im_id,obj_id,score,R,t,time\n";
  auto row = [](std::vector<std::string> cells) {
    std::string line;
    for (std::size_t i = 0; i < cells.size(); ++i) line += (i ? "," : "") + cells[i];
    return line + "\n";
  };
  for (std::size_t c = 0; c < columns.size(); ++c) {
    for (const std::string& value : bad[c]) {
      std::vector<std::string> cells = valid;
      cells[c] = value;
      // The bad row is the third line: a valid row before it must not hide it.
      cases.push_back(
          {"results CSV", "results.csv", header + row(valid) + row(cells), read, columns[c], {}, 3});
    }
  }
  std::vector<std::string> six(valid.begin(), valid.end() - 1), eight = valid;
  eight.push_back("7");
  cases.push_back({"results CSV", "results.csv", header + row(six), read, "", {"7 comma-separated"}, 2});
  cases.push_back({"results CSV", "results.csv", header + row(eight), read, "", {"7 comma-separated"}, 2});
  cases.push_back(
      {"results CSV", "results.csv", header + std::string(100000, 'x') + "\n", read, "", {"characters"}, 2});
  cases.push_back({"results CSV", "results.csv", "scene,im\n", read, "", {"7 comma-separated"}, 1});
  return cases;
}

}  // namespace poseservo::hostile
