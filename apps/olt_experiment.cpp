// poseservo-olt: the paper's accuracy-versus-frame-rate experiment. A BOP-format sequence
// recorded at a high frame rate (poseservo-synth --fps 120) is streamed at f Hz (every
// (fps / f)-th frame, nearest frame when it does not divide) to four pose estimators:
//   localizer      the localizer on every frame, offline (no latency)
//   tracker-init   localized once on the first frame, then tracked
//   olt            the OLT scheduler: localizer with latency, time-delay corrector, main tracker;
//                  a correction replaces a track only if it is lost or of lower quality
//   olt-always     the paper's OLT: every correction re-initialises the track
//   olt-notracker  OLT with an identity tracker: the last localization, held
//   tracker-truth  a reference, not a method: on each frame, the tracker started at the true
//                  poses of the stream's previous frame, no motion history: how far the tracker
//                  bridges one frame of the motion (OLT's poses are tracked across at least one)
// in deterministic virtual time (the localizer's latency and the corrector's cost are modelled),
// and each is scored with BOP-19 AR on the frames every --target-period seconds, common to all f.
// The localizer replays the errors CosyPose made on YCB-Video (../shared/data/ycbv_keyframe_poses)
// on this sequence's ground truth, or Gaussian errors of the same median size.
// --real-time F streams at F Hz on the wall clock through the threaded scheduler instead and
// reports dropped frames and latency percentiles.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <map>
#include <memory>
#include <optional>
#include <thread>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "command_line.hpp"
#include "dataset_models.hpp"
#include "plot.hpp"
#include "poseservo/core/atomic_file.hpp"
#include "poseservo/core/config.hpp"
#include "poseservo/core/data_path.hpp"
#include "poseservo/dataset/bop.hpp"
#include "poseservo/eval/bop_evaluation.hpp"
#include "poseservo/perception/olt.hpp"
#include "poseservo/perception/ppf_localizer.hpp"

namespace fs = std::filesystem;
using namespace poseservo;

