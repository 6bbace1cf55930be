#include "poseservo/dataset/bop.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <limits>
#include <numbers>
#include <set>
#include <sstream>
#include <tuple>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "bop_detail.hpp"
#include "poseservo/core/atomic_file.hpp"
#include "poseservo/core/error.hpp"

namespace poseservo::bop {

namespace {

using json = nlohmann::json;

using bop_detail::fail;

/// Deeper nesting than any BOP file has is refused while parsing (nlohmann's parser is iterative,
/// but copying or printing such a value recurses once per level).
constexpr int kMaxJsonDepth = 32;

json readJson(const std::string& path) {
  std::ifstream in(path);
  if (!in) fail(path, {}, "cannot open file");
  try {
    return json::parse(in, [&](int depth, json::parse_event_t, json&) {
      if (depth > kMaxJsonDepth)
        fail(path, {}, detail::concat("JSON nested deeper than ", kMaxJsonDepth, " levels"));
      return true;
    });
  } catch (const json::parse_error& e) {
    fail(path, {}, detail::concat("invalid JSON at byte ", e.byte, ": ", e.what()));
  } catch (const json::exception& e) {
    // A number beyond double's range (1e999) and other values the parser cannot hold.
    fail(path, {}, detail::concat("invalid JSON: ", e.what()));
  }
}

/// Text for an error message: at most 80 characters of it.
std::string brief(std::string text) {
  if (text.size() > 80) text = text.substr(0, 77) + "...";
  return text;
}
std::string brief(const json& value) { return brief(value.dump()); }

void writeJson(const std::string& path, const json& value) {
  writeFileAtomically(path, value.dump(1) + "\n");
}

// Typed access that names the file and the dotted key on failure.
struct Reader {
  const std::string& file;

