#include "poseservo/sim/servo_scene.hpp"

#include <cmath>

#include "poseservo/core/config.hpp"
#include "poseservo/core/error.hpp"
#include "poseservo/geometry/primitives.hpp"
#include "poseservo/render/sensor.hpp"
#include "poseservo/robot/kinematics.hpp"

namespace poseservo {

void readConfig(ConfigMap& map, ObjectMotionConfig& c) {
  map.field("motion", c.motion)
      .field("amplitude", c.amplitude)
      .field("period", c.period, Range::positive(1000000.0));
}

// ---- Object motion -----------------------------------------------------------------------------

SE3d objectPose(const ObjectMotionConfig& c, const SE3d& X_BO_start, double t) {
  const double w = 2.0 * M_PI / std::max(1e-6, c.period);
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();
  double yaw = 0.0;
  if (c.motion == "still") {
  } else if (c.motion == "drift" || c.motion == "handheld") {
    offset = c.amplitude * Eigen::Vector3d(std::sin(w * t), 1.0 - std::cos(w * t), 0.0);
    yaw = 0.2 * std::sin(w * t);
    if (c.motion == "handheld")  // tremor: a few millimetres at 2-5 Hz
      offset += 0.003 * Eigen::Vector3d(std::sin(2 * M_PI * 2.3 * t), std::sin(2 * M_PI * 3.1 * t + 1.0),
                                        std::sin(2 * M_PI * 4.7 * t + 2.0));
  } else if (c.motion == "linear") {  // constant velocity: amplitude per period along base x
    offset = c.amplitude / std::max(1e-6, c.period) * t * Eigen::Vector3d::UnitX();
  } else if (c.motion == "steps") {
    const int k = int(std::floor(t / c.period));
    offset = c.amplitude * Eigen::Vector3d(k % 2, (k / 2) % 2, 0.0);
  } else {
    throw InvalidArgument("ObjectMotionConfig.motion must be still, drift, handheld, linear or steps, got '" +
                          c.motion + "'");
  }
  return SE3d::fromTranslation(offset) * X_BO_start * SE3d(SO3d::rotZ(yaw), Eigen::Vector3d::Zero());
}

// ---- ServoScene ---------------------------------------------------------------------------------

/// The threaded runtime's localizer: the replay (which sleeps its latency) or the PPF localizer on
/// the frame itself, either finding nothing on frames captured during the outage.
class ServoScene::Chosen final : public Localizer {
 public:
  explicit Chosen(ServoScene& scene) : scene_(scene) {}
  std::vector<Detection> localize(const LocalizerInput& input) override {
    if (!scene_.ppf_) return scene_.replay_->localize(input);
    const double tc = input.frame ? input.frame->time : 0.0;
    if (tc >= scene_.config_.outage_from && tc < scene_.config_.outage_to) return {};
    return scene_.ppf_->localize(input);
  }

