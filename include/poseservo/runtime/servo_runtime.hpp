#pragma once
/// The closed loop as one object: a robot (RobotInterface), a camera (CameraSource) and a localizer
/// go in; ServoRuntime owns the threads and the lock-free buffers between them and returns what
/// happened. A program for a real arm and camera implements the two interfaces and calls run()
/// (docs/YOUR_ROBOT.md); `panda_servo` does the same with the simulated Panda and hand camera.
///
/// Threads (real time), all started by start() and joined by wait():
///
///   robot thread: RobotInterface::control → 1 kHz callback: TorqueLaw on the newest command
///      ──LatestValue<RobotState>──> MPC thread     ──SpscRingBuffer<JointSample>──> perception thread
///   camera thread: CameraSource::next() (blocks on the device)
///      ──SpscRingBuffer<CameraFrame>, overwrite-oldest──> perception thread (takes the newest)
///   perception thread: OLT main tracker (+ OLT's localizer/corrector worker thread); X_BO = X_BC(t_c) X_CO
///      with X_BC at the capture time t_c from the robot-state history
///      ──LatestValue<estimate>──> MPC thread       ──atomics (lost, t_c)──> robot thread's watchdog
///   MPC thread (mpc_rate): ServoTarget (EstimateGate, ObjectMotionFilter, PoseIntegrator), FDDP
///      step toward the per-knot X_BC_ref(t_k) = X_BO(t_k) X_OC_desired (+ learnt offset)
///      ──LatestValue<RiccatiCommand>──> robot thread
///
/// The robot callback never waits: it reads the newest command and the estimate's age. The arm
/// goes to the safe hold (TorqueLaw) when the command is older than `watchdog_timeout`, or the
/// track is lost, or the newest estimate was captured more than `estimate_timeout` ago on the
/// robot's clock (a stalled camera); it returns to the MPC torque once they are fresh again.
/// Frames whose stamp is not newer than the last one are dropped (counted).
#include <array>
#include <atomic>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <Eigen/Core>

#include "poseservo/core/latest_value.hpp"
#include "poseservo/core/ring_buffer.hpp"
#include "poseservo/perception/olt.hpp"
#include "poseservo/robot/model.hpp"
#include "poseservo/runtime/camera_source.hpp"
#include "poseservo/runtime/robot_interface.hpp"
#include "poseservo/runtime/servo_target.hpp"
#include "poseservo/runtime/torque_law.hpp"

namespace poseservo {

class ConfigMap;

struct ServoRuntimeConfig {
  ServoControllerConfig controller{};
  ServoTargetConfig target{};  ///< gate, object-motion filter and integral action
  OltConfig olt{};
  int target_object = 1;          ///< obj_id of the object the camera keeps its view of
  double duration = 0.0;          ///< s of robot time; 0: until stop() or the end of the camera stream
  double estimate_timeout = 0.3;  ///< s: an estimate captured longer ago than this counts as lost
  bool perception = true;         ///< false: servo on setKnownObjectPose() (the camera still runs)
  bool stop_when_camera_ends = true;
  int frame_queue = 4;             ///< frames between the camera and perception (overwrite-oldest)
  double log_rate = 100.0;         ///< Hz of the control log
  double max_log_seconds = 600.0;  ///< s of control log kept (preallocated; later ticks are not logged)
  /// Scheduling, best effort (ServoRuntimeResult says what held; core/thread_scheduling.hpp):
  /// SCHED_FIFO priority of the MPC thread, below a driver's 1 kHz thread (SimulatedRobot: 80), so
  /// that the renderer, tracker and localizer never preempt a step; 0: normal scheduling.
  int mpc_priority = 70;
  std::vector<int> control_cpus;     ///< CPUs of the robot and MPC threads; empty: any
  std::vector<int> perception_cpus;  ///< CPUs of the camera, perception and OLT worker threads; empty: any
};
void readConfig(ConfigMap& map, ServoRuntimeConfig& config);

/// One row of the control log (robot thread, log_rate Hz).
struct ControlSample {
  double t = 0;                ///< s, robot clock
  Eigen::VectorXd q, dq, tau;  ///< rad, rad/s, N m
  TorqueLaw::Mode mode = TorqueLaw::Mode::startup;
  double max_torque_ratio = 0;  ///< max_i |tau_i| / effort_limit_i
};

/// One row of the perception log (one per frame processed).
struct PerceptionSample {
  double t_capture = 0;   ///< s, robot clock
  double latency = 0;     ///< s from capture to the estimate (robot clock)
  double processing = 0;  ///< s spent in OLT's processFrame (wall)
  int source = -1;        ///< PoseSource of the target's pose; -1: no pose
  double quality = 0;
  bool lost = true;
  SE3d X_CO, X_BC;  ///< the estimate, and the camera at capture
  bool has_truth = false;
  SE3d X_CO_true;  ///< when the camera knows it
};

struct ServoRuntimeResult {
  std::vector<ControlSample> control;
  std::vector<PerceptionSample> perception;
  std::vector<double> mpc_seconds;      ///< wall time of each MPC step
  bool mpc_realtime = false;            ///< the MPC thread got SCHED_FIFO at mpc_priority
  bool pinned = false;                  ///< every thread asked for got its CPUs
  std::vector<float> callback_seconds;  ///< wall time of each robot callback (max_log_seconds' worth)
  double duration = 0;                  ///< s of robot time run
  long ticks = 0, missed_deadlines = 0, watchdog_trips = 0, safe_hold_ticks = 0, stale_estimate_ticks = 0;
  long mpc_steps = 0, mpc_failures = 0, mpc_waiting = 0;  ///< waiting: no usable estimate yet
  long gate_held = 0;                                     ///< estimates the gate held off
  /// out of order: frames whose stamp was not after the previous one (not tracked); dropped: frames
  /// the perception thread had no time for.
  long camera_frames = 0, frames_out_of_order = 0, frames_dropped = 0;
  double max_torque_ratio = 0;
  OltStats olt{};
  bool stopped = false;  ///< stop() ended it before `duration`
  std::string error;     ///< a thread's exception (device error), empty if none
};

class ServoRuntime {
 public:
  /// `model` is the controller's model of the arm (its camera frame named by
  /// `config.controller.ocp.camera_frame`); q_rest (nq) the posture the OCP regularises toward
  /// and the start-up hold; X_OC_desired the wanted camera pose in the object frame. The robot,
  /// camera and localizer must outlive the runtime; `view_models` gives the tracker's model of
  /// each object id the localizer may report. Throws InvalidArgument on sizes that do not match.
  ServoRuntime(const robot::Modeld& model, const Eigen::VectorXd& q_rest, const SE3d& X_OC_desired,
               RobotInterface& robot, CameraSource& camera, Localizer& localizer, ViewModelLookup view_models,
               ServoRuntimeConfig config = {});
  ~ServoRuntime();
  ServoRuntime(const ServoRuntime&) = delete;
  ServoRuntime& operator=(const ServoRuntime&) = delete;