  const json& at(const json& object, const std::string& key, const std::string& where) const {
    if (!object.is_object()) fail(file, where, "expected a JSON object");
    const auto it = object.find(key);
    if (it == object.end()) fail(file, join(where, key), "missing key");
    return *it;
  }
  static std::string join(const std::string& where, const std::string& key) {
    return where.empty() ? key : where + "." + key;
  }
  double number(const json& value, const std::string& where) const {
    if (!value.is_number()) fail(file, where, detail::concat("expected a number, got ", brief(value)));
    const double x = value.get<double>();
    if (!std::isfinite(x)) fail(file, where, "non-finite number");
    return x;
  }
  /// A number in [lo, hi].
  double number(const json& value, const std::string& where, double lo, double hi) const {
    const double x = number(value, where);
    if (x < lo || x > hi)
      fail(file, where, detail::concat("expected a number in [", lo, ", ", hi, "], got ", x));
    return x;
  }
  /// A number > 0 and at most hi.
  double positive(const json& value, const std::string& where, double hi) const {
    const double x = number(value, where);
    if (!(x > 0) || x > hi) fail(file, where, detail::concat("expected a number in (0, ", hi, "], got ", x));
    return x;
  }
  int integer(const json& value, const std::string& where, std::int64_t lo = std::numeric_limits<int>::min(),
              std::int64_t hi = std::numeric_limits<int>::max()) const {
    if (!value.is_number_integer())
      fail(file, where, detail::concat("expected an integer, got ", brief(value)));
    const bool huge = value.is_number_unsigned() &&
                      value.get<std::uint64_t>() > std::uint64_t(std::numeric_limits<std::int64_t>::max());
    const std::int64_t v = huge ? std::numeric_limits<std::int64_t>::max() : value.get<std::int64_t>();
    if (v < lo || v > hi)
      fail(file, where, detail::concat("expected an integer in [", lo, ", ", hi, "], got ", brief(value)));
    return int(v);
  }
  /// A rotation matrix, row-major: orthonormal to 1e-4 with determinant +1.
  Eigen::Matrix3d rotation(const json& value, const std::string& where) const {
    const Eigen::Matrix3d R = matrix3(value, where);
    const double off = (R * R.transpose() - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
    if (off > 1e-4 || R.determinant() < 0)
      fail(file, where,
           detail::concat("not a rotation matrix (|R Rᵀ − I| = ", off, ", det ", R.determinant(),
                          "): ", brief(value)));
    return R;
  }
  /// A translation in mm, each coordinate within 100 m.
  Eigen::Vector3d translationMm(const json& value, const std::string& where) const {
    const Eigen::Vector3d t = numbers(value, where, 3);
    if (t.cwiseAbs().maxCoeff() > 1e5)
      fail(file, where, detail::concat("translation beyond 100 m (values in mm): ", brief(value)));
    return t;
  }
  /// A pinhole K: fx, fy in (0, 1e6] px, no skew, last row (0, 0, 1), finite centre.
  Eigen::Matrix3d intrinsics(const json& value, const std::string& where) const {
    const Eigen::Matrix3d K = matrix3(value, where);
    if (!(K(0, 0) > 0 && K(0, 0) <= 1e6 && K(1, 1) > 0 && K(1, 1) <= 1e6) || K(1, 0) != 0 || K(2, 0) != 0 ||
        K(2, 1) != 0 || K(2, 2) != 1 || std::abs(K(0, 2)) > 1e6 || std::abs(K(1, 2)) > 1e6)
      fail(file, where,
           detail::concat("not a pinhole camera matrix (fx, fy in (0, 1e6] px, last row 0 0 1): ",
                          brief(value)));
    return K;
  }
  Eigen::VectorXd numbers(const json& value, const std::string& where, int count) const {
    if (!value.is_array() || int(value.size()) != count)
      fail(file, where, detail::concat("expected a list of ", count, " numbers, got ", brief(value)));
    Eigen::VectorXd out(count);
    for (int i = 0; i < count; ++i)
      out[i] = number(value[std::size_t(i)], detail::concat(where, "[", i, "]"));
    return out;
  }
  Eigen::Matrix3d matrix3(const json& value, const std::string& where) const {
    const Eigen::VectorXd v = numbers(value, where, 9);
    Eigen::Matrix3d M;
    M << v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8];
    return M;
  }
  int id(const std::string& key, const std::string& where) const {
    try {
      std::size_t used = 0;
      const int value = std::stoi(key, &used);
      if (used == key.size() && value >= 0) return value;
    } catch (const std::exception&) {
    }
    fail(file, join(where, key), "expected a non-negative integer id as key");
  }
};

json rowMajor(const Eigen::Matrix3d& M) {
  json out = json::array();
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) out.push_back(M(r, c));
  return out;
}
json list(const Eigen::Vector3d& v) { return json::array({v[0], v[1], v[2]}); }
json box(const Eigen::Vector4i& b) { return json::array({b[0], b[1], b[2], b[3]}); }

SE3d poseFromMm(const Eigen::Matrix3d& R, const Eigen::Vector3d& t_mm) {
  return SE3d(SO3d::projectFromMatrix(R), t_mm / 1000.0);
}

}  // namespace

// ---------------------------------------------------------------- models_info.json

ModelsInfo readModelsInfo(const std::string& path) {
  const json root = readJson(path);
  Reader r{path};
  if (!root.is_object()) fail(path, {}, "expected a JSON object keyed by obj_id");
  ModelsInfo out;
  for (const auto& [key, entry] : root.items()) {
    const int obj_id = r.id(key, "");
    ModelInfo info;
    info.diameter = r.positive(r.at(entry, "diameter", key), key + ".diameter", 1e5);  // mm
    const char* axes = "xyz";
    for (int k = 0; k < 3; ++k) {
      const std::string min_key = std::string("min_") + axes[k], size_key = std::string("size_") + axes[k];
      info.min[k] = r.number(r.at(entry, min_key, key), key + "." + min_key);
      info.size[k] = r.number(r.at(entry, size_key, key), key + "." + size_key, 0.0, 1e5);
    }
    if (entry.contains("symmetries_discrete")) {
      const json& list = entry["symmetries_discrete"];
      const std::string where = key + ".symmetries_discrete";
      if (!list.is_array()) fail(path, where, "expected a list of 4x4 matrices");
      for (std::size_t i = 0; i < list.size(); ++i) {
        const Eigen::VectorXd v = r.numbers(list[i], detail::concat(where, "[", i, "]"), 16);
        info.symmetries_discrete.push_back(
            Eigen::Map<const Eigen::Matrix<double, 4, 4, Eigen::RowMajor>>(v.data()));
      }
    }
    if (entry.contains("symmetries_continuous")) {
      const json& list = entry["symmetries_continuous"];
      const std::string where = key + ".symmetries_continuous";
      if (!list.is_array()) fail(path, where, "expected a list of {axis, offset}");
      for (std::size_t i = 0; i < list.size(); ++i) {
        const std::string item = detail::concat(where, "[", i, "]");
        ContinuousSymmetry sym;
        sym.axis = r.numbers(r.at(list[i], "axis", item), item + ".axis", 3);
        sym.offset = r.numbers(r.at(list[i], "offset", item), item + ".offset", 3);
        if (sym.axis.norm() < 1e-12) fail(path, item + ".axis", "zero symmetry axis");
        info.symmetries_continuous.push_back(sym);
      }
    }
    out[obj_id] = info;
  }
  return out;
}