namespace {

// Per stream frame: the estimates (obj_id, pose, score).
using Estimates = std::vector<std::vector<Detection>>;

// tracker-truth: frame k tracked by a tracker initialised at the truth of frame k - 1 (histograms
// learned there), so every frame is one step from a perfect pose; frame 0 gets the truth.
Estimates trackFromPreviousTruth(const std::vector<std::shared_ptr<const RgbdFrame>>& stream,
                                 const Estimates& truth, const ViewModelLookup& lookup,
                                 const PinholeCamerad& camera) {
  Estimates est(stream.size());
  if (!stream.empty()) est[0] = truth[0];
  for (std::size_t k = 1; k < stream.size(); ++k) {
    Tracker tracker(camera);
    std::vector<int> obj_ids;
    for (const Detection& d : truth[k - 1]) {
      if (!lookup(d.obj_id)) continue;
      tracker.initialize(tracker.addObject("obj", lookup(d.obj_id)), d.X_CO, *stream[k - 1]);
      obj_ids.push_back(d.obj_id);
    }
    const auto& poses = tracker.track(*stream[k]);
    for (std::size_t o = 0; o < poses.size(); ++o)
      est[k].push_back({obj_ids[o], poses[o].X_CO, std::max(1e-3, poses[o].quality)});
  }
  return est;
}

// AR vs f as a PNG: one line per method, f on a log axis.
void plot(const std::string& path, const std::vector<double>& rates,
          const std::vector<std::pair<std::string, std::vector<double>>>& series, const std::string& title) {
  apps::PlotPanel panel;
  panel.title = title, panel.x_label = "frame rate f (Hz)", panel.y_label = "BOP AR", panel.log_x = true;
  panel.y_min = 0, panel.y_max = 1, panel.x_ticks = rates;
  for (const auto& [name, ar] : series) panel.series.push_back({name, rates, ar, 2, true});
  apps::plotPanels(path, {panel}, 640, 420);
}

struct Options {
  std::string dataset, errors_dir, out_dir = "olt_results", cache_option, localizer_kind = "replay",
                                   localizer_config;
  std::vector<double> rates{5, 10, 15, 20, 30, 60, 90, 120};
  std::vector<std::string> methods{"localizer", "tracker-init", "olt", "olt-always", "olt-notracker"};
  int scene_id = 1;
  double fps = 120, latency = 0.25, corrector_cost = 0.003, target_period = 0.2, warmup = 0.4, real_time = 0,
         seconds = 0;
  bool gaussian = false, quiet = false;
};

/// The command line, checked; nothing (after printing the help) when --help was asked for.
std::optional<Options> parseOptions(int argc, char** argv) {
  Options o;
  apps::OptionTable options(
      "usage: poseservo-olt --dataset DIR [options]\n"
      "The paper's accuracy-versus-frame-rate experiment: the sequence streamed at each rate to each "
      "method.");
  options.text("--dataset", o.dataset, "BOP dataset root (a high-rate sequence)", "DIR")
      .number("--scene", o.scene_id, "scene id (1)")
      .number("--fps", o.fps, "the sequence's frame rate, Hz (120)")
      .numbers("--rates", o.rates, "stream rates, Hz (5,10,15,20,30,60,90,120)")
      .custom(
          "--methods", "A,B",
          "localizer,tracker-init,olt,olt-always,olt-notracker (default: these), tracker-truth (a reference)",
          [&](const std::string& v) { o.methods = apps::splitList(v); })
      .text("--errors", o.errors_dir, "ycbv_keyframe_poses folder (default: from the shared data when there)",
            "DIR")
      .flag("--gaussian", o.gaussian,
            "Gaussian localizer errors (2.9 deg, 7.1 mm medians, 1.5 % misses) instead")
      .text("--localizer", o.localizer_kind, "replay | ppf: the mesh-only PPF localizer on the frames")
      .text("--localizer-config", o.localizer_config, "with --localizer ppf: a PpfLocalizerConfig YAML",
            "FILE")
      .number("--latency", o.latency, "s per localization (0.25)")
      .number("--corrector-cost", o.corrector_cost,
              "s the corrector spends per re-tracked frame (virtual time)")
      .number("--target-period", o.target_period, "s between localizations of OLT (0.2)")
      .number("--warmup", o.warmup, "score only frames from this many seconds on (0.4)")
      .text("--out", o.out_dir, "results folder (olt_results)", "DIR")
      .number("--real-time", o.real_time,
              "stream at this rate on the wall clock through the threaded OLT, Hz")
      .number("--seconds", o.seconds, "--real-time: run length, s")
      .text("--cache", o.cache_option, "view-model cache folder", "DIR")
      .flag("--quiet", o.quiet, "no progress");
  if (!options.parse(argc, argv)) return std::nullopt;
  if (o.dataset.empty()) throw InvalidArgument("--dataset DIR is required (see --help)");
  requireWritableFolder(o.out_dir);
  require(o.localizer_kind == "replay" || o.localizer_kind == "ppf",
          "--localizer must be replay or ppf, got '", o.localizer_kind, "'");
  require(o.localizer_kind == "replay" || o.real_time == 0,
          "--real-time runs with the replay localizer only");
  require(o.fps > 0 && o.latency >= 0 && o.corrector_cost > 0 && o.target_period > 0,
          "--fps, --corrector-cost and --target-period must be > 0 and --latency >= 0");
  require(std::lround(o.target_period * o.fps) >= 1,
          "--target-period must be at least one frame (1/--fps = ", 1.0 / o.fps, " s), got ",
          o.target_period);
  require(o.warmup >= 0 && o.real_time >= 0, "--warmup and --real-time must be >= 0, got ", o.warmup, " and ",
          o.real_time);
  std::sort(o.rates.begin(), o.rates.end());
  require(std::adjacent_find(o.rates.begin(), o.rates.end()) == o.rates.end(),
          "--rates: a rate is given twice");
  for (double f : o.rates) require(f > 0 && f <= o.fps, "--rates: each rate must be in (0, --fps], got ", f);
  for (const auto& m : o.methods)
    require(m == "localizer" || m == "tracker-init" || m == "olt" || m == "olt-always" ||
                m == "olt-notracker" || m == "tracker-truth",
            "--methods: unknown '", m, "'");
  return o;
}

/// The errors the replay localizer makes: CosyPose's on YCB-Video, or Gaussian ones of their size.
PoseErrorSamples localizerErrors(const Options& o) {
  bool gaussian = o.gaussian;
  PoseErrorSamples samples;
  if (!gaussian) {
    const std::string errors_dir =
        o.errors_dir.empty() ? sharedDataPath("ycbv_keyframe_poses") : o.errors_dir;
    if (errors_dir.empty()) {
      std::cout << "no --errors folder (ycbv_keyframe_poses not found; set POSESERVO_SHARED_DATA): Gaussian "
                   "errors\n";
      gaussian = true;
    } else {
      samples = readKeyframeErrors(errors_dir);
    }
  }
  if (gaussian) samples = gaussianErrors(2.9 * M_PI / 180.0 / 1.54, 0.0071 / 1.54, 0.015, 20000, 1);
  return samples;
}

/// The sequence, all frames in memory (frame i at i / fps), and its ground truth.
struct Sequence {
  bop::SceneGt gt;
  bop::SceneGtInfo gt_info;
  std::vector<int> im_ids;
  std::vector<std::shared_ptr<const RgbdFrame>> frames;
  Estimates truth;  ///< per frame
};

Sequence loadSequence(const Options& o, const PinholeCamerad& camera) {
  Sequence s;
  const bop::ScenePaths paths = bop::scenePaths(o.dataset, "test", o.scene_id);
  s.gt = bop::readSceneGt(paths.sceneGt());
  s.gt_info = bop::readSceneGtInfo(paths.sceneGtInfo());
  const bop::SceneCamera cameras = bop::readSceneCamera(paths.sceneCamera());
  for (const auto& [im_id, entries] : s.gt) s.im_ids.push_back(im_id);
  if (o.seconds > 0) s.im_ids.resize(std::min(s.im_ids.size(), std::size_t(o.seconds * o.fps)));
  for (std::size_t i = 0; i < s.im_ids.size(); ++i) {
    auto f = std::make_shared<RgbdFrame>();
    f->time = double(i) / o.fps;
    bop::readFrameImages(paths, cameras, s.im_ids[i], {camera.width(), camera.height()}, f->color, &f->depth);
    s.frames.push_back(std::move(f));
    std::vector<Detection> truth;
    for (const auto& g : s.gt.at(s.im_ids[i])) truth.push_back({g.obj_id, g.X_CO(), 1.0});
    s.truth.push_back(std::move(truth));
    if (!o.quiet && i % 60 == 0) std::cout << "\rloading frame " << i << "/" << s.im_ids.size() << std::flush;
  }
  if (!o.quiet) std::cout << "\r" << std::string(40, ' ') << "\r";
  return s;
}

/// --real-time: the threaded scheduler on the wall clock. Frame k is "captured" at start + k / f;
/// when the pipeline is busy, the frames that came meanwhile are dropped and the newest is taken,
/// as from a camera. Reports dropped frames and latencies, writes real_time.json.
void runRealTime(const Options& o, const Sequence& seq, ReplayLocalizer& replay,
                 const ViewModelLookup& lookup, const PinholeCamerad& camera) {
  OltScheduler<ReplayLocalizer, Tracker> olt(
      replay, [&] { return Tracker(camera); }, lookup);
  olt.start();
  const double real_time = o.real_time;
  const std::size_t step = std::size_t(std::lround(o.fps / real_time));
  const std::size_t count = seq.im_ids.size() / std::max<std::size_t>(1, step);
  const auto start = std::chrono::steady_clock::now();
  auto now = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(); };
  std::vector<double> process_ms, overhead_ms, overhead_corrected_ms, sources(3, 0);
  long dropped = 0, processed = 0;
  std::size_t last = 0;
  bool first = true;
  while (!stopRequested()) {
    const std::size_t newest = std::size_t(now() * real_time);
    if (newest >= count) break;
    if (!first && newest <= last) {
      std::this_thread::sleep_for(std::chrono::duration<double>((double(last + 1) / real_time) - now()));
      continue;
    }
    if (!first) dropped += long(newest - last - 1);
    first = false, last = newest;
    auto frame = std::make_shared<RgbdFrame>(*seq.frames[newest * step]);
    frame->time = double(newest) / real_time;
    const double before = now();
    const OltOutput& out = olt.processFrame(frame);
    process_ms.push_back(1000.0 * (now() - before));
    (out.corrected ? overhead_corrected_ms : overhead_ms)
        .push_back(1000.0 * (out.total_seconds - out.tracker_seconds));
    for (const auto& p : out.poses) sources[std::size_t(p.source)] += 1;
    ++processed;
  }
  olt.stop();
  const OltStats s = olt.stats();
  std::printf("real time at %.0f Hz for %.1f s (%zu frames): processed %ld, dropped %ld (%.2f %%)\n",
              real_time, double(count) / real_time, count, processed, dropped,
              100.0 * double(dropped) / double(count));
  std::printf("  processFrame (main tracker + handover): median %.3f ms, p90 %.3f, p99 %.3f, max %.3f\n",
              quantile(process_ms, 0.5), quantile(process_ms, 0.9), quantile(process_ms, 0.99),
              quantile(process_ms, 1.0));
  std::printf(
      "  beyond the tracker: median %.4f ms, p99 %.4f, max %.4f; on the %zu frames with a handover "
      "(re-initialising tracks): median %.3f ms, max %.3f\n",
      quantile(overhead_ms, 0.5), quantile(overhead_ms, 0.99), quantile(overhead_ms, 1.0),
      overhead_corrected_ms.size(), quantile(overhead_corrected_ms, 0.5),
      quantile(overhead_corrected_ms, 1.0));
  std::printf(
      "  localizer calls %ld, corrections applied %ld, stale %ld, corrector gave up %ld, frames the worker "
      "lost %ld\n",
      s.localizer_calls, s.corrections_applied, s.corrections_stale, s.corrector_gave_up, s.frames_dropped);
  std::printf("  poses: %.0f tracked, %.0f corrected, %.0f localized\n", sources[0], sources[1], sources[2]);
  nlohmann::json j = {{"rate_hz", real_time},
                      {"frames", count},
                      {"processed", processed},
                      {"dropped", dropped},
                      {"process_ms_median", quantile(process_ms, 0.5)},
                      {"process_ms_p99", quantile(process_ms, 0.99)},
                      {"process_ms_max", quantile(process_ms, 1.0)},
                      {"overhead_ms_median", quantile(overhead_ms, 0.5)},
                      {"overhead_ms_p99", quantile(overhead_ms, 0.99)},
                      {"handover_ms_max", quantile(overhead_corrected_ms, 1.0)},
                      {"corrections_applied", s.corrections_applied},
                      {"corrector_gave_up", s.corrector_gave_up},
                      {"interrupted_by_signal", stopSignal()}};
  writeFileAtomically((fs::path(o.out_dir) / "real_time.json").string(), j.dump(2) + "\n");
}

