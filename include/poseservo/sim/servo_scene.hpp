#pragma once
/// What the simulated servo runs share, built once for the threaded runtime (panda_servo) and the
/// virtual-time loop (runServoVirtual): the object on a table straight ahead of the hand camera at
/// the start pose, its scripted motion, a bar that can occlude it, the camera, the tracker's view
/// model and the localizer (recorded CosyPose errors replayed on the ground truth, or the mesh-only
/// PPF localizer on the frames), with an optional outage.
#include <cstdint>
#include <memory>
#include <string>

#include <Eigen/Core>

#include "poseservo/core/camera.hpp"
#include "poseservo/core/se3.hpp"
#include "poseservo/geometry/mesh.hpp"
#include "poseservo/perception/localizer.hpp"
#include "poseservo/perception/olt.hpp"
#include "poseservo/perception/ppf_localizer.hpp"
#include "poseservo/perception/view_model.hpp"
#include "poseservo/render/renderer.hpp"
#include "poseservo/robot/model.hpp"
#include "poseservo/sim/mujoco_camera.hpp"

namespace poseservo {

class ConfigMap;

/// Scripted motion of the object in the robot base frame B, from its start pose.
struct ObjectMotionConfig {
  /// still | drift (slow circle) | handheld (drift + tremor) | linear (amplitude/period m/s along
  /// base x) | steps
  std::string motion = "drift";
  double amplitude = 0.04;  ///< m (drift radius, step size)
  double period = 8.0;      ///< s (drift circle, time between steps)
};
void readConfig(ConfigMap& map, ObjectMotionConfig& config);
/// Throws InvalidArgument for an unknown motion name.
SE3d objectPose(const ObjectMotionConfig& config, const SE3d& X_BO_start, double t);

struct ServoSceneConfig {
  std::string object_name = "textured_box";  ///< built-in object or mesh path (metres)
  ObjectMotionConfig object{"still"};
  double object_distance = 0.5;  ///< m in front of the camera at the start pose
  CameraIntrinsics camera = smallCamera();
  bool perception = true;            ///< build the view model and the localizer
  std::string localizer = "replay";  ///< "replay": ground truth + recorded errors; "ppf": mesh-only
  /// Who renders the camera's images: "own" (render/renderer.hpp) or "mujoco" (sim/mujoco_camera.hpp:
  /// the same object, bar and table in MuJoCo, headless through EGL); the sensor models apply to both.
  std::string renderer = "own";
  double localizer_latency = 0.25;  ///< s per replayed localization (slept in real time, modelled in virtual)
  std::string localizer_errors{};   ///< ycbv_keyframe_poses folder; empty: defaultLocalizerErrors()
  double outage_from = -1, outage_to = -1;  ///< s: the localizer finds nothing on frames captured then
  ViewModelConfig view_model{};
  std::string view_model_cache{};  ///< file; empty: build every run
  std::string ppf_model_cache{};   ///< file; empty: build every run
  static CameraIntrinsics smallCamera() {
    CameraIntrinsics c;
    c.width = 320, c.height = 240, c.fx = c.fy = 300, c.cx = 159.5, c.cy = 119.5;
    return c;
  }
};

class ServoScene {
 public:
  /// `model`'s frame `camera_frame` at q0 is the start view. Loads the object and builds (or
  /// loads from the caches) the view and PPF models when `config.perception`.
  ServoScene(const robot::Modeld& model, const std::string& camera_frame, const Eigen::VectorXd& q0,
             const ServoSceneConfig& config);
  ServoScene(const ServoScene&) = delete;
  ServoScene& operator=(const ServoScene&) = delete;

  const ServoSceneConfig& config() const { return config_; }
  const SE3d& X_BC0() const { return X_BC0_; }
  const SE3d& X_BO0() const { return X_BO0_; }
  /// The start view: the camera in the object frame.
  const SE3d& X_OC0() const { return X_OC0_; }
  SE3d objectPose(double t) const { return poseservo::objectPose(config_.object, X_BO0_, t); }
  const PinholeCamerad& camera() const { return camera_; }
  /// z of the table's top in B, m (the object's lowest point at the start).
  double tableTop() const { return table_top_; }
  const std::shared_ptr<const TriangleMesh>& mesh() const { return mesh_; }
  /// The tracker's model of the object (obj_id 1); null without perception.
  const std::shared_ptr<const ViewModel>& viewModel() const { return view_model_; }
  ViewModelLookup viewModels() const;

  /// Moves the object (and the occluder, while `occluded`) to where they are at time t, seen
  /// from X_BC, and renders colour + depth with the sensor models (seeded by `frame_seed`).
  void render(double t, const SE3d& X_BC, std::uint64_t frame_seed, bool occluded, double occlusion_phase,
              RenderImages& images);

  /// The localizer for the threaded runtime (replay or PPF, with the outage). Before each frame
  /// reaches OLT, `observe` must get its index and ground truth (the replay answers from it).
  Localizer& localizer() { return *chosen_; }
  void observe(std::uint64_t frame_index, double capture_time, const SE3d& X_CO_true);
  /// Virtual time: the answer for frame `frame_index` (`frame`: its images, for the PPF localizer).
  std::vector<Detection> answer(std::uint64_t frame_index, const RgbdFrame* frame);

 private:
  class Chosen;
  ServoSceneConfig config_;
  SE3d X_BC0_, X_BO0_, X_OC0_;
  double table_top_ = 0.0;
  PinholeCamerad camera_;
  std::shared_ptr<const TriangleMesh> mesh_;
  std::shared_ptr<const ViewModel> view_model_;
  RenderScene scene_;
  Renderer renderer_;
  std::unique_ptr<MujocoRenderer> mujoco_;  ///< when config.renderer == "mujoco"
  std::shared_ptr<const TriangleMesh> bar_;
  int object_instance_ = -1, occluder_ = -1;
  std::unique_ptr<ReplayLocalizer> replay_;
  std::unique_ptr<PpfLocalizer> ppf_;
  std::unique_ptr<Localizer> chosen_;
};

}  // namespace poseservo