void writeModelsInfo(const std::string& path, const ModelsInfo& info) {
  json root = json::object();
  for (const auto& [obj_id, m] : info) {
    json entry{{"diameter", m.diameter}, {"min_x", m.min.x()},   {"min_y", m.min.y()},  {"min_z", m.min.z()},
               {"size_x", m.size.x()},   {"size_y", m.size.y()}, {"size_z", m.size.z()}};
    if (!m.symmetries_discrete.empty()) {
      json list = json::array();
      for (const auto& S : m.symmetries_discrete) {
        json flat = json::array();
        for (int r = 0; r < 4; ++r)
          for (int c = 0; c < 4; ++c) flat.push_back(S(r, c));
        list.push_back(flat);
      }
      entry["symmetries_discrete"] = list;
    }
    if (!m.symmetries_continuous.empty()) {
      json list = json::array();
      for (const auto& s : m.symmetries_continuous)
        list.push_back({{"axis", bop::list(s.axis)}, {"offset", bop::list(s.offset)}});
      entry["symmetries_continuous"] = list;
    }
    root[std::to_string(obj_id)] = entry;
  }
  writeJson(path, root);
}

std::vector<SE3d> symmetryTransformations(const ModelInfo& info, double max_step) {
  require(max_step > 0.0, "symmetryTransformations: max_step must be positive");
  std::vector<SE3d> discrete{SE3d::identity()};
  for (const auto& S : info.symmetries_discrete)
    discrete.emplace_back(SO3d::projectFromMatrix(S.topLeftCorner<3, 3>()),
                          S.topRightCorner<3, 1>() / 1000.0);
  std::vector<SE3d> continuous{SE3d::identity()};
  for (const auto& sym : info.symmetries_continuous) {
    const int steps = int(std::ceil(std::numbers::pi / max_step));
    const double step = 2.0 * std::numbers::pi / steps;
    const Eigen::Vector3d offset = sym.offset / 1000.0;
    for (int i = 1; i < steps; ++i) {
      const SO3d R = SO3d::fromAngleAxis(i * step, sym.axis.normalized());
      continuous.emplace_back(R, offset - (R * offset));
    }
  }
  std::vector<SE3d> out;
  out.reserve(discrete.size() * continuous.size());
  for (const auto& d : discrete)
    for (const auto& c : continuous) out.push_back(c * d);
  return out;
}

// ---------------------------------------------------------------- scene_camera.json

std::optional<SE3d> CameraEntry::X_CW() const {
  if (!R_w2c || !t_w2c) return std::nullopt;
  return poseFromMm(*R_w2c, *t_w2c);
}

SceneCamera readSceneCamera(const std::string& path) {
  const json root = readJson(path);
  Reader r{path};
  if (!root.is_object()) fail(path, {}, "expected a JSON object keyed by im_id");
  SceneCamera out;
  for (const auto& [key, entry] : root.items()) {
    const int im_id = r.id(key, "");
    CameraEntry cam;
    cam.K = r.intrinsics(r.at(entry, "cam_K", key), key + ".cam_K");
    cam.depth_scale = r.positive(r.at(entry, "depth_scale", key), key + ".depth_scale", 1e3);
    if (entry.contains("cam_R_w2c")) cam.R_w2c = r.rotation(entry["cam_R_w2c"], key + ".cam_R_w2c");
    if (entry.contains("cam_t_w2c")) cam.t_w2c = r.translationMm(entry["cam_t_w2c"], key + ".cam_t_w2c");
    out[im_id] = cam;
  }
  return out;
}

