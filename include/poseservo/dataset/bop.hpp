#pragma once
/// Reader and writer of the BOP dataset format (bop.felk.cvut.cz): models_info.json, per scene
/// rgb/ depth/ mask/ mask_visib/ + scene_camera.json, scene_gt.json, scene_gt_info.json,
/// test_targets_bop19.json, and the results CSV of the BOP challenge.
///
/// The structs hold the numbers exactly as the files do (millimetres, row-major rotations), so
/// that write -> read is exact; pose() / fromPose() convert to SE3d in metres. Every reader
/// throws InputError naming the file and the key (or CSV line and column) that is wrong.
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "poseservo/core/camera.hpp"
#include "poseservo/core/se3.hpp"

namespace poseservo::bop {

/// A continuous symmetry: rotation about `axis` through `offset` (mm).
struct ContinuousSymmetry {
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();
  bool operator==(const ContinuousSymmetry&) const = default;
};

/// One entry of models_info.json (lengths in mm).
struct ModelInfo {
  double diameter = 0.0;
  Eigen::Vector3d min = Eigen::Vector3d::Zero();     ///< min_x, min_y, min_z
  Eigen::Vector3d size = Eigen::Vector3d::Zero();    ///< size_x, size_y, size_z
  std::vector<Eigen::Matrix4d> symmetries_discrete;  ///< 4x4, translation in mm
  std::vector<ContinuousSymmetry> symmetries_continuous;
  bool operator==(const ModelInfo&) const = default;
};
using ModelsInfo = std::map<int, ModelInfo>;  ///< by obj_id
ModelsInfo readModelsInfo(const std::string& path);
void writeModelsInfo(const std::string& path, const ModelsInfo& info);

/// The symmetry transformations of an object as poses in metres (X_OO' with p_O = X_OO' p_O'):
/// every product of {identity, discrete ones} with {identity, the continuous rotations discretised
/// into n = ceil(pi / max_step) steps of 2 pi / n}, as the BOP protocol does (n = 315 for 0.01).
std::vector<SE3d> symmetryTransformations(const ModelInfo& info, double max_angle_step = 0.01);

/// One image of scene_camera.json.
struct CameraEntry {
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();  ///< cam_K
  double depth_scale = 1.0;                         ///< depth[mm] = png value * depth_scale
  std::optional<Eigen::Matrix3d> R_w2c;             ///< cam_R_w2c
  std::optional<Eigen::Vector3d> t_w2c;             ///< cam_t_w2c, mm
  bool operator==(const CameraEntry&) const = default;
  /// X_CW (camera from world) in metres, if the file has it.
  std::optional<SE3d> X_CW() const;
};
using SceneCamera = std::map<int, CameraEntry>;  ///< by im_id

/// One ground-truth instance of scene_gt.json.
struct GtEntry {
  int obj_id = 0;
  Eigen::Matrix3d R_m2c = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t_m2c = Eigen::Vector3d::Zero();  ///< mm
  bool operator==(const GtEntry&) const = default;
  SE3d X_CO() const;  ///< metres
  static GtEntry fromPose(int obj_id, const SE3d& X_CO);
};
using SceneGt = std::map<int, std::vector<GtEntry>>;  ///< by im_id, instances in order

/// One instance of scene_gt_info.json (same order as scene_gt). Boxes are [x, y, width, height];
/// [-1, -1, -1, -1] when empty.
struct GtInfoEntry {
  Eigen::Vector4i bbox_obj = Eigen::Vector4i::Constant(-1);
  Eigen::Vector4i bbox_visib = Eigen::Vector4i::Constant(-1);
  int px_count_all = 0;    ///< pixels of the object alone, also outside the image
  int px_count_valid = 0;  ///< of those inside the image, the ones with valid depth
  int px_count_visib = 0;  ///< pixels where the object is the visible surface
  double visib_fract = 0.0;
  bool operator==(const GtInfoEntry&) const = default;
};
using SceneGtInfo = std::map<int, std::vector<GtInfoEntry>>;

SceneCamera readSceneCamera(const std::string& path);
void writeSceneCamera(const std::string& path, const SceneCamera& camera);
SceneGt readSceneGt(const std::string& path);
void writeSceneGt(const std::string& path, const SceneGt& gt);
SceneGtInfo readSceneGtInfo(const std::string& path);
void writeSceneGtInfo(const std::string& path, const SceneGtInfo& info);

/// The statistics of one instance from its full silhouette (`mask_all`, drawn on a canvas that
/// extends `margin` pixels beyond the image on every side), its visible mask (image-sized, 8-bit)
/// and the image's depth (0 = invalid). A visible pixel outside the full silhouette (two renders
/// differing along an edge) is not counted, so visib_fract <= 1.
GtInfoEntry computeGtInfo(const cv::Mat& mask_all, int margin, const cv::Mat& mask_visib,
                          const cv::Mat& depth);

/// An entry of test_targets_bop19.json.
struct Target {
  int scene_id = 0, im_id = 0, obj_id = 0, inst_count = 0;
  bool operator==(const Target&) const = default;
};
std::vector<Target> readTargets(const std::string& path);
void writeTargets(const std::string& path, const std::vector<Target>& targets);
/// BOP-19 targets of one scene: per image and object the instances with visib_fract >= min_visib_fract.
std::vector<Target> targetsFromGt(int scene_id, const SceneGt& gt, const SceneGtInfo& info,
                                  double min_visib_fract = 0.1);

/// A row of a BOP results CSV: scene_id,im_id,obj_id,score,R,t,time (R row-major, t in mm,
/// time in seconds, -1 if unknown).
struct Result {
  int scene_id = 0, im_id = 0, obj_id = 0;
  double score = 1.0;
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  double time = -1.0;
  bool operator==(const Result&) const = default;
  SE3d X_CO() const;
};
std::vector<Result> readResults(const std::string& path);
void writeResults(const std::string& path, const std::vector<Result>& results);

/// The dataset-wide camera.json: intrinsics (no distortion in BOP) and depth_scale.
struct CameraInfo {
  CameraIntrinsics intrinsics{};
  double depth_scale = 1.0;
};
CameraInfo readCameraInfo(const std::string& path);
void writeCameraInfo(const std::string& path, const CameraInfo& info);

/// Folder and file names of one scene: <root>/<split>/<scene_id:06d>/...
struct ScenePaths {
  std::string dir;
  std::string rgb(int im_id) const;
  std::string depth(int im_id) const;
  std::string mask(int im_id, int instance) const;
  std::string maskVisib(int im_id, int instance) const;
  std::string sceneCamera() const { return dir + "/scene_camera.json"; }
  std::string sceneGt() const { return dir + "/scene_gt.json"; }
  std::string sceneGtInfo() const { return dir + "/scene_gt_info.json"; }
};
ScenePaths scenePaths(const std::string& root, const std::string& split, int scene_id);
/// The ids of the scene folders under <root>/<split>, ascending. InputError naming the folder
/// when it does not exist or holds a folder whose name is not a scene id (000001, ...).
std::vector<int> listSceneIds(const std::string& root, const std::string& split);

/// Depth PNG (16-bit, value = depth_mm / depth_scale) from metres; throws if out of range.
void writeDepthPng(const std::string& path, const cv::Mat& depth_m, double depth_scale);
/// What a PNG's IHDR chunk declares.
struct PngHeader {
  cv::Size size;
  int bit_depth = 0;
  int color_type = 0;  ///< 0 grey, 2 RGB, 3 palette, 4 grey + alpha, 6 RGBA
};
/// CV_32F metres from a 16-bit grey depth PNG (value = depth_mm / depth_scale). The header is
/// checked before decoding: a PNG, 16-bit grey, and `expected` in size (empty: any size).
cv::Mat readDepthPng(const std::string& path, double depth_scale, cv::Size expected = {});
/// 8-bit BGR colour image (PNG, JPEG, ...), `expected` in size (empty: any); a PNG's declared
/// size is checked before decoding.
cv::Mat readColorImage(const std::string& path, cv::Size expected = {});
/// Frame `im_id`'s colour and (when `depth` is given) depth image, in metres with the frame's
/// depth scale from `cameras`: the colour image `expected` in size (camera.json's width x height;
/// empty: any), the depth image the colour image's size, the frame listed in scene_camera.json.
void readFrameImages(const ScenePaths& paths, const SceneCamera& cameras, int im_id, cv::Size expected,
                     cv::Mat& color, cv::Mat* depth);

}  // namespace poseservo::bop