/// One method's estimates on a stream; `localize(k)` answers for stream frame k.
Estimates runMethod(const std::string& method, const std::vector<std::shared_ptr<const RgbdFrame>>& stream,
                    const Estimates& stream_truth,
                    const std::function<std::vector<Detection>(std::uint64_t)>& localize,
                    const ViewModelLookup& lookup, const PinholeCamerad& camera, const Options& o, bool ppf,
                    OltStats& stats) {
  Estimates est(stream.size());
  if (method == "localizer") {
    for (std::size_t k = 0; k < stream.size(); ++k) est[k] = localize(k);
  } else if (method == "tracker-truth") {
    est = trackFromPreviousTruth(stream, stream_truth, lookup, camera);
  } else if (method == "tracker-init") {
    Tracker tracker(camera);
    for (const Detection& d : localize(0)) {
      if (!lookup(d.obj_id)) continue;
      tracker.initialize(tracker.addObject("obj", lookup(d.obj_id)), d.X_CO, *stream[0]);
      est[0].push_back(d);
    }
    for (std::size_t k = 1; k < stream.size(); ++k) {
      const auto& poses = tracker.track(*stream[k]);
      for (std::size_t i = 0; i < poses.size(); ++i)
        est[k].push_back({est[0][i].obj_id, poses[i].X_CO, std::max(1e-3, poses[i].quality)});
    }
  } else {
    const VirtualTimeCosts costs{o.latency, o.corrector_cost, 0.001};
    OltConfig gated, always;
    always.always_reinitialize = true;
    if (ppf) gated.trust_localizer_score = 0.9;  // its score is calibrated (docs/LOCALIZER.md)
    const auto outputs =
        method != "olt-notracker"
            ? runOltVirtual<Tracker>(
                  stream, localize, [&] { return Tracker(camera); }, lookup, method == "olt" ? gated : always,
                  costs, &stats)
            : runOltVirtual<IdentityTracker>(
                  stream, localize, [] { return IdentityTracker(); }, lookup, always, costs, &stats);
    for (std::size_t k = 0; k < outputs.size(); ++k)
      for (const auto& p : outputs[k].poses) est[k].push_back({p.obj_id, p.X_CO, std::max(1e-3, p.quality)});
  }
  return est;
}