void writeSceneCamera(const std::string& path, const SceneCamera& camera) {
  json root = json::object();
  for (const auto& [im_id, cam] : camera) {
    json entry{{"cam_K", rowMajor(cam.K)}, {"depth_scale", cam.depth_scale}};
    if (cam.R_w2c) entry["cam_R_w2c"] = rowMajor(*cam.R_w2c);
    if (cam.t_w2c) entry["cam_t_w2c"] = list(*cam.t_w2c);
    root[std::to_string(im_id)] = entry;
  }
  writeJson(path, root);
}

// ---------------------------------------------------------------- scene_gt.json

SE3d GtEntry::X_CO() const { return poseFromMm(R_m2c, t_m2c); }

GtEntry GtEntry::fromPose(int obj_id, const SE3d& X_CO) {
  X_CO.requireFinite("bop::GtEntry::fromPose: X_CO");
  GtEntry e;
  e.obj_id = obj_id;
  e.R_m2c = X_CO.rotationMatrix();
  e.t_m2c = 1000.0 * X_CO.translation();
  return e;
}

SceneGt readSceneGt(const std::string& path) {
  const json root = readJson(path);
  Reader r{path};
  if (!root.is_object()) fail(path, {}, "expected a JSON object keyed by im_id");
  SceneGt out;
  for (const auto& [key, list] : root.items()) {
    if (!list.is_array()) fail(path, key, "expected a list of instances");
    auto& entries = out[r.id(key, "")];
    for (std::size_t i = 0; i < list.size(); ++i) {
      const std::string item = detail::concat(key, "[", i, "]");
      GtEntry e;
      e.obj_id = r.integer(r.at(list[i], "obj_id", item), item + ".obj_id", 1);
      e.R_m2c = r.rotation(r.at(list[i], "cam_R_m2c", item), item + ".cam_R_m2c");
      e.t_m2c = r.translationMm(r.at(list[i], "cam_t_m2c", item), item + ".cam_t_m2c");
      entries.push_back(e);
    }
  }
  return out;
}

void writeSceneGt(const std::string& path, const SceneGt& gt) {
  json root = json::object();
  for (const auto& [im_id, entries] : gt) {
    json list = json::array();
    for (const auto& e : entries)
      list.push_back(
          {{"cam_R_m2c", rowMajor(e.R_m2c)}, {"cam_t_m2c", bop::list(e.t_m2c)}, {"obj_id", e.obj_id}});
    root[std::to_string(im_id)] = list;
  }
  writeJson(path, root);
}

// ---------------------------------------------------------------- scene_gt_info.json

SceneGtInfo readSceneGtInfo(const std::string& path) {
  const json root = readJson(path);
  Reader r{path};
  if (!root.is_object()) fail(path, {}, "expected a JSON object keyed by im_id");
  SceneGtInfo out;
  for (const auto& [key, instances] : root.items()) {
    if (!instances.is_array()) fail(path, key, "expected a list of instances");
    auto& entries = out[r.id(key, "")];
    const json& list = instances;  // a structured binding cannot be captured before C++20 in Clang 14
    for (std::size_t i = 0; i < list.size(); ++i) {
      const std::string item = detail::concat(key, "[", i, "]");
      GtInfoEntry e;
      // [x, y, width, height] in whole pixels, or -1 -1 -1 -1 for an object nothing of is seen.
      auto boxAt = [&](const char* name) {
        const std::string where = item + "." + name;
        const json& value = r.at(list[i], name, item);
        if (!value.is_array() || value.size() != 4)
          fail(path, where, "expected a list of 4 integers [x, y, width, height], got " + brief(value));
        Eigen::Vector4i b;
        for (int k = 0; k < 4; ++k)
          b[k] = r.integer(value[std::size_t(k)], detail::concat(where, "[", k, "]"), -1000000, 1000000);
        if (b != Eigen::Vector4i::Constant(-1) && (b[2] < 0 || b[3] < 0))
          fail(path, where, "width and height must be >= 0 (or the box -1 -1 -1 -1), got " + brief(value));
        return b;
      };
      e.bbox_obj = boxAt("bbox_obj");
      e.bbox_visib = boxAt("bbox_visib");
      e.px_count_all = r.integer(r.at(list[i], "px_count_all", item), item + ".px_count_all", 0);
      e.px_count_valid = r.integer(r.at(list[i], "px_count_valid", item), item + ".px_count_valid", 0);
      e.px_count_visib = r.integer(r.at(list[i], "px_count_visib", item), item + ".px_count_visib", 0);
      e.visib_fract = r.number(r.at(list[i], "visib_fract", item), item + ".visib_fract", 0.0, 1.0);
      entries.push_back(e);
    }
  }
  return out;
}

