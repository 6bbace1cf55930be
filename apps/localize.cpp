// poseservo-localize: runs the mesh-only localizer on frames of BOP-format RGB-D sequences (as
// written by poseservo-synth) and reports BOP-19 AR overall and versus occlusion, time per frame,
// and the false-positive rate on frames of another dataset where none of the objects are.
//
//   poseservo-localize --dataset DIR [--split test] [--scenes 1,2] [--every N] [--mode rgbd|rgb] [--config
//   FILE.yaml]
//                      [--absent DIR] [--results est.csv] [--json summary.json] [--cache DIR]
//                      [--threads N] [--targets-only] [--quiet]
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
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
#include "poseservo/perception/ppf_localizer.hpp"
#include "poseservo/perception/rgb_localizer.hpp"

namespace fs = std::filesystem;
using namespace poseservo;

namespace {

RgbdFrame loadFrame(const bop::ScenePaths& paths, const bop::SceneCamera& cameras, int im_id,
                    const PinholeCamerad& camera) {
  RgbdFrame frame;
  bop::readFrameImages(paths, cameras, im_id, {camera.width(), camera.height()}, frame.color, &frame.depth);
  return frame;
}

}  // namespace

int main(int argc, char** argv) try {
  std::string dataset, split = "test", mode = "rgbd", config_path, model_config_path, absent, results_path,
                       json_path, cache_option, terms_path;
  std::vector<int> scene_filter;
  int every = 5, threads = 2;
  bool quiet = false, targets_only = false;
  apps::OptionTable options(
      "usage: poseservo-localize --dataset DIR [options]\n"
      "Looks for every object of the dataset's models/ in every N-th frame.");
  options.text("--dataset", dataset, "BOP dataset root", "DIR")
      .text("--split", split, "split folder (test)")
      .numbers("--scenes", scene_filter, "scene ids (all)")
      .number("--every", every, "every N-th frame (5)")
      .text("--mode", mode, "rgbd: point pair features (default); rgb: colour only, the weaker mode")
      .text("--config", config_path, "a PpfLocalizerConfig YAML (keys = field names)", "FILE")
      .text("--model-config", model_config_path, "a PpfModelConfig YAML", "FILE")
      .text("--absent", absent, "frames of another dataset, none of whose objects are ours: false positives",
            "DIR")
      .text("--results", results_path, "write the detections as a BOP results CSV", "FILE")
      .text("--json", json_path, "write the summary as JSON", "FILE")
      .text("--terms", terms_path,
            "write every colour-checked candidate's verification terms, its rank among its object's "
            "candidates and whether it is correct as CSV (fitting score_weights)",
            "FILE")
      .text("--cache", cache_option, "view-model cache folder", "DIR")
      .number("--threads", threads, "voting threads (2; overrides the config's threads)")
      .flag("--targets-only", targets_only,
            "look only for each image's target objects (BOP-19 gives their ids), not the whole library")
      .flag("--quiet", quiet, "no progress");
  if (!options.parse(argc, argv)) return 0;
  if (dataset.empty()) throw InvalidArgument("--dataset DIR is required (see --help)");
  require(every >= 1, "--every must be >= 1, got ", every);
  for (const std::string& out : {results_path, json_path, terms_path})
    if (!out.empty()) requireWritableParent(out);
  installStopSignalHandler();  // Ctrl-C / SIGTERM: score the frames done, write, exit 130 / 143
  if (mode != "rgbd" && mode != "rgb")
    throw InvalidArgument("--mode must be rgbd or rgb, got '" + mode + "'");
  const bool rgb_only = mode == "rgb";
  PpfLocalizerConfig config =
      config_path.empty() ? PpfLocalizerConfig{} : loadConfig<PpfLocalizerConfig>(config_path);
  config.threads = threads;

  const bop::CameraInfo camera_info = bop::readCameraInfo((fs::path(dataset) / "camera.json").string());
  const PinholeCamerad camera(camera_info.intrinsics);
  apps::DatasetModels models(dataset, apps::viewModelCacheDir(cache_option), quiet);
  PpfLocalizer localizer = [&] {
    try {
      return PpfLocalizer(camera, config);
    } catch (const InvalidArgument& e) {  // a value out of range: say which file it came from
      throw InvalidArgument(config_path.empty() ? std::string(e.what()) : config_path + ": " + e.what());
    }
  }();
  RgbLocalizer rgb_localizer(camera);
  for (int obj_id : models.ids()) {
    const apps::DatasetModel& m = models.get(obj_id);
    const PpfModelConfig ppf_config =
        model_config_path.empty() ? PpfModelConfig{} : loadConfig<PpfModelConfig>(model_config_path);
    const auto ppf = models.ppfModel(obj_id, ppf_config);
    if (rgb_only)
      rgb_localizer.addObject(obj_id, ppf, m.view_model);
    else
      localizer.addObject(obj_id, ppf, m.view_model);
  }

  // Localize every N-th frame; keep the targets of those frames with their visibility.
  std::vector<bop::Result> results;
  std::ostringstream terms;  // --terms: one row per colour-checked candidate
  terms << "set,scene_id,im_id,obj_id,rank,correct,confidence,depth_agreement,edge_agreement,visible_"
           "fraction,color_agreement,visib_fract\n";
  // Correct = ADD-S below a tenth of the diameter against a ground-truth instance; visib = that
  // object's visible fraction in the ground truth (the most visible instance; 0 when absent).
  const auto judge = [&](int obj_id, const SE3d& X_CO, const std::vector<bop::GtEntry>& instances,
                         const std::vector<bop::GtInfoEntry>* info) {
    bool correct = false;
    double visib = 0;
    const apps::DatasetModel& m = models.get(obj_id);
    for (std::size_t g = 0; g < instances.size(); ++g)
      if (instances[g].obj_id == obj_id) {
        correct = correct || eval::adds(X_CO, instances[g].X_CO(), m.points, *m.neighbors) < 0.1 * m.diameter;
        if (info) visib = std::max(visib, (*info)[g].visib_fract);
      }
    return std::pair{correct, visib};
  };
  const auto addTerms = [&](const char* set, int scene_id, int im_id,
                            const std::vector<bop::GtEntry>& instances,
                            const std::vector<bop::GtInfoEntry>* info) {
    if (terms_path.empty() || rgb_only) return;
    int rank = 0, previous = -1;
    for (const PpfCandidate& c : localizer.lastCandidates()) {
      rank = c.obj_id == previous ? rank + 1 : 0, previous = c.obj_id;
      const auto [correct, visib] = judge(c.obj_id, c.X_CO, instances, info);
      const PoseVerification& v = c.check;
      terms << set << ',' << scene_id << ',' << im_id << ',' << c.obj_id << ',' << rank << ',' << int(correct)
            << ',' << v.confidence << ',' << v.depth_agreement << ',' << v.edge_agreement << ','
            << v.visible_fraction << ',' << v.color_agreement << ',' << visib << '\n';
    }
  };
  std::vector<double> frame_ms, vote_ms, cluster_ms, verify_ms, refine_ms, preprocess_ms, correct_scores,
      wrong_scores, absent_scores;
  struct TargetInfo {
    bop::Target target;
    double visib = 1;
  };
  std::vector<TargetInfo> targets;
  int frames = 0;
  for (int scene_id : apps::sceneIds(dataset, split, scene_filter)) {
    if (stopRequested()) break;
    const bop::ScenePaths paths = bop::scenePaths(dataset, split, scene_id);
    const bop::SceneGt gt = bop::readSceneGt(paths.sceneGt());
    const bop::SceneGtInfo gt_info = bop::readSceneGtInfo(paths.sceneGtInfo());
    const bop::SceneCamera cameras = bop::readSceneCamera(paths.sceneCamera());
    int k = 0;
    for (const auto& [im_id, instances] : gt) {
      if (stopRequested()) break;
      if (k++ % every != 0) continue;
      RgbdFrame frame = loadFrame(paths, cameras, im_id, camera);
      if (rgb_only) frame.depth = cv::Mat();
      const std::vector<bop::Target> frame_targets =
          bop::targetsFromGt(scene_id, {{im_id, instances}}, {{im_id, gt_info.at(im_id)}});
      std::vector<int> target_ids;
      for (const auto& t : frame_targets) target_ids.push_back(t.obj_id);
      const auto detections = rgb_only       ? rgb_localizer.detect(frame)
                              : targets_only ? localizer.detectOnly(frame, target_ids)
                                             : localizer.detect(frame);
      frame_ms.push_back(rgb_only ? rgb_localizer.lastMilliseconds() : localizer.timing().total_ms);
      vote_ms.push_back(rgb_only ? 0.0 : localizer.timing().vote_ms);
      preprocess_ms.push_back(rgb_only ? 0.0 : localizer.timing().preprocess_ms);
      cluster_ms.push_back(rgb_only ? 0.0 : localizer.timing().cluster_ms);
      verify_ms.push_back(rgb_only ? 0.0 : localizer.timing().verify_ms);
      refine_ms.push_back(rgb_only ? 0.0 : localizer.timing().refine_ms);
      for (const auto& d : detections) {
        const bool correct = judge(d.obj_id, d.X_CO, instances, nullptr).first;
        (correct ? correct_scores : wrong_scores).push_back(d.score);
        bop::Result r;
        r.scene_id = scene_id, r.im_id = im_id, r.obj_id = d.obj_id, r.score = d.score;
        r.R = d.X_CO.rotationMatrix(), r.t = 1000.0 * d.X_CO.translation();
        r.time = frame_ms.back() / 1000.0;
        results.push_back(r);
      }
      addTerms("targets", scene_id, im_id, instances, &gt_info.at(im_id));
      for (const auto& t : frame_targets) {
        double visib = 1;
        for (std::size_t g = 0; g < instances.size(); ++g)
          if (instances[g].obj_id == t.obj_id) visib = std::min(visib, gt_info.at(im_id)[g].visib_fract);
        targets.push_back({t, visib});
      }
      ++frames;
      if (!quiet)
        std::cout << "\rscene " << scene_id << " frame " << im_id << ": " << detections.size()
                  << " detections, " << frame_ms.back() << " ms   " << std::flush;
    }
  }
  if (!quiet) std::cout << "\n";
  if (!results_path.empty()) bop::writeResults(results_path, results);

  // AR overall and per visibility bin, each on its own targets file.
  const fs::path work = fs::temp_directory_path() / ("poseservo_localize_" + std::to_string(::getpid()));
  fs::create_directories(work);
  std::map<int, eval::ArScores> per_object;
  auto score = [&](double lo, double hi) -> std::pair<eval::ArScores, int> {
    std::vector<bop::Target> subset;
    for (const auto& t : targets)
      if (t.visib >= lo && t.visib <= hi) subset.push_back(t.target);
    if (subset.empty()) return {{}, 0};
    eval::Bop19Config eval_config;
    eval_config.split = split;
    eval_config.targets_path = (work / "targets.json").string();
    bop::writeTargets(eval_config.targets_path, subset);
    const eval::Bop19Scores scores = eval::evaluateBop19(dataset, results, eval_config);
    if (lo == 0.0 && hi == 1.0) per_object = scores.per_object;
    return {scores.overall, int(subset.size())};
  };
  nlohmann::json summary;
  const auto [overall, n_overall] = score(0.0, 1.0);
  std::printf("frames %d, targets %d, estimates %zu\n", frames, n_overall, results.size());
  std::printf("AR %.3f (VSD %.3f, MSSD %.3f, MSPD %.3f)\n", overall.ar, overall.ar_vsd, overall.ar_mssd,
              overall.ar_mspd);
  summary["frames"] = frames, summary["ar"] = overall.ar, summary["ar_vsd"] = overall.ar_vsd;
  summary["ar_mssd"] = overall.ar_mssd, summary["ar_mspd"] = overall.ar_mspd;
  summary["targets"] = n_overall;
  summary["threads"] = threads, summary["targets_only"] = targets_only;
  for (const auto& [obj_id, s] : per_object) {
    std::printf("  object %d: AR %.3f over %d targets\n", obj_id, s.ar, s.targets);
    summary["ar_per_object"][std::to_string(obj_id)] = s.ar;
  }
  // 0.1-0.5, the bin of the earlier figures, and its two halves.
  const std::vector<std::pair<double, double>> bins{{0.95, 1.0}, {0.75, 0.95}, {0.5, 0.75},
                                                    {0.1, 0.5},  {0.3, 0.5},   {0.1, 0.3}};
  nlohmann::json by_visibility = nlohmann::json::array();
  for (const auto& [lo, hi] : bins) {
    const auto [s, n] = score(lo, hi);
    std::printf("  visible %.2f-%.2f: AR %.3f over %d targets\n", lo, hi, s.ar, n);
    by_visibility.push_back({{"visib_min", lo}, {"visib_max", hi}, {"ar", s.ar}, {"targets", n}});
  }
  summary["ar_by_visibility"] = by_visibility;
  fs::remove_all(work);
  std::printf("time per frame (%zu objects): median %.1f ms, p90 %.1f ms (voting median %.1f ms)\n",
              models.ids().size(), quantile(frame_ms, 0.5), quantile(frame_ms, 0.9), quantile(vote_ms, 0.5));
  summary["ms_median"] = quantile(frame_ms, 0.5), summary["ms_p90"] = quantile(frame_ms, 0.9);
  if (!rgb_only) {
    std::printf(
        "  stages, median ms: scene %.1f, voting %.1f, clustering %.1f, verification %.1f, refinement %.1f\n",
        quantile(preprocess_ms, 0.5), quantile(vote_ms, 0.5), quantile(cluster_ms, 0.5),
        quantile(verify_ms, 0.5), quantile(refine_ms, 0.5));
    summary["stage_ms_median"] = {{"scene", quantile(preprocess_ms, 0.5)},
                                  {"voting", quantile(vote_ms, 0.5)},
                                  {"clustering", quantile(cluster_ms, 0.5)},
                                  {"verification", quantile(verify_ms, 0.5)},
                                  {"refinement", quantile(refine_ms, 0.5)}};
  }

  if (!absent.empty() && !stopRequested()) {
    // None of our objects is in these frames: every detection is a false positive.
    const bop::CameraInfo other = bop::readCameraInfo((fs::path(absent) / "camera.json").string());
    PinholeCamerad(other.intrinsics).checkImageSize(camera.width(), camera.height(), "--absent frames");
    long checks = 0, false_positives = 0;
    for (int scene_id : apps::sceneIds(absent, split, {})) {
      const bop::ScenePaths paths = bop::scenePaths(absent, split, scene_id);
      const bop::SceneCamera cameras = bop::readSceneCamera(paths.sceneCamera());
      for (const auto& [im_id, entry] : cameras) {  // every frame: false positives are rare events
        if (stopRequested()) break;
        RgbdFrame frame = loadFrame(paths, cameras, im_id, camera);
        if (rgb_only) frame.depth = cv::Mat();
        const auto detections = rgb_only ? rgb_localizer.detect(frame) : localizer.detect(frame);
        checks += long(models.ids().size());
        false_positives += long(detections.size());
        for (const auto& d : detections) absent_scores.push_back(d.score);
        addTerms("absent", scene_id, im_id, {}, nullptr);
      }
    }
    const double rate = checks ? double(false_positives) / double(checks) : 0.0;
    std::printf("false positives on %ld object-frames without the object: %ld (%.1f %%)\n", checks,
                false_positives, 100 * rate);
    summary["false_positive_rate"] = rate, summary["absent_checks"] = checks;
  }
  // How well the score separates right from wrong: quantiles, and the rates at other thresholds.
  auto quantiles = [](const char* what, const std::vector<double>& v) {
    if (v.empty()) return std::printf("  %s: none\n", what), void();
    std::printf("  %s: %zu, score p5 %.2f, median %.2f, p95 %.2f\n", what, v.size(), quantile(v, 0.05),
                quantile(v, 0.5), quantile(v, 0.95));
  };
  std::printf("detection scores (min_score %.2f):\n", config.min_score);
  quantiles("correct (ADD-S < 0.1 d)", correct_scores);
  quantiles("wrong", wrong_scores);
  quantiles("on frames without the object", absent_scores);
  std::vector<double> not_right = wrong_scores;
  not_right.insert(not_right.end(), absent_scores.begin(), absent_scores.end());
  const double auc = eval::rocAuc(correct_scores, not_right);
  if (!std::isnan(auc)) std::printf("  ROC AUC, correct vs wrong and absent: %.3f\n", auc);
  summary["score_roc_auc"] = std::isnan(auc) ? nlohmann::json() : nlohmann::json(auc);
  summary["correct_detections"] = correct_scores.size(), summary["wrong_detections"] = wrong_scores.size();
  summary["interrupted_by_signal"] = stopSignal();
  if (!json_path.empty()) writeFileAtomically(json_path, summary.dump(2) + "\n");
  if (!terms_path.empty()) writeFileAtomically(terms_path, terms.str());
  apps::reportInterrupted("poseservo-localize", "the figures above are of the " + std::to_string(frames) +
                                                    " frames done (also in --results / --json)");
  return apps::exitStatus();
} catch (const Cancelled& e) {
  // Ctrl-C or SIGTERM while a view model was built, before any result: nothing to write.
  std::fprintf(stderr, "poseservo-localize: interrupted by signal %d (%s); nothing was computed\n",
               stopSignal(), e.what());
  return apps::exitStatus();
} catch (const std::exception& e) {
  std::fprintf(stderr, "poseservo-localize: %s\n", e.what());
  return 1;
}
