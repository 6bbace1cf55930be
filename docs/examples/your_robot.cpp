// Your arm and camera in the servo loop: implement the two interfaces (">>>": your drivers' calls).
#include <chrono>
#include <iostream>
#include <thread>
#include <poseservo/core/data_path.hpp>
#include <poseservo/geometry/mesh.hpp>
#include <poseservo/perception/ppf_localizer.hpp>
#include <poseservo/robot/model.hpp>
#include <poseservo/runtime/servo_log.hpp>
#include <poseservo/runtime/servo_runtime.hpp>

using namespace poseservo;

class MyArm final : public RobotInterface {  // a 1 kHz torque-controlled arm
 public:
  explicit MyArm(Eigen::VectorXd q) : q_(std::move(q)) {}
  int dof() const override { return 7; }
  double period() const override { return 0.001; }
  void control(const ControlCallback& callback) override {
    RobotState state{0.0, q_, Eigen::VectorXd::Zero(7), 0};
    Eigen::VectorXd tau = Eigen::VectorXd::Zero(7);
    while (!stop_) {
      // >>> your driver: wait for the next period, read q, dq and its time stamp into `state`
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
      state.time += period();
      if (!callback(state, tau)) break;
      // >>> your driver: command `tau` (N m) for this period
    }
  }
  void stop() override { stop_ = true; }
 private:
  Eigen::VectorXd q_;
  std::atomic<bool> stop_{false};
};
class MyCamera final : public CameraSource {  // an RGB-D camera in the hand
 public:
  CameraIntrinsics intrinsics() const override { return {640, 480, 615.0, 615.0, 319.5, 239.5, {}}; }
  bool hasDepth() const override { return true; }
  bool next(CameraFrame& frame) override {
    if (stop_) return false;  // >>> your driver: the next frame, stamped at capture on the arm's clock
    std::this_thread::sleep_for(std::chrono::milliseconds(33));
    auto rgbd = std::make_shared<RgbdFrame>();
    rgbd->time = (t_ += 0.033);
    rgbd->color = cv::Mat(480, 640, CV_8UC3, cv::Scalar::all(128));
    rgbd->depth = cv::Mat(480, 640, CV_32F, cv::Scalar(0.8f));
    frame.rgbd = std::move(rgbd);
    return true;
  }
  void stop() override { stop_ = true; }
 private:
  std::atomic<bool> stop_{false};
  double t_ = 0;  // s, the stamp of the last frame
};
int main(int argc, char** argv) try {
  if (argc < 2) return std::cerr << "usage: your_robot OBJECT_MESH.ply [seconds]\n", 2;
  robot::BuildOptions build;  // the arm's URDF, with a frame named camera_optical_frame
  build.locked_joints = {{"panda_finger_joint1", 0.02}, {"panda_finger_joint2", 0.02}};
  const robot::Modeld model = robot::buildModelFromUrdf(dataPath("panda.urdf"), build);
  const Eigen::VectorXd q0 = (Eigen::VectorXd(7) << 0, -0.785, 0, -2.356, 0, 1.571, 0.785).finished();
  const TriangleMesh mesh = loadMesh(argv[1]);
  MyArm arm(q0);
  MyCamera camera;  // the object's models: view model for the tracker, PPF model for the localizer
  auto view_model = std::make_shared<const ViewModel>(ViewModel::build(mesh));
  PpfLocalizer localizer{PinholeCamerad(camera.intrinsics())};
  localizer.addObject(1, std::make_shared<const PpfModel>(PpfModel::build(mesh)), view_model);
  ServoRuntimeConfig config;  // defaults: MPC at 100 Hz, w_v = 100, safe hold after 0.3 s without a pose
  config.duration = argc > 2 ? std::stod(argv[2]) : 10.0;
  const SE3d X_OC_desired = SE3d::fromTranslation({0, 0, -0.5});  // 0.5 m in front of the object
  LocalizerRef localizer_ref(localizer);  // PpfLocalizer as the run-time Localizer interface
  ServoRuntime runtime(model, q0, X_OC_desired, arm, camera, localizer_ref,
                       [&](int id) { return id == 1 ? view_model : nullptr; }, config);
  const ServoRuntimeResult result = runtime.run();  // blocks for config.duration
  const ServoSummary summary = summarizeServoRun(model, config.controller.ocp.camera_frame, result, {}, {});
  writeServoLogs("your_robot_results", result, summary);
  std::cout << summary.text() << (result.error.empty() ? "" : result.error + "\n");
  return result.error.empty() ? 0 : 1;
} catch (const std::exception& e) {
  std::cerr << "your_robot: " << e.what() << "\n";
  return 1;
}