void writeSceneGtInfo(const std::string& path, const SceneGtInfo& info) {
  json root = json::object();
  for (const auto& [im_id, entries] : info) {
    json list = json::array();
    for (const auto& e : entries)
      list.push_back({{"bbox_obj", box(e.bbox_obj)},
                      {"bbox_visib", box(e.bbox_visib)},
                      {"px_count_all", e.px_count_all},
                      {"px_count_valid", e.px_count_valid},
                      {"px_count_visib", e.px_count_visib},
                      {"visib_fract", e.visib_fract}});
    root[std::to_string(im_id)] = list;
  }
  writeJson(path, root);
}

namespace {
Eigen::Vector4i boundingBox(const cv::Mat& mask, int offset) {
  int x0 = mask.cols, y0 = mask.rows, x1 = -1, y1 = -1;
  for (int y = 0; y < mask.rows; ++y) {
    const uchar* row = mask.ptr<uchar>(y);
    for (int x = 0; x < mask.cols; ++x)
      if (row[x]) x0 = std::min(x0, x), x1 = std::max(x1, x), y0 = std::min(y0, y), y1 = std::max(y1, y);
  }
  if (x1 < 0) return Eigen::Vector4i::Constant(-1);
  return Eigen::Vector4i(x0 - offset, y0 - offset, x1 - x0 + 1, y1 - y0 + 1);
}
}  // namespace

GtInfoEntry computeGtInfo(const cv::Mat& mask_all, int margin, const cv::Mat& mask_visib,
                          const cv::Mat& depth) {
  require(mask_all.type() == CV_8U && mask_visib.type() == CV_8U && depth.type() == CV_32F,
          "computeGtInfo: masks must be CV_8U and depth CV_32F");
  require(margin >= 0 && mask_all.cols == mask_visib.cols + 2 * margin &&
              mask_all.rows == mask_visib.rows + 2 * margin,
          "computeGtInfo: mask_all must be the image enlarged by ", margin, " pixels on each side");
  require(depth.size() == mask_visib.size(), "computeGtInfo: depth and mask_visib sizes differ");
  GtInfoEntry e;
  e.px_count_all = cv::countNonZero(mask_all);
  const cv::Mat inside = mask_all(cv::Rect(margin, margin, mask_visib.cols, mask_visib.rows));
  for (int y = 0; y < inside.rows; ++y)
    for (int x = 0; x < inside.cols; ++x)
      if (inside.at<uchar>(y, x) && depth.at<float>(y, x) > 0.f) ++e.px_count_valid;
  const cv::Mat visible = mask_visib & inside;  // outside the silhouette: not visible
  e.px_count_visib = cv::countNonZero(visible);
  e.visib_fract = e.px_count_all > 0 ? double(e.px_count_visib) / e.px_count_all : 0.0;
  e.bbox_obj = boundingBox(mask_all, margin);
  e.bbox_visib = boundingBox(visible, 0);
  return e;
}

// ---------------------------------------------------------------- test_targets_bop19.json

