#include "poseservo/runtime/servo_log.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "poseservo/core/error.hpp"
#include "poseservo/robot/kinematics.hpp"

namespace poseservo {

ServoSummary summarizeServoRun(const robot::Modeld& model, const std::string& camera_frame,
                               const ServoRuntimeResult& run,
                               const std::function<SE3d(double)>& X_BC_reference,
                               const std::vector<double>& lateness_us) {
  ServoSummary s;
  s.run = &run;
  robot::Datad data(model);
  const int frame = model.frameId(camera_frame);
  for (const ControlSample& c : run.control) {
    s.t.push_back(c.t);
    double p = NAN, r = NAN;
    if (X_BC_reference) {
      robot::forwardKinematics(model, data, c.q);
      const SE3d error = X_BC_reference(c.t).inverse() * robot::updateFramePlacement(model, data, frame);
      p = error.translation().norm(), r = error.rotation().log().norm();
    }
    s.position_error.push_back(p), s.rotation_error.push_back(r);
  }
  const std::vector<double> settled(s.position_error.begin() + std::ptrdiff_t(s.position_error.size() / 2),
                                    s.position_error.end());
  s.camera_error_median = quantile(settled, 0.5), s.camera_error_p90 = quantile(settled, 0.9);
  std::vector<double> latency;
  for (const PerceptionSample& p : run.perception) {
    s.perception_t.push_back(p.t_capture);
    s.estimate_error.push_back(
        p.has_truth && p.source >= 0 ? (p.X_CO_true.inverse() * p.X_CO).translation().norm() : std::nan(""));
    latency.push_back(p.latency);
    s.lost_frames += p.lost;
  }
  s.estimate_error_median = quantile(s.estimate_error, 0.5),
  s.estimate_error_p90 = quantile(s.estimate_error, 0.9);
  s.latency_median = quantile(latency, 0.5), s.latency_p99 = quantile(latency, 0.99);
  s.mpc_median = quantile(run.mpc_seconds, 0.5), s.mpc_p99 = quantile(run.mpc_seconds, 0.99);
  s.lateness_median_us = quantile(lateness_us, 0.5), s.lateness_p999_us = quantile(lateness_us, 0.999);
  s.lateness_max_us = quantile(lateness_us, 1.0);
  s.late_ticks =
      long(std::count_if(lateness_us.begin(), lateness_us.end(), [](double us) { return us > 1000.0; }));
  s.torque_rate_rms = torqueRateRms(run.control);
  return s;
}

std::string ServoSummary::text() const {
  char buffer[1024];
  std::string out;
  const ServoRuntimeResult& r = *run;
  std::snprintf(
      buffer, sizeof buffer,
      "  camera vs reference (second half): median %.1f mm, p90 %.1f mm; max |tau|/limit %.2f; torque rate "
      "RMS %.1f N m/s\n",
      1000 * camera_error_median, 1000 * camera_error_p90, r.max_torque_ratio, torque_rate_rms);
  out += buffer;
  if (!r.perception.empty() && r.olt.frames > 0) {
    std::snprintf(
        buffer, sizeof buffer,
        "  object estimate error: median %.1f mm, p90 %.1f mm; %zu frames, %ld lost; frame-to-pose latency "
        "median %.1f ms\n",
        1000 * estimate_error_median, 1000 * estimate_error_p90, r.perception.size(), lost_frames,
        1000 * latency_median);
    out += buffer;
  }
  if (r.gate_held > 0) {
    std::snprintf(buffer, sizeof buffer, "  implausible estimate jumps held off by the gate: %ld MPC steps\n",
                  r.gate_held);
    out += buffer;
  }
  std::snprintf(
      buffer, sizeof buffer,
      "  1 kHz loop: wake-up lateness median %.0f us, 99.9th percentile %.0f us, %ld late ticks; watchdog "
      "trips %ld, %ld ticks in the safe hold\n",
      lateness_median_us, lateness_p999_us, late_ticks, r.watchdog_trips, r.safe_hold_ticks);
  out += buffer;
  std::snprintf(buffer, sizeof buffer, "  MPC step median %.2f ms (p99 %.2f ms), %ld steps, %ld failed%s%s\n",
                1000 * mpc_median, 1000 * mpc_p99, r.mpc_steps, r.mpc_failures,
                r.mpc_realtime ? "; SCHED_FIFO" : "", r.pinned ? "; threads pinned" : "");
  out += buffer;
  if (r.stopped) out += "  (stopped before the end: the logs cover the part that ran)\n";
  return out;
}

void writeServoLogs(const std::string& dir, const ServoRuntimeResult& r, const ServoSummary& s,
                    const std::string& extra_json) {
  createFolder(dir);
  const std::filesystem::path root(dir);
  std::ostringstream log;
  log.precision(9);
  const int n = r.control.empty() ? 0 : int(r.control.front().tau.size());
  log << "t,position_error_m,rotation_error_rad,max_torque_ratio,mode";
  for (int j = 0; j < n; ++j) log << ",tau" << j + 1;
  log << '\n';
  for (std::size_t i = 0; i < r.control.size(); ++i) {
    const ControlSample& c = r.control[i];
    log << c.t << ',' << s.position_error[i] << ',' << s.rotation_error[i] << ',' << c.max_torque_ratio << ','
        << int(c.mode);
    for (int j = 0; j < n; ++j) log << ',' << c.tau[j];
    log << '\n';
  }
  writeFileAtomically((root / "log.csv").string(), log.str());
  std::ostringstream plog;
  plog.precision(9);
  plog << "t_capture,latency_ms,source,quality,lost,position_error_m,rotation_error_rad\n";
  for (const PerceptionSample& p : r.perception) {
    const SE3d e = p.X_CO_true.inverse() * p.X_CO;
    const bool known = p.has_truth && p.source >= 0;
    plog << p.t_capture << ',' << 1000 * p.latency << ','
         << (p.source < 0 ? "none" : poseSourceName(PoseSource(p.source))) << ',' << p.quality << ','
         << p.lost << ',' << (known ? e.translation().norm() : std::nan("")) << ','
         << (known ? e.rotation().log().norm() : std::nan("")) << '\n';
  }
  writeFileAtomically((root / "perception.csv").string(), plog.str());
  auto mm = [](double m) { return 1000 * m; };
  nlohmann::json j = {
      {"seconds", r.duration},
      {"stopped_early", r.stopped},
      {"perception", r.olt.frames > 0},
      {"feedback_lateness_us",
       {{"median", s.lateness_median_us}, {"p99_9", s.lateness_p999_us}, {"max", s.lateness_max_us}}},
      {"late_1khz_ticks", s.late_ticks},
      {"missed_deadlines", r.missed_deadlines},
      {"watchdog_trips", r.watchdog_trips},
      {"safe_hold_ticks", r.safe_hold_ticks},
      {"stale_estimate_ticks", r.stale_estimate_ticks},
      {"rejected_estimate_jumps", r.gate_held},
      {"max_torque_ratio", r.max_torque_ratio},
      {"torque_rate_rms_nm_per_s", s.torque_rate_rms},
      {"camera_error_mm_second_half",
       {{"median", mm(s.camera_error_median)}, {"p90", mm(s.camera_error_p90)}}},
      {"estimate_error_mm", {{"median", mm(s.estimate_error_median)}, {"p90", mm(s.estimate_error_p90)}}},
      {"perception_latency_ms", {{"median", mm(s.latency_median)}, {"p99", mm(s.latency_p99)}}},
      {"frames", r.perception.size()},
      {"camera_frames", r.camera_frames},
      {"frames_out_of_order", r.frames_out_of_order},
      {"frames_dropped", r.frames_dropped},
      {"lost_frames", s.lost_frames},
      {"mpc_ms", {{"median", mm(s.mpc_median)}, {"p99", mm(s.mpc_p99)}}},
      {"mpc_steps", r.mpc_steps},
      {"mpc_realtime", r.mpc_realtime},
      {"threads_pinned", r.pinned},
      {"mpc_failures", r.mpc_failures},
      {"olt",
       {{"localizer_calls", r.olt.localizer_calls}, {"corrections_applied", r.olt.corrections_applied}}}};
  if (!extra_json.empty()) j.update(nlohmann::json::parse(extra_json));
  writeFileAtomically((root / "summary.json").string(), j.dump(2) + "\n");
}

ServoSeries servoSeries(const ServoSummary& s) {
  ServoSeries out;
  out.t = s.t;
  for (double p : s.position_error) out.position_mm.push_back(1000 * p);
  for (double r : s.rotation_error) out.rotation_deg.push_back(r * 180 / M_PI);
  const ServoRuntimeResult& r = *s.run;
  const std::size_t n = r.control.empty() ? 0 : std::size_t(r.control.front().tau.size());
  for (std::size_t j = 0; j < n; ++j) out.tau.push_back({"tau" + std::to_string(j + 1), {}});
  for (const ControlSample& c : r.control)
    for (std::size_t j = 0; j < n; ++j) out.tau[j].second.push_back(c.tau[Eigen::Index(j)]);
  out.perception_t = s.perception_t;
  for (double e : s.estimate_error) out.estimate_mm.push_back(1000 * e);
  return out;
}

}  // namespace poseservo