/// Scores a run's estimates at the target frames (BOP-19, the frames every target_period from the
/// warm-up on): writes its results CSV, adds a row to `summary["runs"]`.
eval::Bop19Scores scoreAtTargets(const Options& o, const Sequence& seq, const std::string& method, double f,
                                 const std::vector<std::size_t>& index, const Estimates& est,
                                 std::size_t target_step, const eval::Bop19Config& eval_config,
                                 const OltStats& stats, nlohmann::json& summary) {
  std::vector<bop::Result> results;
  for (std::size_t k = 0; k < est.size(); ++k) {
    if (index[k] % target_step != 0 || double(index[k]) / o.fps < o.warmup - 1e-9) continue;
    for (const Detection& d : est[k]) {
      bop::Result r;
      r.scene_id = o.scene_id, r.im_id = seq.im_ids[index[k]], r.obj_id = d.obj_id, r.score = d.score;
      r.R = d.X_CO.rotationMatrix(), r.t = 1000.0 * d.X_CO.translation();
      results.push_back(r);
    }
  }
  char name[64];
  std::snprintf(name, sizeof name, "%s_%03dhz.csv", method.c_str(), int(f));
  bop::writeResults((fs::path(o.out_dir) / name).string(), results);
  const eval::Bop19Scores scores = eval::evaluateBop19(o.dataset, results, eval_config);
  summary["runs"].push_back({{"method", method},
                             {"rate_hz", f},
                             {"ar", scores.overall.ar},
                             {"ar_vsd", scores.overall.ar_vsd},
                             {"ar_mssd", scores.overall.ar_mssd},
                             {"ar_mspd", scores.overall.ar_mspd},
                             {"auc_adds", scores.overall.auc_adds},
                             {"targets", scores.overall.targets},
                             {"corrections_applied", stats.corrections_applied},
                             {"corrector_gave_up", stats.corrector_gave_up},
                             {"tracks_replaced", stats.tracks_replaced},
                             {"tracks_kept", stats.tracks_kept}});
  return scores;
}