std::vector<Target> readTargets(const std::string& path) {
  const json root = readJson(path);
  Reader r{path};
  if (!root.is_array()) fail(path, {}, "expected a list of targets");
  std::vector<Target> out;
  for (std::size_t i = 0; i < root.size(); ++i) {
    const std::string item = detail::concat("[", i, "]");
    Target t;
    t.scene_id = r.integer(r.at(root[i], "scene_id", item), item + ".scene_id", 0);
    t.im_id = r.integer(r.at(root[i], "im_id", item), item + ".im_id", 0);
    t.obj_id = r.integer(r.at(root[i], "obj_id", item), item + ".obj_id", 1);
    t.inst_count = r.integer(r.at(root[i], "inst_count", item), item + ".inst_count", 1);
    out.push_back(t);
  }
  // One target per (scene, image, object): a repeated one would be scored twice.
  std::set<std::tuple<int, int, int>> seen;
  for (std::size_t i = 0; i < out.size(); ++i)
    if (!seen.insert({out[i].scene_id, out[i].im_id, out[i].obj_id}).second)
      fail(path, detail::concat("[", i, "]"),
           detail::concat("duplicate target: scene ", out[i].scene_id, ", image ", out[i].im_id, ", object ",
                          out[i].obj_id));
  return out;
}

void writeTargets(const std::string& path, const std::vector<Target>& targets) {
  json root = json::array();
  for (const auto& t : targets)
    root.push_back(
        {{"im_id", t.im_id}, {"inst_count", t.inst_count}, {"obj_id", t.obj_id}, {"scene_id", t.scene_id}});
  writeJson(path, root);
}

std::vector<Target> targetsFromGt(int scene_id, const SceneGt& gt, const SceneGtInfo& info,
                                  double min_visib) {
  std::vector<Target> out;
  for (const auto& [im_id, entries] : gt) {
    const auto it = info.find(im_id);
    require(it != info.end() && it->second.size() == entries.size(),
            "targetsFromGt: scene_gt_info does not match ", "scene_gt for image ", im_id);
    std::map<int, int> count;
    for (std::size_t i = 0; i < entries.size(); ++i)
      if (it->second[i].visib_fract >= min_visib) ++count[entries[i].obj_id];
    for (const auto& [obj_id, n] : count) out.push_back({scene_id, im_id, obj_id, n});
  }
  return out;
}

// ---------------------------------------------------------------- results CSV

SE3d Result::X_CO() const { return poseFromMm(R, t); }

namespace {

/// One results row's cells, parsed and checked; failures name the file, line and column.
struct ResultRowParser {
  const std::string& path;
  int line_no;
  const std::vector<std::string>& cells;
  static constexpr const char* kColumns[] = {"scene_id", "im_id", "obj_id", "score", "R", "t", "time"};

