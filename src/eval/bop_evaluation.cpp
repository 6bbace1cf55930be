#include "poseservo/eval/bop_evaluation.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <limits>
#include <mutex>
#include <numeric>
#include <set>
#include <thread>

#include <opencv2/core.hpp>

#include "poseservo/core/error.hpp"
#include "poseservo/eval/pose_error.hpp"
#include "poseservo/geometry/mesh.hpp"
#include "poseservo/render/renderer.hpp"

namespace poseservo::eval {

namespace fs = std::filesystem;

int matchGreedy(const std::vector<EstimateErrors>& estimates, const std::vector<bool>& gt_valid,
                std::size_t k, double threshold) {
  std::vector<std::size_t> order(estimates.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return estimates[a].score > estimates[b].score; });
  std::vector<bool> taken(gt_valid.size(), false);
  int matched_valid = 0;
  for (std::size_t e : order) {
    int best = -1;
    double best_error = threshold;  // strictly below the threshold
    for (std::size_t g = 0; g < gt_valid.size(); ++g) {
      if (taken[g] || !gt_valid[g]) continue;  // as the toolkit: only valid, unmatched ground truths
      const double error = estimates[e].errors[g][k];
      if (error < best_error) best_error = error, best = int(g);
    }
    if (best < 0) continue;
    taken[std::size_t(best)] = true;
    ++matched_valid;
  }
  return matched_valid;
}

double areaUnderCurve(const std::vector<double>& errors, double max_error) {
  require(max_error > 0.0, "areaUnderCurve: max_error must be positive");
  if (errors.empty()) return 0.0;
  double sum = 0.0;
  for (double e : errors) sum += std::max(0.0, 1.0 - e / max_error);
  return sum / double(errors.size());
}

namespace {

std::vector<double> steps(double first, double step, int count) {
  std::vector<double> v;
  for (int i = 0; i < count; ++i) v.push_back(first + step * i);
  return v;
}

// Matched counts of a set of targets: [param set * thresholds + threshold] per error type.
struct Counts {
  std::vector<long> vsd, mssd, mspd;
  long targets = 0;
  std::vector<double> add, adds, add_s;  // per target instance (m; infinity without an estimate)
  void resize(std::size_t n_vsd, std::size_t n_th_mssd, std::size_t n_th_mspd) {
    vsd.assign(n_vsd, 0), mssd.assign(n_th_mssd, 0), mspd.assign(n_th_mspd, 0);
  }
  Counts& operator+=(const Counts& o) {
    for (std::size_t i = 0; i < vsd.size(); ++i) vsd[i] += o.vsd[i];
    for (std::size_t i = 0; i < mssd.size(); ++i) mssd[i] += o.mssd[i];
    for (std::size_t i = 0; i < mspd.size(); ++i) mspd[i] += o.mspd[i];
    targets += o.targets;
    add.insert(add.end(), o.add.begin(), o.add.end());
    adds.insert(adds.end(), o.adds.begin(), o.adds.end());
    add_s.insert(add_s.end(), o.add_s.begin(), o.add_s.end());
    return *this;
  }
};

struct Model {
  std::shared_ptr<TriangleMesh> mesh;
  Eigen::Matrix3Xd points;
  double diameter = 0.0;  // m
  std::vector<SE3d> symmetries;
  bool symmetric = false;
  std::shared_ptr<NearestNeighbors> index;  // for ADD-S
  int instance = -1;                        // in the VSD render scene
};

struct Scene {
  bop::SceneCamera camera;
  bop::SceneGt gt;
  bop::SceneGtInfo gt_info;
  bop::ScenePaths paths;
};

[[noreturn]] void fail(const std::string& file, int line, const std::string& field,
                       const std::string& message) {
  throw InputError(SourceLocation{file, line, field}, message);
}

ArScores toScores(const Counts& c, const std::vector<double>& taus, const std::vector<double>& th_vsd,
                  const std::vector<double>& th_mssd, const std::vector<double>& th_mspd,
                  const Bop19Config& config) {
  ArScores s;
  s.targets = int(c.targets);
  const double n = double(std::max<long>(1, c.targets));
  auto curve = [&](const std::vector<long>& counts, const std::vector<double>& thresholds,
                   std::size_t params) {
    RecallCurve r;
    r.thresholds = thresholds;
    r.recall.assign(thresholds.size(), 0.0);
    for (std::size_t p = 0; p < params; ++p)
      for (std::size_t t = 0; t < thresholds.size(); ++t)
        r.recall[t] += double(counts[p * thresholds.size() + t]) / n / double(params);
    return r;
  };
  auto mean = [](const RecallCurve& r) {
    return r.recall.empty()
               ? 0.0
               : std::accumulate(r.recall.begin(), r.recall.end(), 0.0) / double(r.recall.size());
  };
  int used = 0;
  double sum = 0.0;
  if (config.vsd) s.vsd = curve(c.vsd, th_vsd, taus.size()), s.ar_vsd = mean(s.vsd), sum += s.ar_vsd, ++used;
  if (config.mssd) s.mssd = curve(c.mssd, th_mssd, 1), s.ar_mssd = mean(s.mssd), sum += s.ar_mssd, ++used;
  if (config.mspd) s.mspd = curve(c.mspd, th_mspd, 1), s.ar_mspd = mean(s.mspd), sum += s.ar_mspd, ++used;
  s.ar = used ? sum / used : 0.0;
  if (config.add) {
    s.auc_add = areaUnderCurve(c.add, config.add_max_error);
    s.auc_adds = areaUnderCurve(c.adds, config.add_max_error);
    s.auc_add_s = areaUnderCurve(c.add_s, config.add_max_error);
  }
  return s;
}

}  // namespace