/// The AR table (markdown) of the rates every method finished, and its plot beside it.
std::string writeTableAndPlot(const Options& o, const std::vector<double>& rates,
                              const std::map<std::string, std::vector<double>>& ar) {
  std::string table = "| method |";
  for (double f : rates) table += " " + std::to_string(int(f)) + " Hz |";
  table += "\n|---|";
  for (std::size_t i = 0; i < rates.size(); ++i) table += "---|";
  table += "\n";
  std::vector<std::pair<std::string, std::vector<double>>> series;
  for (const std::string& method : o.methods) {
    table += "| " + method + " |";
    for (double v : ar.at(method)) {
      char cell[16];
      std::snprintf(cell, sizeof cell, " %.3f |", v);
      table += cell;
    }
    table += "\n";
    series.push_back({method, ar.at(method)});
  }
  writeFileAtomically((fs::path(o.out_dir) / "table.md").string(), table);
  plot((fs::path(o.out_dir) / "ar_vs_rate.png").string(), rates, series,
       "BOP AR vs frame rate (" + fs::path(o.dataset).filename().string() + ")");
  return table;
}

}  // namespace

int main(int argc, char** argv) try {
  const std::optional<Options> parsed = parseOptions(argc, argv);
  if (!parsed) return 0;
  const Options& o = *parsed;
  installStopSignalHandler();  // Ctrl-C / SIGTERM: keep the runs finished, write, exit 130 / 143
  const PoseErrorSamples samples = localizerErrors(o);
  ReplayLocalizerConfig replay_config;
  replay_config.latency = o.latency;
  ReplayLocalizer replay(samples, replay_config);

  const bop::CameraInfo camera_info = bop::readCameraInfo((fs::path(o.dataset) / "camera.json").string());
  const PinholeCamerad camera(camera_info.intrinsics);
  const Sequence seq = loadSequence(o, camera);
  for (std::size_t i = 0; i < seq.truth.size(); ++i) replay.setGroundTruth(i, seq.truth[i]);
  apps::DatasetModels models(o.dataset, apps::viewModelCacheDir(o.cache_option), o.quiet);
  for (const auto& g : seq.gt.begin()->second) models.get(g.obj_id);
  const ViewModelLookup lookup = [&](int obj_id) { return models.get(obj_id).view_model; };
  fs::create_directories(o.out_dir);

  // --localizer ppf: the mesh-only localizer really runs on each frame it is asked about (once per
  // dataset frame, remembered across rates and methods); virtual time still charges --latency.
  std::unique_ptr<PpfLocalizer> ppf;
  std::map<std::size_t, std::vector<Detection>> ppf_answers;
  std::vector<double> ppf_ms;
  if (o.localizer_kind == "ppf") {
    ppf = std::make_unique<PpfLocalizer>(camera, o.localizer_config.empty()
                                                     ? PpfLocalizerConfig{}
                                                     : loadConfig<PpfLocalizerConfig>(o.localizer_config));
    for (int obj_id : models.ids())
      ppf->addObject(obj_id, models.ppfModel(obj_id), models.get(obj_id).view_model);
  }
  auto ppfAnswer = [&](std::size_t i) {
    auto it = ppf_answers.find(i);
    if (it == ppf_answers.end()) {
      it = ppf_answers.emplace(i, ppf->detect(*seq.frames[i])).first;
      ppf_ms.push_back(ppf->timing().total_ms);
    }
    return it->second;
  };

  if (o.real_time > 0) {
    runRealTime(o, seq, replay, lookup, camera);
    apps::reportInterrupted("poseservo-olt", "real_time.json holds the frames processed until then");
    return apps::exitStatus();
  }

  // Target frames: every target_period seconds (present in every stream).
  const std::size_t target_step = std::size_t(std::lround(o.target_period * o.fps));
  bop::SceneGt target_gt;
  // After the warm-up, so that every method has had its first localization.
  for (std::size_t i = 0; i < seq.im_ids.size(); i += target_step)
    if (double(i) / o.fps >= o.warmup - 1e-9) target_gt[seq.im_ids[i]] = seq.gt.at(seq.im_ids[i]);
  const std::string targets_path = (fs::path(o.out_dir) / "targets.json").string();
  bop::writeTargets(targets_path, bop::targetsFromGt(o.scene_id, target_gt, seq.gt_info));
  eval::Bop19Config eval_config;
  eval_config.targets_path = targets_path;

  nlohmann::json summary;
  summary["dataset"] = o.dataset;
  summary["errors"] = ppf ? std::string("ppf localizer") : samples.source;
  summary["latency_s"] = o.latency;
  summary["corrector_cost_s"] = o.corrector_cost;
  summary["warmup_s"] = o.warmup;
  summary["target_period_s"] = o.target_period;
  summary["target_frames"] = target_gt.size();
  std::map<std::string, std::vector<double>> ar;
  for (double f : o.rates) {
    // Stream: dataset frames nearest to k / f.
    std::vector<std::size_t> index;
    for (std::size_t k = 0;; ++k) {
      const std::size_t i = std::size_t(std::llround(double(k) * o.fps / f));
      if (i >= seq.frames.size()) break;
      index.push_back(i);
    }
    std::vector<std::shared_ptr<const RgbdFrame>> stream;
    Estimates stream_truth;
    for (std::size_t i : index) stream.push_back(seq.frames[i]), stream_truth.push_back(seq.truth[i]);
    const std::function<std::vector<Detection>(std::uint64_t)> localize = [&](std::uint64_t k) {
      return ppf ? ppfAnswer(index[std::size_t(k)]) : replay.answer(index[std::size_t(k)]);
    };
    for (const std::string& method : o.methods) {
      if (stopRequested()) break;
      OltStats stats;
      const Estimates est =
          runMethod(method, stream, stream_truth, localize, lookup, camera, o, ppf != nullptr, stats);
      const eval::Bop19Scores scores =
          scoreAtTargets(o, seq, method, f, index, est, target_step, eval_config, stats, summary);
      ar[method].push_back(scores.overall.ar);
      if (!o.quiet)
        std::printf("%5.0f Hz  %-14s AR %.3f (ADD-S AUC %.3f)\n", f, method.c_str(), scores.overall.ar,
                    scores.overall.auc_adds);
    }
  }
  // Interrupted (Ctrl-C, SIGTERM): the table and plot keep the rates every method finished.
  summary["interrupted_by_signal"] = stopSignal();
  std::size_t finished = o.rates.size();
  for (const std::string& method : o.methods) finished = std::min(finished, ar[method].size());
  std::vector<double> rates = o.rates;
  rates.resize(finished);
  for (auto& [method, values] : ar) values.resize(finished);
  writeFileAtomically((fs::path(o.out_dir) / "summary.json").string(), summary.dump(2) + "\n");
  const std::string table = writeTableAndPlot(o, rates, ar);
  std::cout << "BOP AR on " << target_gt.size() << " target frames (every " << o.target_period << " s from "
            << o.warmup << " s):\n"
            << table;
  if (!ppf_ms.empty())
    std::printf("PPF localizer: %zu frames, median %.1f ms, p90 %.1f ms per frame\n", ppf_ms.size(),
                quantile(ppf_ms, 0.5), quantile(ppf_ms, 0.9));
  std::cout << "results, table.md, summary.json and ar_vs_rate.png in " << o.out_dir << "\n";
  apps::reportInterrupted("poseservo-olt", "summary.json has every run finished, the table the " +
                                               std::to_string(finished) + " rates all methods finished");
  return apps::exitStatus();
} catch (const Cancelled& e) {
  // Ctrl-C or SIGTERM while a view model was built, before any run: nothing to write.
  std::cerr << "poseservo-olt: interrupted by signal " << stopSignal() << " (" << e.what()
            << "); nothing was computed\n";
  return apps::exitStatus();
} catch (const std::exception& e) {
  std::cerr << "poseservo-olt: " << e.what() << "\n";
  return 1;
}
