// poseservo-track: runs the region + depth tracker over BOP-format RGB-D sequences (as written by
// poseservo-synth), initialised at the ground truth of each scene's first frame, and reports
// speed (per object-frame distribution and per modality), accuracy (ADD / ADD-S area under the
// curve to 10 cm), lost tracks versus inter-frame motion, and how well the quality score
// separates correct frames from lost ones (ROC AUC). Optionally measures the convergence basin.
//
//   poseservo-track --dataset DIR [--split test] [--scenes 1,2] [--mode rgbd|rgb|depth]
//                   [--results est.csv] [--json summary.json] [--frames-csv frames.csv]
//                   [--reset-lost] [--basin] [--cache DIR] [--quiet]
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <optional>
#include <random>
#include <sstream>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "command_line.hpp"
#include "dataset_models.hpp"
#include "poseservo/core/atomic_file.hpp"
#include "poseservo/core/config.hpp"
#include "poseservo/dataset/bop.hpp"
#include "poseservo/eval/bop_evaluation.hpp"
#include "poseservo/eval/pose_error.hpp"
#include "poseservo/perception/tracker.hpp"

namespace fs = std::filesystem;
using namespace poseservo;
using namespace poseservo::eval;

namespace {

struct Frame {
  RgbdFrame rgbd;
  std::vector<bop::GtEntry> gt;
};

Frame loadFrame(const bop::ScenePaths& paths, const bop::SceneGt& gt, const bop::SceneCamera& cameras,
                int im_id, const PinholeCamerad& camera) {
  Frame f;
  bop::readFrameImages(paths, cameras, im_id, {camera.width(), camera.height()}, f.rgbd.color, &f.rgbd.depth);
  f.gt = gt.at(im_id);
  return f;
}

struct Options {
  std::string dataset, split = "test", mode = "rgbd", results_path, json_path, cache_option;
  std::vector<int> scene_filter;
  std::string frames_path, config_path;
  bool basin = false, quiet = false, reset_lost = false;
};

/// The command line; nothing (after printing the help) when --help was asked for.
std::optional<Options> parseOptions(int argc, char** argv) {
  Options o;
  apps::OptionTable options(
      "usage: poseservo-track --dataset DIR [options]\n"
      "Tracks every annotated object of every scene from the ground truth of its first frame.");
  options.text("--dataset", o.dataset, "BOP dataset root", "DIR")
      .text("--split", o.split, "split folder (test)")
      .numbers("--scenes", o.scene_filter, "scene ids (all)")
      .text("--mode", o.mode, "rgbd | rgb | depth (rgbd)")
      .text("--config", o.config_path, "a TrackerConfig YAML (the defaults otherwise)", "FILE")
      .text("--results", o.results_path, "write the estimates as a BOP results CSV", "FILE")
      .text("--json", o.json_path, "write the summary as JSON", "FILE")
      .text("--frames-csv", o.frames_path,
            "one line per object-frame: quality, supports, visible fraction, ADD-S / d", "FILE")
      .flag("--reset-lost", o.reset_lost,
            "re-initialise a lost track at the ground truth (an oracle re-detection: losses then measure "
            "single-frame failures)")
      .flag("--basin", o.basin, "also measure the convergence basin (offsets from the ground truth)")
      .text("--cache", o.cache_option, "view-model cache folder", "DIR")
      .flag("--quiet", o.quiet, "no progress");
  if (!options.parse(argc, argv)) return std::nullopt;
  if (o.dataset.empty()) throw InvalidArgument("--dataset DIR is required (see --help)");
  for (const std::string& out : {o.results_path, o.json_path, o.frames_path})
    if (!out.empty()) requireWritableParent(out);
  return o;
}

TrackerConfig trackerConfig(const Options& o) {
  TrackerConfig config = o.config_path.empty() ? TrackerConfig{} : loadConfig<TrackerConfig>(o.config_path);
  if (o.mode == "rgb")
    config.depth.enabled = false;
  else if (o.mode == "depth")
    config.region.enabled = false;
  else if (o.mode != "rgbd")
    throw InvalidArgument("--mode must be rgbd, rgb or depth, got '" + o.mode + "'");
  return config;
}

/// What the frames tracked so far add up to.
struct TrackingStats {
  std::vector<bop::Result> results;
  std::vector<double> times, add_errors, adds_errors, score_good, score_lost;
  double region_ms = 0, depth_ms = 0, other_ms = 0;
  long unjudged = 0, object_frames = 0, flagged_lost = 0, truly_lost = 0, flag_agrees = 0;
  // Track losses versus ground-truth inter-frame motion (mm of the object's centre per frame): of
  // the object-frames whose previous frame was tracked correctly, the fraction lost now.
  std::vector<double> motion_edges{0, 5, 10, 20, 40, 1e9};
  std::vector<long> motion_count = std::vector<long>(motion_edges.size() - 1, 0);
  std::vector<long> motion_lost = std::vector<long>(motion_edges.size() - 1, 0);
  nlohmann::json per_scene = nlohmann::json::array();
  // Kept in memory (~100 bytes a frame) and written with the summary through a temporary name.
  std::ostringstream frames_csv;