 private:
  ServoScene& scene_;
};

ServoScene::ServoScene(const robot::Modeld& model, const std::string& camera_frame, const Eigen::VectorXd& q0,
                       const ServoSceneConfig& config)
    : config_(config), camera_(config.camera) {
  require(q0.size() == model.nq, "ServoScene: q0 must have ", model.nq, " entries, got ", q0.size());
  require(config.object_distance > 0, "ServoSceneConfig.object_distance must be > 0, got ",
          config.object_distance);
  require(config.localizer == "replay" || config.localizer == "ppf",
          "ServoSceneConfig.localizer must be replay or ppf, got '", config.localizer, "'");
  require(config.renderer == "own" || config.renderer == "mujoco",
          "ServoSceneConfig.renderer must be own or mujoco, got '", config.renderer, "'");
  robot::Datad data(model);
  robot::forwardKinematics(model, data, q0);
  X_BC0_ = robot::updateFramePlacement(model, data, model.frameId(camera_frame));
  // The object upright, straight ahead of the camera at the start pose.
  X_BO0_ = SE3d::fromTranslation(X_BC0_ * Eigen::Vector3d(0, 0, config.object_distance));
  X_OC0_ = X_BO0_.inverse() * X_BC0_;
  poseservo::objectPose(config.object, X_BO0_, 0.0);  // validates the motion name
  mesh_ = std::make_shared<const TriangleMesh>(loadObject(config.object_name));
  object_instance_ = scene_.addInstance(scene_.addMesh(mesh_), X_BO0_);
  // A grey bar that can pass between the camera and the object.
  bar_ = std::make_shared<const TriangleMesh>(makeBox(Eigen::Vector3f(0.05f, 0.4f, 0.05f)));
  occluder_ = scene_.addInstance(scene_.addMesh(bar_), SE3d());
  scene_.setVisible(occluder_, false);
  BackgroundPlane table;
  table_top_ = X_BO0_.translation().z() + double(mesh_->vertices.row(2).minCoeff());
  table.offset = table_top_;
  TextureConfig wood;
  wood.pattern = "wood", wood.seed = 3;
  table.material.texture = makeTexture(wood);
  scene_.setBackgroundPlane(table);
  scene_.commit();
  if (config.renderer == "mujoco")
    mujoco_ = std::make_unique<MujocoRenderer>(
        camera_, std::vector<const TriangleMesh*>{mesh_.get(), bar_.get()}, MujocoRendererConfig{}, &table);
  if (!config.perception) return;
  view_model_ = std::make_shared<const ViewModel>(
      config.view_model_cache.empty()
          ? ViewModel::build(*mesh_, config.view_model)
          : ViewModel::loadOrBuild(*mesh_, config.view_model, config.view_model_cache));
  ReplayLocalizerConfig replay;
  replay.latency = config.localizer_latency;
  replay_ = std::make_unique<ReplayLocalizer>(config.localizer_errors.empty()
                                                  ? defaultLocalizerErrors()
                                                  : readKeyframeErrors(config.localizer_errors),
                                              replay);
  if (config.localizer == "ppf") {
    ppf_ = std::make_unique<PpfLocalizer>(camera_);
    ppf_->addObject(
        1,
        std::make_shared<const PpfModel>(config.ppf_model_cache.empty()
                                             ? PpfModel::build(*mesh_)
                                             : PpfModel::loadOrBuild(*mesh_, {}, config.ppf_model_cache)),
        view_model_);
  }
  chosen_ = std::make_unique<Chosen>(*this);
}

ViewModelLookup ServoScene::viewModels() const {
  const std::shared_ptr<const ViewModel> model = view_model_;
  return [model](int obj_id) { return obj_id == 1 ? model : nullptr; };
}

void ServoScene::render(double t, const SE3d& X_BC, std::uint64_t frame_seed, bool occluded,
                        double occlusion_phase, RenderImages& images) {
  // The bar sweeps across the view at 0.25 m from the camera.
  const SE3d X_B_bar = occluded
                           ? X_BC * SE3d::fromTranslation({0.15 * (2.0 * occlusion_phase - 1.0), 0.0, 0.25})
                           : X_BC * SE3d::fromTranslation({0.0, 0.0, -100.0});  // behind the camera
  if (mujoco_) {
    mujoco_->render(X_BC, {objectPose(t), X_B_bar}, images.color, images.depth);
  } else {
    scene_.setPose(object_instance_, objectPose(t));
    scene_.setVisible(occluder_, occluded);
    if (occluded) scene_.setPose(occluder_, X_B_bar);
    scene_.commit();
    renderer_.render(scene_, camera_, X_BC, {true, false, false, true}, images);
  }
  applyColorSensor(images.color, ColorSensorConfig{}, frame_seed);
  applyDepthSensor(images.depth, cv::Mat(), camera_, DepthSensorConfig{}, frame_seed);
}

void ServoScene::observe(std::uint64_t frame_index, double capture_time, const SE3d& X_CO_true) {
  if (!replay_) return;
  if (capture_time >= config_.outage_from && capture_time < config_.outage_to) return;
  replay_->setGroundTruth(frame_index, {{1, X_CO_true, 1.0}});
}

std::vector<Detection> ServoScene::answer(std::uint64_t frame_index, const RgbdFrame* frame) {
  require(replay_ != nullptr, "ServoScene::answer: the scene was built without perception");
  if (!ppf_) return replay_->answer(frame_index);
  if (!frame || (frame->time >= config_.outage_from && frame->time < config_.outage_to)) return {};
  return ppf_->detect(*frame);
}

}  // namespace poseservo
