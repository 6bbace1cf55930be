#pragma once
/// What a ServoRuntime run leaves behind, as a user of a real arm would want it: the camera's
/// error against its reference (when the reference is known: simulation, a motion-capture
/// system), the estimate's error (when the camera knows the truth), torque smoothness, the 1 kHz
/// loop's timing, and the files: log.csv (control log), perception.csv (one row per frame) and
/// summary.json — each written to a temporary name and renamed, so no half-written file remains.
#include <cmath>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "poseservo/core/atomic_file.hpp"
#include "poseservo/core/quantile.hpp"
#include "poseservo/robot/model.hpp"
#include "poseservo/runtime/servo_runtime.hpp"

namespace poseservo {

struct ServoSummary {
  // Per control-log row.
  std::vector<double> t, position_error, rotation_error;  ///< s, m, rad (NaN without a reference)
  // Per perception-log row.
  std::vector<double> perception_t, estimate_error;              ///< s, m (NaN without the truth)
  double camera_error_median = NAN, camera_error_p90 = NAN;      ///< m, second half of the run
  double estimate_error_median = NAN, estimate_error_p90 = NAN;  ///< m
  double latency_median = NAN, latency_p99 = NAN;                ///< s, capture to estimate
  double mpc_median = NAN, mpc_p99 = NAN;                        ///< s per MPC step
  double lateness_median_us = NAN, lateness_p999_us = NAN, lateness_max_us = NAN;  ///< driver wake-ups
  long late_ticks = 0;         ///< wake-ups later than one period
  double torque_rate_rms = 0;  ///< N m / s over the control log, all joints
  long lost_frames = 0;
  const ServoRuntimeResult* run = nullptr;
  /// The lines panda_servo prints.
  std::string text() const;
};

/// RMS over joints and consecutive samples of d tau / dt = (tau_i − tau_{i−1}) / (t_i − t_{i−1}),
/// N m/s; `samples` have `.t` (s) and `.tau` (N m), oldest first; pairs with t_i <= t_{i−1} are
/// skipped. The figure of summarizeServoRun (the runtime's control log) and of runServoVirtual.
template <class Samples>
double torqueRateRms(const Samples& samples) {
  double rate_sq = 0;
  long terms = 0;
  for (std::size_t i = 1; i < samples.size(); ++i) {
    const double dt = samples[i].t - samples[i - 1].t;
    if (dt <= 0) continue;
    rate_sq += ((samples[i].tau - samples[i - 1].tau) / dt).squaredNorm();
    terms += samples[i].tau.size();
  }
  return terms > 0 ? std::sqrt(rate_sq / double(terms)) : 0.0;
}

/// `X_BC_reference(t)`: where the camera should be at robot time t (empty: not known);
/// `lateness_us`: the driver's wake-up lateness when it records it (may be empty).
ServoSummary summarizeServoRun(const robot::Modeld& model, const std::string& camera_frame,
                               const ServoRuntimeResult& run,
                               const std::function<SE3d(double)>& X_BC_reference,
                               const std::vector<double>& lateness_us);

/// log.csv, perception.csv and summary.json in `dir` (created); `extra_json` (an object, may be
/// empty) is merged into the summary. Throws InputError naming the file that cannot be written.
void writeServoLogs(const std::string& dir, const ServoRuntimeResult& run, const ServoSummary& summary,
                    const std::string& extra_json = "");

/// The summary's series in plotting units (mm, deg, N m).
struct ServoSeries {
  std::vector<double> t, position_mm, rotation_deg;
  std::vector<std::pair<std::string, std::vector<double>>> tau;  ///< per joint: "tau1", ...
  std::vector<double> perception_t, estimate_mm;
};
ServoSeries servoSeries(const ServoSummary& summary);

}  // namespace poseservo
