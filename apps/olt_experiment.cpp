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
#include <iostream>
#include <map>
#include <memory>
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

}  // namespace

int main(int argc, char** argv) try {
  std::string dataset, errors_dir, out_dir = "olt_results", cache_option, localizer_kind = "replay",
                                   localizer_config;
  std::vector<double> rates{5, 10, 15, 20, 30, 60, 90, 120};
  std::vector<std::string> methods{"localizer", "tracker-init", "olt", "olt-always", "olt-notracker"};
  int scene_id = 1;
  double fps = 120, latency = 0.25, corrector_cost = 0.003, target_period = 0.2, warmup = 0.4, real_time = 0,
         seconds = 0;
  bool gaussian = false, quiet = false;
  apps::OptionTable options(
      "usage: poseservo-olt --dataset DIR [options]\n"
      "The paper's accuracy-versus-frame-rate experiment: the sequence streamed at each rate to each "
      "method.");
  options.text("--dataset", dataset, "BOP dataset root (a high-rate sequence)", "DIR")
      .number("--scene", scene_id, "scene id (1)")
      .number("--fps", fps, "the sequence's frame rate, Hz (120)")
      .numbers("--rates", rates, "stream rates, Hz (5,10,15,20,30,60,90,120)")
      .custom(
          "--methods", "A,B",
          "localizer,tracker-init,olt,olt-always,olt-notracker (default: these), tracker-truth (a reference)",
          [&](const std::string& v) { methods = apps::splitList(v); })
      .text("--errors", errors_dir, "ycbv_keyframe_poses folder (default: from the shared data when there)",
            "DIR")
      .flag("--gaussian", gaussian,
            "Gaussian localizer errors (2.9 deg, 7.1 mm medians, 1.5 % misses) instead")
      .text("--localizer", localizer_kind, "replay | ppf: the mesh-only PPF localizer on the frames")
      .text("--localizer-config", localizer_config, "with --localizer ppf: a PpfLocalizerConfig YAML", "FILE")
      .number("--latency", latency, "s per localization (0.25)")
      .number("--corrector-cost", corrector_cost,
              "s the corrector spends per re-tracked frame (virtual time)")
      .number("--target-period", target_period, "s between localizations of OLT (0.2)")
      .number("--warmup", warmup, "score only frames from this many seconds on (0.4)")
      .text("--out", out_dir, "results folder (olt_results)", "DIR")
      .number("--real-time", real_time, "stream at this rate on the wall clock through the threaded OLT, Hz")
      .number("--seconds", seconds, "--real-time: run length, s")
      .text("--cache", cache_option, "view-model cache folder", "DIR")
      .flag("--quiet", quiet, "no progress");
  if (!options.parse(argc, argv)) return 0;
  if (dataset.empty()) throw InvalidArgument("--dataset DIR is required (see --help)");
  requireWritableFolder(out_dir);
  installStopSignalHandler();  // Ctrl-C / SIGTERM: keep the runs finished, write, exit 130 / 143
  require(localizer_kind == "replay" || localizer_kind == "ppf", "--localizer must be replay or ppf, got '",
          localizer_kind, "'");
  require(localizer_kind == "replay" || real_time == 0, "--real-time runs with the replay localizer only");
  require(fps > 0 && latency >= 0 && corrector_cost > 0 && target_period > 0,
          "--fps, --corrector-cost and --target-period must be > 0 and --latency >= 0");
  require(std::lround(target_period * fps) >= 1,
          "--target-period must be at least one frame (1/--fps = ", 1.0 / fps, " s), got ", target_period);
  require(warmup >= 0 && real_time >= 0, "--warmup and --real-time must be >= 0, got ", warmup, " and ",
          real_time);
  std::sort(rates.begin(), rates.end());
  require(std::adjacent_find(rates.begin(), rates.end()) == rates.end(), "--rates: a rate is given twice");
  for (double f : rates) require(f > 0 && f <= fps, "--rates: each rate must be in (0, --fps], got ", f);
  for (const auto& m : methods)
    require(m == "localizer" || m == "tracker-init" || m == "olt" || m == "olt-always" ||
                m == "olt-notracker" || m == "tracker-truth",
            "--methods: unknown '", m, "'");

  // The localizer's errors.
  PoseErrorSamples samples;
  if (!gaussian) {
    if (errors_dir.empty()) errors_dir = sharedDataPath("ycbv_keyframe_poses");
    if (errors_dir.empty()) {
      std::cout << "no --errors folder (ycbv_keyframe_poses not found; set POSESERVO_SHARED_DATA): Gaussian "
                   "errors\n";
      gaussian = true;
    } else {
      samples = readKeyframeErrors(errors_dir);
    }
  }
  if (gaussian) samples = gaussianErrors(2.9 * M_PI / 180.0 / 1.54, 0.0071 / 1.54, 0.015, 20000, 1);
  ReplayLocalizerConfig replay_config;
  replay_config.latency = latency;
  ReplayLocalizer replay(samples, replay_config);

  // The sequence: all frames in memory, frame i at i / fps.
  const bop::ScenePaths paths = bop::scenePaths(dataset, "test", scene_id);
  const bop::SceneGt gt = bop::readSceneGt(paths.sceneGt());
  const bop::SceneGtInfo gt_info = bop::readSceneGtInfo(paths.sceneGtInfo());
  const bop::SceneCamera cameras = bop::readSceneCamera(paths.sceneCamera());
  const bop::CameraInfo camera_info = bop::readCameraInfo((fs::path(dataset) / "camera.json").string());
  const PinholeCamerad camera(camera_info.intrinsics);
  std::vector<int> im_ids;
  for (const auto& [im_id, entries] : gt) im_ids.push_back(im_id);
  if (seconds > 0) im_ids.resize(std::min(im_ids.size(), std::size_t(seconds * fps)));
  std::vector<std::shared_ptr<const RgbdFrame>> frames;
  Estimates frame_truth;
  for (std::size_t i = 0; i < im_ids.size(); ++i) {
    auto f = std::make_shared<RgbdFrame>();
    f->time = double(i) / fps;
    bop::readFrameImages(paths, cameras, im_ids[i], {camera.width(), camera.height()}, f->color, &f->depth);
    frames.push_back(std::move(f));
    std::vector<Detection> truth;
    for (const auto& g : gt.at(im_ids[i])) truth.push_back({g.obj_id, g.X_CO(), 1.0});
    replay.setGroundTruth(i, truth);
    frame_truth.push_back(std::move(truth));
    if (!quiet && i % 60 == 0) std::cout << "\rloading frame " << i << "/" << im_ids.size() << std::flush;
  }
  if (!quiet) std::cout << "\r" << std::string(40, ' ') << "\r";
  apps::DatasetModels models(dataset, apps::viewModelCacheDir(cache_option), quiet);
  for (const auto& g : gt.begin()->second) models.get(g.obj_id);
  const ViewModelLookup lookup = [&](int obj_id) { return models.get(obj_id).view_model; };
  auto tracker_factory = [&] { return Tracker(camera); };
  fs::create_directories(out_dir);

  // --localizer ppf: the mesh-only localizer really runs on each frame it is asked about (once per
  // dataset frame, remembered across rates and methods); virtual time still charges --latency.
  std::unique_ptr<PpfLocalizer> ppf;
  std::map<std::size_t, std::vector<Detection>> ppf_answers;
  std::vector<double> ppf_ms;
  if (localizer_kind == "ppf") {
    ppf = std::make_unique<PpfLocalizer>(camera, localizer_config.empty()
                                                     ? PpfLocalizerConfig{}
                                                     : loadConfig<PpfLocalizerConfig>(localizer_config));
    for (int obj_id : models.ids())
      ppf->addObject(obj_id, models.ppfModel(obj_id), models.get(obj_id).view_model);
  }
  auto ppfAnswer = [&](std::size_t i) {
    auto it = ppf_answers.find(i);
    if (it == ppf_answers.end()) {
      it = ppf_answers.emplace(i, ppf->detect(*frames[i])).first;
      ppf_ms.push_back(ppf->timing().total_ms);
    }
    return it->second;
  };

  if (real_time > 0) {
    // Wall clock: frame k is "captured" at start + k / f; when the pipeline is busy, the frames
    // that came meanwhile are dropped and the newest is taken, as from a camera.
    OltScheduler<ReplayLocalizer, Tracker> olt(replay, tracker_factory, lookup);
    olt.start();
    const std::size_t step = std::size_t(std::lround(fps / real_time));
    const std::size_t count = im_ids.size() / std::max<std::size_t>(1, step);
    const auto start = std::chrono::steady_clock::now();
    auto now = [&] {
      return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    };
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
      auto frame = std::make_shared<RgbdFrame>(*frames[newest * step]);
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
    std::printf("  poses: %.0f tracked, %.0f corrected, %.0f localized\n", sources[0], sources[1],
                sources[2]);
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
    writeFileAtomically((fs::path(out_dir) / "real_time.json").string(), j.dump(2) + "\n");
    apps::reportInterrupted("poseservo-olt", "real_time.json holds the frames processed until then");
    return apps::exitStatus();
  }

  // Target frames: every target_period seconds (present in every stream).
  const std::size_t target_step = std::size_t(std::lround(target_period * fps));
  bop::SceneGt target_gt;
  // After the warm-up, so that every method has had its first localization.
  for (std::size_t i = 0; i < im_ids.size(); i += target_step)
    if (double(i) / fps >= warmup - 1e-9) target_gt[im_ids[i]] = gt.at(im_ids[i]);
  const std::string targets_path = (fs::path(out_dir) / "targets.json").string();
  bop::writeTargets(targets_path, bop::targetsFromGt(scene_id, target_gt, gt_info));
  eval::Bop19Config eval_config;
  eval_config.targets_path = targets_path;

  nlohmann::json summary;
  summary["dataset"] = dataset;
  summary["errors"] = ppf ? std::string("ppf localizer") : samples.source;
  summary["latency_s"] = latency;
  summary["corrector_cost_s"] = corrector_cost;
  summary["warmup_s"] = warmup;
  summary["target_period_s"] = target_period;
  summary["target_frames"] = target_gt.size();
  std::map<std::string, std::vector<double>> ar;
  for (double f : rates) {
    // Stream: dataset frames nearest to k / f.
    std::vector<std::size_t> index;
    for (std::size_t k = 0;; ++k) {
      const std::size_t i = std::size_t(std::llround(double(k) * fps / f));
      if (i >= frames.size()) break;
      index.push_back(i);
    }
    std::vector<std::shared_ptr<const RgbdFrame>> stream;
    Estimates stream_truth;
    for (std::size_t i : index) stream.push_back(frames[i]), stream_truth.push_back(frame_truth[i]);
    auto localize = [&](std::uint64_t k) {
      return ppf ? ppfAnswer(index[std::size_t(k)]) : replay.answer(index[std::size_t(k)]);
    };
    const VirtualTimeCosts costs{latency, corrector_cost, 0.001};
    OltConfig gated, always;
    always.always_reinitialize = true;
    if (ppf) gated.trust_localizer_score = 0.9;  // its score is calibrated (docs/LOCALIZER.md)
    for (const std::string& method : methods) {
      if (stopRequested()) break;
      Estimates est(stream.size());
      OltStats stats;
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
          for (std::size_t o = 0; o < poses.size(); ++o)
            est[k].push_back({est[0][o].obj_id, poses[o].X_CO, std::max(1e-3, poses[o].quality)});
        }
      } else {
        const auto outputs =
            method != "olt-notracker"
                ? runOltVirtual<Tracker>(stream, localize, tracker_factory, lookup,
                                         method == "olt" ? gated : always, costs, &stats)
                : runOltVirtual<IdentityTracker>(
                      stream, localize, [] { return IdentityTracker(); }, lookup, always, costs, &stats);
        for (std::size_t k = 0; k < outputs.size(); ++k)
          for (const auto& p : outputs[k].poses)
            est[k].push_back({p.obj_id, p.X_CO, std::max(1e-3, p.quality)});
      }
      std::vector<bop::Result> results;
      for (std::size_t k = 0; k < stream.size(); ++k) {
        if (index[k] % target_step != 0 || double(index[k]) / fps < warmup - 1e-9) continue;
        for (const Detection& d : est[k]) {
          bop::Result r;
          r.scene_id = scene_id, r.im_id = im_ids[index[k]], r.obj_id = d.obj_id, r.score = d.score;
          r.R = d.X_CO.rotationMatrix(), r.t = 1000.0 * d.X_CO.translation();
          results.push_back(r);
        }
      }
      char name[64];
      std::snprintf(name, sizeof name, "%s_%03dhz.csv", method.c_str(), int(f));
      bop::writeResults((fs::path(out_dir) / name).string(), results);
      const eval::Bop19Scores scores = eval::evaluateBop19(dataset, results, eval_config);
      ar[method].push_back(scores.overall.ar);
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
      if (!quiet)
        std::printf("%5.0f Hz  %-14s AR %.3f (ADD-S AUC %.3f)\n", f, method.c_str(), scores.overall.ar,
                    scores.overall.auc_adds);
    }
  }
  // Interrupted (Ctrl-C, SIGTERM): the table and plot keep the rates every method finished.
  summary["interrupted_by_signal"] = stopSignal();
  std::size_t finished = rates.size();
  for (const std::string& method : methods) finished = std::min(finished, ar[method].size());
  rates.resize(finished);
  for (auto& [method, values] : ar) values.resize(finished);
  writeFileAtomically((fs::path(out_dir) / "summary.json").string(), summary.dump(2) + "\n");
  // The table.
  std::string table = "| method |";
  for (double f : rates) table += " " + std::to_string(int(f)) + " Hz |";
  table += "\n|---|";
  for (std::size_t i = 0; i < rates.size(); ++i) table += "---|";
  table += "\n";
  std::vector<std::pair<std::string, std::vector<double>>> series;
  for (const std::string& method : methods) {
    table += "| " + method + " |";
    for (double v : ar[method]) {
      char cell[16];
      std::snprintf(cell, sizeof cell, " %.3f |", v);
      table += cell;
    }
    table += "\n";
    series.push_back({method, ar[method]});
  }
  writeFileAtomically((fs::path(out_dir) / "table.md").string(), table);
  plot((fs::path(out_dir) / "ar_vs_rate.png").string(), rates, series,
       "BOP AR vs frame rate (" + fs::path(dataset).filename().string() + ")");
  std::cout << "BOP AR on " << target_gt.size() << " target frames (every " << target_period << " s from "
            << warmup << " s):\n"
            << table;
  if (!ppf_ms.empty())
    std::printf("PPF localizer: %zu frames, median %.1f ms, p90 %.1f ms per frame\n", ppf_ms.size(),
                quantile(ppf_ms, 0.5), quantile(ppf_ms, 0.9));
  std::cout << "results, table.md, summary.json and ar_vs_rate.png in " << out_dir << "\n";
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