  double perObjectFrame(double total) const { return total / double(std::max(1L, object_frames)); }
};

/// Tracks one scene from its first frame's ground truth into `stats`; false when a signal stopped
/// it while a view model was built (nothing of the scene counted).
bool trackScene(const Options& o, int scene_id, const PinholeCamerad& camera, const TrackerConfig& config,
                apps::DatasetModels& models, TrackingStats& stats) {
  const bop::ScenePaths paths = bop::scenePaths(o.dataset, o.split, scene_id);
  const bop::SceneGt gt = bop::readSceneGt(paths.sceneGt());
  const bop::SceneCamera cameras = bop::readSceneCamera(paths.sceneCamera());
  const bop::SceneGtInfo gt_info = bop::readSceneGtInfo(paths.sceneGtInfo());
  if (gt.empty()) return true;
  Tracker tracker(camera, config);
  const Frame first = loadFrame(paths, gt, cameras, gt.begin()->first, camera);
  try {
    for (std::size_t k = 0; k < first.gt.size(); ++k) {
      const int id = tracker.addObject("obj_" + std::to_string(first.gt[k].obj_id),
                                       models.get(first.gt[k].obj_id).view_model);
      tracker.initialize(id, first.gt[k].X_CO(), first.rgbd);
    }
  } catch (const Cancelled&) {
    return false;  // a signal while a view model was built: the scenes done are summarised
  }
  std::vector<SE3d> previous_gt;
  for (const auto& g : first.gt) previous_gt.push_back(g.X_CO());
  std::vector<bool> previous_correct(first.gt.size(), true);
  std::vector<double> scene_adds;
  int frame_count = 0;
  for (auto it = std::next(gt.begin()); it != gt.end() && !stopRequested(); ++it) {
    const Frame f = loadFrame(paths, gt, cameras, it->first, camera);
    const auto& poses = tracker.track(f.rgbd);
    const TrackerTiming& t = tracker.timing();
    const double n_objects = double(poses.size());
    stats.region_ms += t.region_ms, stats.depth_ms += t.depth_ms;
    stats.other_ms += t.total_ms - t.region_ms - t.depth_ms;
    for (std::size_t k = 0; k < poses.size() && k < f.gt.size(); ++k) {
      stats.times.push_back(t.total_ms / n_objects);
      const apps::DatasetModel& m = models.get(f.gt[k].obj_id);
      const SE3d X_CO_gt = f.gt[k].X_CO();
      const double e_add = eval::add(poses[k].X_CO, X_CO_gt, m.points);
      const double e_adds = eval::adds(poses[k].X_CO, X_CO_gt, m.points, *m.neighbors);
      stats.add_errors.push_back(e_add), stats.adds_errors.push_back(e_adds), scene_adds.push_back(e_adds);
      const bool correct = e_adds < 0.1 * m.diameter;
      // The score is judged where the object can be seen at all (BOP's 10 % visibility rule).
      const auto info = gt_info.find(it->first);
      const bool judged =
          info != gt_info.end() && k < info->second.size() && info->second[k].visib_fract >= 0.1;
      if (judged)
        (correct ? stats.score_good : stats.score_lost).push_back(poses[k].quality);
      else
        ++stats.unjudged;
      ++stats.object_frames;
      stats.flagged_lost += poses[k].lost, stats.truly_lost += !correct;
      stats.flag_agrees += poses[k].lost == !correct;
      const double motion = 1000.0 * (X_CO_gt.translation() - previous_gt[k].translation()).norm();
      for (std::size_t b = 0; b + 1 < stats.motion_edges.size(); ++b)
        if (previous_correct[k] && motion >= stats.motion_edges[b] && motion < stats.motion_edges[b + 1])
          ++stats.motion_count[b], stats.motion_lost[b] += !correct;
      if (!o.frames_path.empty())
        stats.frames_csv << scene_id << ',' << it->first << ',' << f.gt[k].obj_id << ',' << poses[k].quality
                         << ',' << poses[k].lost << ',' << poses[k].region_support << ','
                         << poses[k].depth_support << ',' << poses[k].visible_fraction << ','
                         << e_adds / m.diameter << ',' << motion << ',' << t.total_ms / n_objects << '\n';
      previous_gt[k] = X_CO_gt;
      previous_correct[k] = correct;
      if (o.reset_lost && !correct) tracker.initialize(int(k), X_CO_gt, f.rgbd), previous_correct[k] = true;
      bop::Result r;
      r.scene_id = scene_id, r.im_id = it->first, r.obj_id = f.gt[k].obj_id, r.score = poses[k].quality;
      r.R = poses[k].X_CO.rotationMatrix(), r.t = 1000.0 * poses[k].X_CO.translation(),
      r.time = t.total_ms / 1000.0;
      stats.results.push_back(r);
    }
    ++frame_count;
    if (!o.quiet && frame_count % 25 == 0)
      std::cout << "\rscene " << scene_id << ": frame " << frame_count << "/" << gt.size() - 1 << std::flush;
  }
  if (!o.quiet) std::cout << "\r" << std::string(40, ' ') << "\r";
  stats.per_scene.push_back(
      {{"scene_id", scene_id}, {"frames", frame_count}, {"auc_adds", areaUnderCurve(scene_adds, 0.1)}});
  if (!o.quiet)
    std::printf("scene %d: %d frames, ADD-S AUC %.3f\n", scene_id, frame_count,
                areaUnderCurve(scene_adds, 0.1)),
        std::fflush(stdout);  // progress: shown as it happens, also through a pipe
  return true;
}

nlohmann::json summarize(const Options& o, const TrackingStats& stats) {
  nlohmann::json summary;
  summary["mode"] = o.mode;
  summary["object_frames"] = stats.object_frames;
  summary["time_ms"] = {{"median", quantile(stats.times, 0.5)},
                        {"p90", quantile(stats.times, 0.9)},
                        {"p99", quantile(stats.times, 0.99)},
                        {"max", quantile(stats.times, 1.0)},
                        {"region_mean", stats.perObjectFrame(stats.region_ms)},
                        {"depth_mean", stats.perObjectFrame(stats.depth_ms)},
                        {"other_mean", stats.perObjectFrame(stats.other_ms)}};
  summary["auc_add"] = areaUnderCurve(stats.add_errors, 0.1);
  summary["auc_adds"] = areaUnderCurve(stats.adds_errors, 0.1);
  summary["lost_fraction"] = stats.perObjectFrame(double(stats.truly_lost));
  summary["lost_flag_fraction"] = stats.perObjectFrame(double(stats.flagged_lost));
  summary["lost_flag_accuracy"] = stats.perObjectFrame(double(stats.flag_agrees));
  summary["quality_roc_auc"] = rocAuc(stats.score_good, stats.score_lost);
  summary["reset_lost"] = o.reset_lost;
  summary["quality_unjudged_frames"] = stats.unjudged;
  summary["scenes"] = stats.per_scene;
  nlohmann::json by_motion = nlohmann::json::array();
  for (std::size_t b = 0; b < stats.motion_count.size(); ++b)
    if (stats.motion_count[b] > 0)
      by_motion.push_back({{"motion_mm_from", stats.motion_edges[b]},
                           {"motion_mm_to", stats.motion_edges[b + 1]},
                           {"object_frames", stats.motion_count[b]},
                           {"lost_fraction", double(stats.motion_lost[b]) / double(stats.motion_count[b])}});
  summary["lost_by_motion"] = by_motion;
  return summary;
}

/// Convergence basin: from the ground truth of every 10th frame of every scene (histograms learnt
/// there), offset the pose by a rotation about the object centre or a translation in a random
/// direction, track that one frame, and count it converged when the rotation error is below 5
/// degrees and the translation error below 1 cm. One row per offset.
nlohmann::json measureBasin(const Options& o, const std::vector<int>& scenes, const PinholeCamerad& camera,
                            const TrackerConfig& config, apps::DatasetModels& models) {
  std::mt19937 rng(1);
  std::normal_distribution<double> normal(0.0, 1.0);
  auto direction = [&] { return Eigen::Vector3d(normal(rng), normal(rng), normal(rng)).normalized(); };
  nlohmann::json table = nlohmann::json::array();
  const std::vector<std::pair<double, double>> offsets{{5, 0},  {10, 0}, {20, 0}, {30, 0}, {40, 0}, {50, 0},
                                                       {0, 10}, {0, 20}, {0, 30}, {0, 50}, {0, 75}, {0, 100}};
  for (const auto& [deg, mm_offset] : offsets) {
    if (stopRequested()) break;
    long trials = 0, converged = 0;
    for (int scene_id : scenes) {
      const bop::ScenePaths paths = bop::scenePaths(o.dataset, o.split, scene_id);
      const bop::SceneGt gt = bop::readSceneGt(paths.sceneGt());
      const bop::SceneCamera cameras = bop::readSceneCamera(paths.sceneCamera());
      int index = 0;
      for (const auto& [im_id, entries] : gt) {
        if (index++ % 10 != 0) continue;
        const Frame f = loadFrame(paths, gt, cameras, im_id, camera);
        for (const auto& g : f.gt) {
          Tracker tracker(camera, config);
          tracker.addObject("o", models.get(g.obj_id).view_model);
          const SE3d X_CO_gt = g.X_CO();
          tracker.initialize(0, X_CO_gt, f.rgbd);
          for (int trial = 0; trial < 3; ++trial) {
            const SE3d offset(SO3d::exp(direction() * deg * M_PI / 180.0), Eigen::Vector3d::Zero());
            const SE3d start = SE3d::fromTranslation(direction() * mm_offset / 1000.0) * X_CO_gt * offset;
            tracker.setPose(0, start);
            const TrackedPose& out = tracker.track(f.rgbd)[0];
            const double r_err = rotationError(out.X_CO, X_CO_gt) * 180.0 / M_PI;
            const double t_err = translationError(out.X_CO, X_CO_gt);
            ++trials, converged += r_err < 5.0 && t_err < 0.01;
          }
        }
      }
    }
    const double rate = double(converged) / double(std::max(1L, trials));
    table.push_back(
        {{"rotation_deg", deg}, {"translation_mm", mm_offset}, {"trials", trials}, {"converged", rate}});
    if (!o.quiet)
      std::printf("basin: offset %4.0f deg %4.0f mm: %5.1f %% of %ld converged\n", deg, mm_offset, 100 * rate,
                  trials);
  }
  return table;
}

void printReport(const Options& o, const TrackingStats& stats, const nlohmann::json& summary) {
  std::printf("poseservo-track (%s): %ld object-frames\n", o.mode.c_str(), stats.object_frames);
  std::printf(
      "  time per object-frame: median %.3f ms, p90 %.3f, p99 %.3f, max %.3f (region %.3f, depth %.3f, rest "
      "%.3f mean)\n",
      quantile(stats.times, 0.5), quantile(stats.times, 0.9), quantile(stats.times, 0.99),
      quantile(stats.times, 1.0), stats.perObjectFrame(stats.region_ms), stats.perObjectFrame(stats.depth_ms),
      stats.perObjectFrame(stats.other_ms));
  std::printf("  ADD AUC %.3f, ADD-S AUC %.3f (to 10 cm)\n", double(summary["auc_add"]),
              double(summary["auc_adds"]));
  std::printf("  lost (ADD-S > 0.1 d): %.1f %% of frames; lost flag raised on %.1f %%, agreeing on %.1f %%\n",
              100.0 * double(summary["lost_fraction"]), 100.0 * double(summary["lost_flag_fraction"]),
              100.0 * double(summary["lost_flag_accuracy"]));
  std::printf(
      "  quality score ROC AUC (correct vs lost frames): %.3f (%zu correct, %zu lost; %ld frames under 10 %% "
      "visible not judged)\n",
      double(summary["quality_roc_auc"]), stats.score_good.size(), stats.score_lost.size(), stats.unjudged);
  const nlohmann::json& by_motion = summary["lost_by_motion"];
  if (!by_motion.empty())
    std::printf("  track losses by inter-frame motion (object-frames that follow a correct one):\n");
  for (const auto& b : by_motion)
    std::printf("  inter-frame motion %3.0f-%-4.0f mm: %6ld object-frames, %5.1f %% lost\n",
                double(b["motion_mm_from"]), std::min(999.0, double(b["motion_mm_to"])),
                long(b["object_frames"]), 100.0 * double(b["lost_fraction"]));
  if (!o.results_path.empty())
    std::printf("  results: %s (score = quality; evaluate with poseservo-eval)\n", o.results_path.c_str());
}

}  // namespace