  [[noreturn]] void failAt(int column, const std::string& message) const {
    throw InputError(SourceLocation{path, line_no, kColumns[column]}, message);
  }
  std::string cell(int column) const { return "'" + brief(cells[std::size_t(column)]) + "'"; }
  std::vector<double> numbers(int column, int count) const {
    std::stringstream values(cells[std::size_t(column)]);
    std::vector<double> v;
    for (double x; int(v.size()) <= count && values >> x;) v.push_back(x);
    if (!values.eof() || int(v.size()) != count)
      failAt(column, detail::concat("expected ", count, " space-separated numbers, got ", cell(column)));
    for (double x : v)
      if (!std::isfinite(x)) failAt(column, "non-finite number: " + cell(column));
    return v;
  }
  int id(int column, int lowest) const {
    const double v = numbers(column, 1)[0];
    if (v != std::floor(v)) failAt(column, "expected an integer, got " + cell(column));
    // Checked before the conversion: a double beyond int's range does not convert.
    if (v < lowest || v > std::numeric_limits<int>::max())
      failAt(column, detail::concat("expected an id in [", lowest, ", ", std::numeric_limits<int>::max(),
                                    "], got ", cell(column)));
    return int(v);
  }
  Result parse() const {
    if (cells.size() != 7)
      throw InputError(
          SourceLocation{path, line_no, {}},
          detail::concat("expected 7 comma-separated columns (scene_id,im_id,obj_id,score,R,t,time), got ",
                         cells.size()));
    Result r;
    r.scene_id = id(0, 0);
    r.im_id = id(1, 0);
    r.obj_id = id(2, 1);
    r.score = numbers(3, 1)[0];
    const auto R = numbers(4, 9);
    r.R = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(R.data());
    const double off = (r.R * r.R.transpose() - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
    if (off > 1e-4 || r.R.determinant() < 0)
      failAt(4, detail::concat("not a rotation matrix (|R Rᵀ − I| = ", off, ", det ", r.R.determinant(),
                               "): ", cell(4)));
    const auto t = numbers(5, 3);
    r.t = Eigen::Vector3d(t[0], t[1], t[2]);
    if (r.t.cwiseAbs().maxCoeff() > 1e5) failAt(5, "translation beyond 100 m (values in mm): " + cell(5));
    r.time = numbers(6, 1)[0];
    // BOP: the time in seconds, or -1 when it was not measured.
    if (r.time < 0 && r.time != -1) failAt(6, "expected a time >= 0 s or -1 (unknown), got " + cell(6));
    return r;
  }
};

/// Longest results line read: 7 numbers' worth is ~400 characters.
constexpr std::size_t kMaxResultLine = 4096;

}  // namespace

std::vector<Result> readResults(const std::string& path) {
  std::ifstream in(path);
  if (!in) fail(path, {}, "cannot open file");
  std::vector<Result> out;
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (line.size() > kMaxResultLine)
      throw InputError(SourceLocation{path, line_no, {}},
                       detail::concat("line of ", line.size(), " characters (at most ", kMaxResultLine, ")"));
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty()) continue;
    std::vector<std::string> cells;
    std::stringstream ss(line);
    for (std::string cell; std::getline(ss, cell, ',');) cells.push_back(cell);
    if (line_no == 1 && !cells.empty() && cells[0] == "scene_id") continue;  // header
    out.push_back(ResultRowParser{path, line_no, cells}.parse());
  }
  return out;
}

void writeResults(const std::string& path, const std::vector<Result>& results) {
  std::ostringstream out;
  out << "scene_id,im_id,obj_id,score,R,t,time\n";
  char buffer[32];
  auto put = [&](double x) {
    std::snprintf(buffer, sizeof buffer, "%.17g", x);  // exact round trip
    out << buffer;
  };
  for (const auto& r : results) {
    out << r.scene_id << ',' << r.im_id << ',' << r.obj_id << ',';
    put(r.score);
    out << ',';
    for (int k = 0; k < 9; ++k) {
      if (k) out << ' ';
      put(r.R(k / 3, k % 3));
    }
    out << ',';
    for (int k = 0; k < 3; ++k) {
      if (k) out << ' ';
      put(r.t[k]);
    }
    out << ',';
    put(r.time);
    out << '\n';
  }
  writeFileAtomically(path, out.str());
}

// ---------------------------------------------------------------- camera.json

CameraInfo readCameraInfo(const std::string& path) {
  const json root = readJson(path);
  Reader r{path};
  CameraInfo info;
  info.intrinsics.fx = r.positive(r.at(root, "fx", ""), "fx", 1e6);
  info.intrinsics.fy = r.positive(r.at(root, "fy", ""), "fy", 1e6);
  info.intrinsics.cx = r.number(r.at(root, "cx", ""), "cx", -1e6, 1e6);
  info.intrinsics.cy = r.number(r.at(root, "cy", ""), "cy", -1e6, 1e6);
  info.intrinsics.width = r.integer(r.at(root, "width", ""), "width", 1, 16384);
  info.intrinsics.height = r.integer(r.at(root, "height", ""), "height", 1, 16384);
  info.depth_scale = r.positive(r.at(root, "depth_scale", ""), "depth_scale", 1e3);
  return info;
}

void writeCameraInfo(const std::string& path, const CameraInfo& info) {
  const auto& k = info.intrinsics;
  writeJson(path, json{{"cx", k.cx},
                       {"cy", k.cy},
                       {"depth_scale", info.depth_scale},
                       {"fx", k.fx},
                       {"fy", k.fy},
                       {"height", k.height},
                       {"width", k.width}});
}

}  // namespace poseservo::bop