  /// Perception thread, after every processed frame (e.g. to draw it); must not be slow.
  using FrameObserver = std::function<void(const CameraFrame&, const OltOutput&, const SE3d& X_BC)>;
  void setFrameObserver(FrameObserver observer);
  /// Perception thread, before OLT sees the frame with this index (0, 1, ... over the frames that
  /// reach the tracker): e.g. hands a replaying localizer the frame's ground truth.
  using FrameHook = std::function<void(std::uint64_t frame_index, const CameraFrame& frame)>;
  void setBeforeTracking(FrameHook hook);
  /// Without perception: X_BO(t) of the object at robot time t, for the MPC thread.
  void setKnownObjectPose(std::function<SE3d(double t)> X_BO);

  void start();
  /// From any thread (a signal watcher too): ends the run within a robot period and a camera frame.
  void stop();
  /// Joins the threads and returns the logs; call once after start().
  ServoRuntimeResult wait();
  ServoRuntimeResult run() {
    start();
    return wait();
  }
  /// Robot time run so far, s (any thread).
  double robotTime() const { return robot_time_.load(std::memory_order_relaxed); }
  bool finished() const { return robot_done_.load(); }

 private:
  struct ObjectEstimate {
    double t = -1;  ///< capture time; < 0: none yet
    SE3d X_BO;
    bool lost = true;
  };
  /// A robot state for the camera-pose history (fixed size: no allocation in the robot thread).
  struct JointSample {
    static constexpr int kMaxDof = 16;
    double t = 0;
    std::array<double, kMaxDof> q{};
  };
  bool controlTick(const RobotState& state, Eigen::VectorXd& tau);
  void mpcLoop();
  void cameraLoop();
  void perceptionLoop();
  void processFrame(const CameraFrame& frame, std::vector<JointSample>& history, robot::Datad& data);
  bool cameraPoseAt(double t, const std::vector<JointSample>& history, robot::Datad& data, SE3d& X_BC) const;
  void guarded(const char* thread, const std::function<void()>& body);
  void endRun();

  ServoRuntimeConfig config_;
  RobotInterface& robot_;
  CameraSource& camera_;
  control::ServoProblem servo_;
  SE3d X_OC_desired_;
  Eigen::VectorXd q_rest_;
  std::unique_ptr<OltScheduler<Localizer, Tracker>> olt_;
  FrameObserver observer_;
  FrameHook before_tracking_;
  std::uint64_t tracked_frames_ = 0;
  std::function<SE3d(double)> known_X_BO_;
  TorqueLaw law_;

  // Buffers between the threads (one writer and one reader each).
  LatestValue<RobotState> state_to_mpc_;
  SpscRingBuffer<JointSample> state_history_;
  SpscRingBuffer<std::shared_ptr<const CameraFrame>> frames_;
  LatestValue<ObjectEstimate> estimate_;
  LatestValue<control::RiccatiCommand<double>> command_;
  std::atomic<bool> track_lost_{true};
  std::atomic<bool> safe_hold_{false};  // robot thread → MPC thread: freeze the integral
  std::atomic<double> estimate_time_{-1.0};
  std::atomic<bool> running_{false}, robot_done_{false}, stop_requested_{false};
  std::atomic<bool> pinned_{true};  // every thread's pinCurrentThread held
  std::atomic<double> robot_time_{0.0};
  std::atomic<long> out_of_order_{0}, camera_frames_{0};

  // Robot-thread state and logs (read after the join).
  std::size_t log_every_ = 10;
  Eigen::VectorXd x_;
  ServoRuntimeResult result_;
  std::vector<double> mpc_seconds_;
  std::vector<PerceptionSample> perception_log_;
  std::mutex error_mutex_;  // guards error_ (exceptions are rare; never on the robot thread's path)
  std::string error_;       // the first exception of a thread
  std::thread robot_thread_, mpc_thread_, camera_thread_, perception_thread_;
  bool started_ = false;
};

}  // namespace poseservo