Bop19Scores evaluateBop19(const std::string& root, const std::vector<bop::Result>& results,
                          const Bop19Config& config_in, const EvalProgress& progress) {
  const auto start = std::chrono::steady_clock::now();
  Bop19Config config = config_in;
  if (config.vsd_taus.empty()) config.vsd_taus = steps(0.05, 0.05, 10);
  if (config.vsd_thresholds.empty()) config.vsd_thresholds = steps(0.05, 0.05, 10);
  if (config.mssd_thresholds.empty()) config.mssd_thresholds = steps(0.05, 0.05, 10);
  if (config.mspd_thresholds.empty()) config.mspd_thresholds = steps(5.0, 5.0, 10);
  const auto& taus = config.vsd_taus;
  const std::size_t n_tau = taus.size(), n_vsd_th = config.vsd_thresholds.size();

  // Targets, grouped by image.
  const std::string targets_path = config.targets_path.empty()
                                       ? (fs::path(root) / "test_targets_bop19.json").string()
                                       : config.targets_path;
  const std::vector<bop::Target> targets = bop::readTargets(targets_path);
  std::map<std::pair<int, int>, std::map<int, int>> target_images;  // (scene, im) -> obj -> inst_count
  for (const auto& t : targets) target_images[{t.scene_id, t.im_id}][t.obj_id] += t.inst_count;

  // Models of the target objects.
  const std::string info_path = (fs::path(root) / "models" / "models_info.json").string();
  const bop::ModelsInfo models_info = bop::readModelsInfo(info_path);
  std::map<int, Model> models;
  RenderScene render_scene;
  MeshLoadOptions mm;
  mm.unit = LengthUnit::millimeter;
  for (const auto& t : targets) {
    if (models.count(t.obj_id)) continue;
    const auto info = models_info.find(t.obj_id);
    if (info == models_info.end())
      fail(info_path, -1, std::to_string(t.obj_id),
           "object of test_targets_bop19.json missing from models_info");
    char name[32];
    std::snprintf(name, sizeof name, "obj_%06d.ply", t.obj_id);
    Model m;
    m.mesh = std::make_shared<TriangleMesh>(loadMesh((fs::path(root) / "models" / name).string(), mm));
    m.points = m.mesh->vertices.cast<double>();
    m.diameter = info->second.diameter / 1000.0;
    m.symmetries = bop::symmetryTransformations(info->second, config.max_symmetry_step);
    m.symmetric = m.symmetries.size() > 1;
    if (config.add) m.index = std::make_shared<NearestNeighbors>(m.points);
    if (config.vsd) m.instance = render_scene.addInstance(render_scene.addMesh(m.mesh), SE3d());
    models[t.obj_id] = std::move(m);
  }
  render_scene.commit();

  // Scenes of the targets.
  std::map<int, Scene> scenes;
  for (const auto& [key, objects] : target_images) {
    if (scenes.count(key.first)) continue;
    Scene s;
    s.paths = bop::scenePaths(root, config.split, key.first);
    s.camera = bop::readSceneCamera(s.paths.sceneCamera());
    s.gt = bop::readSceneGt(s.paths.sceneGt());
    s.gt_info = bop::readSceneGtInfo(s.paths.sceneGtInfo());
    scenes[key.first] = std::move(s);
  }

  // The image size (MSPD is rescaled to 640 px width): camera.json, else each depth image.
  cv::Size image_size(0, 0);
  if (const fs::path camera_json = fs::path(root) / "camera.json"; fs::exists(camera_json)) {
    const bop::CameraInfo info = bop::readCameraInfo(camera_json.string());
    image_size = cv::Size(info.intrinsics.width, info.intrinsics.height);
  }

  // Results: checked, grouped by (scene, image, object).
  std::map<std::tuple<int, int, int>, std::vector<const bop::Result*>> grouped;
  std::map<std::pair<int, int>, double> image_time;
  std::map<int, std::set<int>> scene_images;  // image ids of scenes holding non-target estimates
  Bop19Scores scores;
  for (std::size_t i = 0; i < results.size(); ++i) {
    const bop::Result& r = results[i];
    const std::string where = detail::concat("result ", i + 1, " (scene ", r.scene_id, ", image ", r.im_id,
                                             ", object ", r.obj_id, ")");
    if (!r.R.allFinite() || !r.t.allFinite() || !std::isfinite(r.score))
      fail("results", -1, where, "non-finite R, t or score");
    if ((r.R.transpose() * r.R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() > 1e-4 ||
        r.R.determinant() < 0.0)
      fail("results", -1, where, "R is not a rotation (orthonormal, det +1) to 1e-4");
    if (!models_info.count(r.obj_id)) fail("results", -1, where, "unknown object id");
    const auto [it, fresh] = image_time.emplace(std::pair{r.scene_id, r.im_id}, r.time);
    if (!fresh && it->second != r.time)
      fail("results", -1, where,
           detail::concat("time ", r.time, " differs from ", it->second, " of the same image"));
    const auto image = target_images.find({r.scene_id, r.im_id});
    if (image == target_images.end() || !image->second.count(r.obj_id)) {
      // Not a target: check that the ids exist at all, then leave it out as the protocol does.
      std::error_code ec;
      const bop::ScenePaths paths = bop::scenePaths(root, config.split, r.scene_id);
      if (!fs::exists(paths.dir, ec)) fail("results", -1, where, "unknown scene id");
      auto known = scene_images.find(r.scene_id);
      if (known == scene_images.end()) {
        std::set<int> ids;
        for (const auto& [im, entries] : bop::readSceneGt(paths.sceneGt())) ids.insert(im);
        known = scene_images.emplace(r.scene_id, std::move(ids)).first;
      }
      if (!known->second.count(r.im_id))
        fail("results", -1, where, "unknown image id (not in " + paths.sceneGt() + ")");
      ++scores.estimates_ignored;
      continue;
    }
    grouped[{r.scene_id, r.im_id, r.obj_id}].push_back(&r);
  }

  // Scoring, in parallel over images.
  std::vector<std::pair<std::pair<int, int>, const std::map<int, int>*>> images;
  for (const auto& [key, objects] : target_images) images.push_back({key, &objects});
  struct ImageCounts {
    std::map<int, Counts> per_object;
    int used = 0;
  };
  std::vector<ImageCounts> image_counts(images.size());
  std::atomic<std::size_t> next{0};
  std::atomic<int> done{0};
  std::exception_ptr error;
  std::mutex error_mutex;
  const Renderer renderer;
  auto work = [&]() {
    // Render buffers reused across images: megabyte images allocated afresh cost page faults.
    cv::Mat depth_est;
    std::vector<cv::Mat> depth_gt;
    try {
      for (std::size_t i = next++; i < images.size(); i = next++) {
        const auto [scene_id, im_id] = images[i].first;
        const Scene& scene = scenes.at(scene_id);
        const auto cam = scene.camera.find(im_id);
        const auto gt = scene.gt.find(im_id);
        const auto gt_info = scene.gt_info.find(im_id);
        if (cam == scene.camera.end() || gt == scene.gt.end() || gt_info == scene.gt_info.end())
          fail(scene.paths.dir, -1, std::to_string(im_id),
               "target image missing from scene_camera/gt/gt_info");
        const Eigen::Matrix3d& K = cam->second.K;
        cv::Mat depth_test;
        int width = image_size.width, height = image_size.height;
        if (config.vsd || width <= 0) {  // the depth image also gives the size when camera.json is absent
          depth_test = bop::readDepthPng(scene.paths.depth(im_id), cam->second.depth_scale);
          width = depth_test.cols, height = depth_test.rows;
        }
        const PinholeCamera<double> camera = PinholeCamera<double>::fromK(K, width, height);
        const double mspd_scale = 640.0 / width;
        ImageCounts& out = image_counts[i];
        for (const auto& [obj_id, inst_count] : *images[i].second) {
          const Model& model = models.at(obj_id);
          Counts counts;
          counts.resize(n_tau * n_vsd_th, config.mssd_thresholds.size(), config.mspd_thresholds.size());
          std::vector<std::size_t> gt_ids;
          std::vector<bool> gt_valid;
          for (std::size_t g = 0; g < gt->second.size(); ++g)
            if (gt->second[g].obj_id == obj_id) {
              gt_ids.push_back(g);
              gt_valid.push_back(gt_info->second.at(g).visib_fract >= config.min_visib_fract);
            }
          counts.targets = inst_count;  // the targets file's count of instances visible enough
          // The top inst_count estimates by score.
          std::vector<const bop::Result*> ests;
          if (const auto it = grouped.find({scene_id, im_id, obj_id}); it != grouped.end()) ests = it->second;
          std::stable_sort(ests.begin(), ests.end(), [](auto* a, auto* b) { return a->score > b->score; });
          if (int(ests.size()) > inst_count) ests.resize(std::size_t(inst_count));
          out.used += int(ests.size());
          std::vector<double> taus_m;  // the VSD taus of this object, in metres
          for (double tau : taus) taus_m.push_back(tau * model.diameter);
          std::vector<EstimateErrors> e_vsd(ests.size()), e_mssd(ests.size()), e_mspd(ests.size());
          if (depth_gt.size() < gt_ids.size()) depth_gt.resize(gt_ids.size());
          std::vector<bool> gt_rendered(gt_ids.size(), false);
          for (std::size_t e = 0; e < ests.size(); ++e) {
            const SE3d X_est = ests[e]->X_CO();
            e_vsd[e].score = e_mssd[e].score = e_mspd[e].score = ests[e]->score;
            if (config.vsd)
              renderer.renderInstance(render_scene, model.instance, camera, X_est.inverse(), depth_est,
                                      nullptr);
            for (std::size_t g = 0; g < gt_ids.size(); ++g) {
              const SE3d X_gt = gt->second[gt_ids[g]].X_CO();
              if (config.vsd) {
                if (!gt_rendered[g]) {
                  gt_rendered[g] = true;
                  renderer.renderInstance(render_scene, model.instance, camera, X_gt.inverse(), depth_gt[g],
                                          nullptr);
                }
                const std::vector<double> errs =
                    vsd(depth_est, depth_gt[g], depth_test, K, config.vsd_delta, taus_m);
                e_vsd[e].errors.push_back(errs);
              }
              if (config.mssd)
                e_mssd[e].errors.push_back(
                    {mssd(X_est, X_gt, model.points, model.symmetries) / model.diameter});
              if (config.mspd)
                e_mspd[e].errors.push_back(
                    {mspd(X_est, X_gt, model.points, model.symmetries, K) * mspd_scale});
            }
          }
          for (std::size_t p = 0; config.vsd && p < n_tau; ++p)
            for (std::size_t t = 0; t < n_vsd_th; ++t)
              counts.vsd[p * n_vsd_th + t] = matchGreedy(e_vsd, gt_valid, p, config.vsd_thresholds[t]);
          for (std::size_t t = 0; config.mssd && t < config.mssd_thresholds.size(); ++t)
            counts.mssd[t] = matchGreedy(e_mssd, gt_valid, 0, config.mssd_thresholds[t]);
          for (std::size_t t = 0; config.mspd && t < config.mspd_thresholds.size(); ++t)
            counts.mspd[t] = matchGreedy(e_mspd, gt_valid, 0, config.mspd_thresholds[t]);
          if (config.add) {
            // Each valid ground truth takes the error of its best (lowest-ADD) remaining estimate,
            // estimates in score order; a target without one counts as a miss (infinite error).
            std::vector<bool> used_est(ests.size(), false);
            for (std::size_t g = 0; g < gt_ids.size(); ++g) {
              if (!gt_valid[g]) continue;
              const SE3d X_gt = gt->second[gt_ids[g]].X_CO();
              double best_add = std::numeric_limits<double>::infinity(), best_adds = best_add;
              int best = -1;
              for (std::size_t e = 0; e < ests.size(); ++e) {
                if (used_est[e]) continue;
                const double a = add(ests[e]->X_CO(), X_gt, model.points);
                if (a < best_add) best_add = a, best = int(e);
              }
              if (best >= 0) {
                used_est[std::size_t(best)] = true;
                best_adds = adds(ests[std::size_t(best)]->X_CO(), X_gt, model.points, *model.index);
              }
              counts.add.push_back(best_add);
              counts.adds.push_back(best_adds);
              counts.add_s.push_back(model.symmetric ? best_adds : best_add);
            }
          }
          out.per_object[obj_id] = counts;
        }
        const int finished = ++done;
        if (progress) progress(finished, int(images.size()));
      }
    } catch (...) {
      std::lock_guard<std::mutex> lock(error_mutex);
      if (!error) error = std::current_exception();
      next = images.size();
    }
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < std::max(1, config.threads); ++t) pool.emplace_back(work);
  work();
  for (auto& th : pool) th.join();
  if (error) std::rethrow_exception(error);

  // Pool the counts.
  auto empty = [&]() {
    Counts c;
    c.resize(n_tau * n_vsd_th, config.mssd_thresholds.size(), config.mspd_thresholds.size());
    return c;
  };
  Counts all = empty();
  std::map<int, Counts> per_object, per_scene;
  for (std::size_t i = 0; i < images.size(); ++i) {
    scores.estimates_used += image_counts[i].used;
    for (const auto& [obj_id, c] : image_counts[i].per_object) {
      all += c;
      per_object.try_emplace(obj_id, empty()).first->second += c;
      per_scene.try_emplace(images[i].first.first, empty()).first->second += c;
    }
  }
  const auto score = [&](const Counts& c) {
    return toScores(c, taus, config.vsd_thresholds, config.mssd_thresholds, config.mspd_thresholds, config);
  };
  scores.overall = score(all);
  for (const auto& [id, c] : per_object) scores.per_object[id] = score(c);
  for (const auto& [id, c] : per_scene) scores.per_scene[id] = score(c);
  scores.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return scores;
}

}  // namespace poseservo::eval