int main(int argc, char** argv) try {
  const std::optional<Options> parsed = parseOptions(argc, argv);
  if (!parsed) return 0;
  const Options& o = *parsed;
  installStopSignalHandler();  // Ctrl-C / SIGTERM: summarise the frames done, write, exit 130 / 143
  const TrackerConfig config = trackerConfig(o);
  const bop::CameraInfo camera_info = bop::readCameraInfo((fs::path(o.dataset) / "camera.json").string());
  const PinholeCamerad camera(camera_info.intrinsics);
  apps::DatasetModels models(o.dataset, apps::viewModelCacheDir(o.cache_option), o.quiet);
  const std::vector<int> scenes = apps::sceneIds(o.dataset, o.split, o.scene_filter);

  TrackingStats stats;
  if (!o.frames_path.empty())
    stats.frames_csv
        << "scene_id,im_id,obj_id,quality,lost,region_support,depth_support,visible_fraction,adds_"
           "over_diameter,motion_mm,time_ms\n";
  for (int scene_id : scenes)
    if (stopRequested() || !trackScene(o, scene_id, camera, config, models, stats)) break;
  nlohmann::json summary = summarize(o, stats);
  if (o.basin && !stopRequested()) summary["basin"] = measureBasin(o, scenes, camera, config, models);

  summary["interrupted_by_signal"] = stopSignal();
  if (!o.results_path.empty()) bop::writeResults(o.results_path, stats.results);
  if (!o.json_path.empty()) writeFileAtomically(o.json_path, summary.dump(2) + "\n");
  if (!o.frames_path.empty()) writeFileAtomically(o.frames_path, stats.frames_csv.str());
  printReport(o, stats, summary);
  apps::reportInterrupted("poseservo-track", "the figures above are of the " +
                                                 std::to_string(stats.object_frames) +
                                                 " object-frames done (also in --results / --json)");
  return apps::exitStatus();
} catch (const Cancelled& e) {
  // Ctrl-C or SIGTERM while the first view model was built, before any result: nothing to write.
  std::cerr << "poseservo-track: interrupted by signal " << stopSignal() << " (" << e.what()
            << "); nothing was computed\n";
  return apps::exitStatus();
} catch (const std::exception& e) {
  std::cerr << "poseservo-track: " << e.what() << "\n";
  return 1;
}
