#pragma once
/// Synthetic RGB-D video sequences in the BOP format: objects on a table (none passing through
/// another: a placement whose footprint overlaps one made before moves outwards), distractors, an
/// occluder, a moving eye-in-hand-like camera with one of several motion profiles, rendered with
/// the project's renderer (or MuJoCo's, `renderer: mujoco`) and sensor models. Deterministic from
/// the seed.
#include <functional>
#include <string>
#include <vector>

#include "poseservo/core/camera.hpp"
#include "poseservo/core/se3.hpp"
#include "poseservo/render/renderer.hpp"
#include "poseservo/render/sensor.hpp"

namespace poseservo {

class ConfigMap;

/// How the camera (and the occluder) move.
enum class MotionProfile {
  slow,      ///< slow orbit like YCB-Video (about 14 deg/s)
  shake,     ///< slow orbit plus hand-held shake (4 mm, 0.8 deg, 1-5 Hz)
  fast,      ///< jerky jumps between random viewpoints: large inter-frame displacement
  occluder,  ///< slow orbit while a box passes between camera and objects
  leave,     ///< the view swings off the objects and back: they leave and re-enter the image
};
MotionProfile parseMotionProfile(const std::string& name);
std::string motionProfileName(MotionProfile profile);

inline RenderSettings withShadows() {
  RenderSettings settings;
  settings.shadows = true;
  return settings;
}

/// Everything a sequence is made of; readConfig keys = field names.
struct SyntheticSequenceConfig {
  std::vector<std::string> objects{"textured_box"};  ///< annotated objects: built-in names or mesh paths
  std::vector<std::string> distractors{};            ///< unannotated clutter on the table
  std::string mesh_unit = "m";                       ///< unit of mesh files given by path ("m" or "mm")
  std::string motion = "slow";                       ///< a MotionProfile name
  int frames = 300;
  double fps = 30.0;
  int seed = 1;
  int scene_id = 1;
  std::string split = "test";
  CameraIntrinsics camera{};  ///< default: 640x480, fx = fy = 600
  double distance = 0.6;      ///< m, camera to the objects
  bool motion_blur = true;
  int threads = 1;                        ///< render threads
  RenderSettings render = withShadows();  ///< lighting (shadows on)
  ColorSensorConfig color_sensor{};
  DepthSensorConfig depth_sensor{};
  double depth_scale = 0.1;  ///< mm per depth PNG unit (BOP YCB-V: 0.1)
  /// Who renders colour and depth: "own" (render/renderer.hpp) or "mujoco" (sim/mujoco_camera.hpp:
  /// MuJoCo's lighting and rasteriser, headless; it needs fx = fy and the principal point at the
  /// image centre). The annotations (masks, visible fractions) and the motion blur's labels come
  /// from the own renderer in both cases (the two silhouettes are the same; tests/sim).
  std::string renderer = "own";
};
void readConfig(ConfigMap& map, SyntheticSequenceConfig& config);

/// Camera pose X_WC and occluder pose X_WK at time t (s) of a profile, around the table point
/// `center_W` at `distance`. Deterministic for a seed; used by the writer and by tests.
struct SequenceMotion {
  MotionProfile profile = MotionProfile::slow;
  Eigen::Vector3d center_W = Eigen::Vector3d::Zero();
  double distance = 0.6;
  int seed = 1;
  SE3d cameraPose(double t) const;
  /// Occluder pose (only meaningful for MotionProfile::occluder): in front of the camera.
  SE3d occluderPose(double t) const;
};

/// Per-frame progress: (frames written, frames in all); called from the writer thread.
using ProgressCallback = std::function<void(int, int)>;
/// Polled before each frame is rendered: true ends the sequence there (e.g. on Ctrl-C); the
/// frames rendered so far are written with consistent tables.
using StopCallback = std::function<bool()>;

/// What was written.
struct SequenceSummary {
  std::string scene_dir;
  int frames = 0;
  double seconds = 0.0;
  double mean_visib_fract = 0.0;  ///< over annotated instances and frames
  bool stopped = false;           ///< `stop` ended it before config.frames
};

/// Writes <root>/models/ (obj_XXXXXX.ply in mm + textures, models_info.json), <root>/camera.json,
/// <root>/<split>/<scene_id>/{rgb,depth,mask,mask_visib}/ + scene_camera/gt/gt_info JSON and
/// <root>/test_targets_bop19.json. Object ids are 1.. in the order of `objects`. The calling
/// thread renders; a writer thread (fed by an SpscRingBuffer) adds blur and noise and writes the
/// files, so the two cores work at once.
SequenceSummary writeSyntheticSequence(const std::string& root, const SyntheticSequenceConfig& config,
                                       const ProgressCallback& progress = {}, const StopCallback& stop = {});

}  // namespace poseservo
