#include "poseservo/eval/bop_evaluation.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <functional>
#include <limits>
#include <map>
#include <mutex>
#include <numeric>
#include <set>
#include <thread>
#include <tuple>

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

PinholeCamera<double> vsdRenderCamera(const Eigen::Matrix3d& K, int width, int height) {
  Eigen::Matrix3d shifted = K;
  shifted(0, 2) -= 0.5, shifted(1, 2) -= 0.5;
  return PinholeCamera<double>::fromK(shifted, width, height);
}

double areaUnderCurve(const std::vector<double>& errors, double max_error) {
  require(max_error > 0.0, "areaUnderCurve: max_error must be positive");
  if (errors.empty()) return 0.0;
  double sum = 0.0;
  for (double e : errors) sum += std::max(0.0, 1.0 - e / max_error);
  return sum / double(errors.size());
}

double rocAuc(std::vector<double> positives, std::vector<double> negatives) {
  if (positives.empty() || negatives.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::sort(negatives.begin(), negatives.end());
  double pairs = 0;  // positive above negative: 1, tie: 1/2
  for (const double p : positives) {
    const auto [low, high] = std::equal_range(negatives.begin(), negatives.end(), p);
    pairs += double(low - negatives.begin()) + 0.5 * double(high - low);
  }
  return pairs / (double(positives.size()) * double(negatives.size()));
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

using TargetImages = std::map<std::pair<int, int>, std::map<int, int>>;  // (scene, im) -> obj -> inst_count
using GroupedResults =
    std::map<std::tuple<int, int, int>, std::vector<const bop::Result*>>;  // (scene, im, obj)

Bop19Config withDefaultThresholds(Bop19Config config) {
  if (config.vsd_taus.empty()) config.vsd_taus = steps(0.05, 0.05, 10);
  if (config.vsd_thresholds.empty()) config.vsd_thresholds = steps(0.05, 0.05, 10);
  if (config.mssd_thresholds.empty()) config.mssd_thresholds = steps(0.05, 0.05, 10);
  if (config.mspd_thresholds.empty()) config.mspd_thresholds = steps(5.0, 5.0, 10);
  return config;
}

TargetImages groupTargets(const std::vector<bop::Target>& targets) {
  TargetImages images;
  for (const auto& t : targets) images[{t.scene_id, t.im_id}][t.obj_id] += t.inst_count;
  return images;
}

// The meshes (mm -> m), points, symmetries and ADD-S indices of the target objects; each is added
// to `render_scene` for VSD.
std::map<int, Model> loadModels(const std::string& root, const std::vector<bop::Target>& targets,
                                const bop::ModelsInfo& models_info, const std::string& info_path,
                                const Bop19Config& config, RenderScene& render_scene) {
  std::map<int, Model> models;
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
  return models;
}

std::map<int, Scene> loadScenes(const std::string& root, const std::string& split,
                                const TargetImages& images) {
  std::map<int, Scene> scenes;
  for (const auto& [key, objects] : images) {
    if (scenes.count(key.first)) continue;
    Scene s;
    s.paths = bop::scenePaths(root, split, key.first);
    s.camera = bop::readSceneCamera(s.paths.sceneCamera());
    s.gt = bop::readSceneGt(s.paths.sceneGt());
    s.gt_info = bop::readSceneGtInfo(s.paths.sceneGtInfo());
    scenes[key.first] = std::move(s);
  }
  return scenes;
}

// The image size from camera.json (MSPD is rescaled to 640 px width); 0 x 0 without it.
cv::Size datasetImageSize(const std::string& root) {
  const fs::path camera_json = fs::path(root) / "camera.json";
  if (!fs::exists(camera_json)) return {0, 0};
  const bop::CameraInfo info = bop::readCameraInfo(camera_json.string());
  return {info.intrinsics.width, info.intrinsics.height};
}

// Checks every result and groups the targets' by (scene, image, object); estimates for images or
// objects that are not targets are counted in `ignored` once their ids are known to exist.
GroupedResults groupResults(const std::string& root, const std::string& split,
                            const std::vector<bop::Result>& results, const bop::ModelsInfo& models_info,
                            const TargetImages& target_images, int& ignored) {
  GroupedResults grouped;
  std::map<std::pair<int, int>, double> image_time;
  std::map<int, std::set<int>> scene_images;  // image ids of scenes holding non-target estimates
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
      const bop::ScenePaths paths = bop::scenePaths(root, split, r.scene_id);
      if (!fs::exists(paths.dir, ec)) fail("results", -1, where, "unknown scene id");
      auto known = scene_images.find(r.scene_id);
      if (known == scene_images.end()) {
        std::set<int> ids;
        for (const auto& [im, entries] : bop::readSceneGt(paths.sceneGt())) ids.insert(im);
        known = scene_images.emplace(r.scene_id, std::move(ids)).first;
      }
      if (!known->second.count(r.im_id))
        fail("results", -1, where, "unknown image id (not in " + paths.sceneGt() + ")");
      ++ignored;
      continue;
    }
    grouped[{r.scene_id, r.im_id, r.obj_id}].push_back(&r);
  }
  return grouped;
}

struct ImageCounts {
  std::map<int, Counts> per_object;
  int used = 0;
};

// Scores the targets of one image after another on one thread (render buffers reused: megabyte
// images allocated afresh cost page faults).
class ImageScorer {
 public:
  ImageScorer(const Bop19Config& config, const std::map<int, Model>& models,
              const std::map<int, Scene>& scenes, const GroupedResults& grouped,
              const RenderScene& render_scene, cv::Size image_size)
      : config_(config),
        models_(models),
        scenes_(scenes),
        grouped_(grouped),
        render_scene_(render_scene),
        image_size_(image_size) {}

  ImageCounts score(int scene_id, int im_id, const std::map<int, int>& objects) {
    const Scene& scene = scenes_.at(scene_id);
    const auto cam = scene.camera.find(im_id);
    const auto gt = scene.gt.find(im_id);
    const auto gt_info = scene.gt_info.find(im_id);
    if (cam == scene.camera.end() || gt == scene.gt.end() || gt_info == scene.gt_info.end())
      fail(scene.paths.dir, -1, std::to_string(im_id), "target image missing from scene_camera/gt/gt_info");
    cv::Mat depth;
    int width = image_size_.width, height = image_size_.height;
    if (config_.vsd || width <= 0) {  // the depth image also gives the size when camera.json is absent
      depth = bop::readDepthPng(scene.paths.depth(im_id), cam->second.depth_scale);
      width = depth.cols, height = depth.rows;
    }
    const Eigen::Matrix3d& K = cam->second.K;
    const Image image{
        K, depth, gt->second, gt_info->second, vsdRenderCamera(K, width, height), 640.0 / width};
    ImageCounts out;
    for (const auto& [obj_id, inst_count] : objects) {
      std::vector<const bop::Result*> ests;
      if (const auto it = grouped_.find({scene_id, im_id, obj_id}); it != grouped_.end()) ests = it->second;
      // The top inst_count estimates by score.
      std::stable_sort(ests.begin(), ests.end(), [](auto* a, auto* b) { return a->score > b->score; });
      if (int(ests.size()) > inst_count) ests.resize(std::size_t(inst_count));
      out.used += int(ests.size());
      out.per_object[obj_id] = scoreObject(models_.at(obj_id), obj_id, inst_count, ests, image);
    }
    return out;
  }

 private:
  struct Image {
    Eigen::Matrix3d K;
    cv::Mat depth;  // the test depth image (VSD)
    const std::vector<bop::GtEntry>& gt;
    const std::vector<bop::GtInfoEntry>& gt_info;
    PinholeCamera<double> camera;  // for the VSD renders: the toolkit's pixel convention
    double mspd_scale;
  };

  Counts scoreObject(const Model& model, int obj_id, int inst_count,
                     const std::vector<const bop::Result*>& ests, const Image& image) {
    const std::size_t n_tau = config_.vsd_taus.size(), n_vsd_th = config_.vsd_thresholds.size();
    Counts counts;
    counts.resize(n_tau * n_vsd_th, config_.mssd_thresholds.size(), config_.mspd_thresholds.size());
    std::vector<std::size_t> gt_ids;
    for (std::size_t g = 0; g < image.gt.size(); ++g)
      if (image.gt[g].obj_id == obj_id) gt_ids.push_back(g);
    const std::vector<bool> gt_valid = validInstances(gt_ids, inst_count, image);
    counts.targets = long(std::count(gt_valid.begin(), gt_valid.end(), true));
    std::vector<EstimateErrors> e_vsd(ests.size()), e_mssd(ests.size()), e_mspd(ests.size());
    poseErrors(model, ests, image, gt_ids, e_vsd, e_mssd, e_mspd);
    for (std::size_t p = 0; config_.vsd && p < n_tau; ++p)
      for (std::size_t t = 0; t < n_vsd_th; ++t)
        counts.vsd[p * n_vsd_th + t] = matchGreedy(e_vsd, gt_valid, p, config_.vsd_thresholds[t]);
    for (std::size_t t = 0; config_.mssd && t < config_.mssd_thresholds.size(); ++t)
      counts.mssd[t] = matchGreedy(e_mssd, gt_valid, 0, config_.mssd_thresholds[t]);
    for (std::size_t t = 0; config_.mspd && t < config_.mspd_thresholds.size(); ++t)
      counts.mspd[t] = matchGreedy(e_mspd, gt_valid, 0, config_.mspd_thresholds[t]);
    if (config_.add) addErrors(model, ests, image, gt_ids, gt_valid, counts);
    return counts;
  }

  // Which of the object's instances are targets (Bop19Config::visib_gt_min; the toolkit's
  // eval_calc_scores.py): the inst_count most visible (stable order among equals), or those
  // visible enough.
  std::vector<bool> validInstances(const std::vector<std::size_t>& gt_ids, int inst_count,
                                   const Image& image) const {
    std::vector<bool> valid(gt_ids.size(), false);
    if (config_.visib_gt_min >= 0) {
      for (std::size_t g = 0; g < gt_ids.size(); ++g)
        valid[g] = image.gt_info.at(gt_ids[g]).visib_fract >= config_.visib_gt_min;
      return valid;
    }
    std::vector<std::size_t> order(gt_ids.size());
    std::iota(order.begin(), order.end(), 0);
    std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
      return image.gt_info.at(gt_ids[a]).visib_fract > image.gt_info.at(gt_ids[b]).visib_fract;
    });
    for (std::size_t k = 0; k < order.size() && int(k) < inst_count; ++k) valid[order[k]] = true;
    return valid;
  }

  // VSD, MSSD and MSPD of every estimate against every ground-truth instance of its object.
  void poseErrors(const Model& model, const std::vector<const bop::Result*>& ests, const Image& image,
                  const std::vector<std::size_t>& gt_ids, std::vector<EstimateErrors>& e_vsd,
                  std::vector<EstimateErrors>& e_mssd, std::vector<EstimateErrors>& e_mspd) {
    std::vector<double> taus_m;  // the VSD taus of this object, in metres
    for (double tau : config_.vsd_taus) taus_m.push_back(tau * model.diameter);
    if (depth_gt_.size() < gt_ids.size()) depth_gt_.resize(gt_ids.size());
    std::vector<bool> gt_rendered(gt_ids.size(), false);
    for (std::size_t e = 0; e < ests.size(); ++e) {
      const SE3d X_est = ests[e]->X_CO();
      e_vsd[e].score = e_mssd[e].score = e_mspd[e].score = ests[e]->score;
      if (config_.vsd)
        renderer_.renderInstance(render_scene_, model.instance, image.camera, X_est.inverse(), depth_est_,
                                 nullptr);
      for (std::size_t g = 0; g < gt_ids.size(); ++g) {
        const SE3d X_gt = image.gt[gt_ids[g]].X_CO();
        if (config_.vsd) {
          if (!gt_rendered[g]) {
            gt_rendered[g] = true;
            renderer_.renderInstance(render_scene_, model.instance, image.camera, X_gt.inverse(),
                                     depth_gt_[g], nullptr);
          }
          e_vsd[e].errors.push_back(
              vsd(depth_est_, depth_gt_[g], image.depth, image.K, config_.vsd_delta, taus_m));
        }
        if (config_.mssd)
          e_mssd[e].errors.push_back({mssd(X_est, X_gt, model.points, model.symmetries) / model.diameter});
        if (config_.mspd)
          e_mspd[e].errors.push_back(
              {mspd(X_est, X_gt, model.points, model.symmetries, image.K) * image.mspd_scale});
      }
    }
  }

  // Each valid ground truth takes the error of its best (lowest-ADD) remaining estimate, estimates
  // in score order; a target without one counts as a miss (infinite error).
  void addErrors(const Model& model, const std::vector<const bop::Result*>& ests, const Image& image,
                 const std::vector<std::size_t>& gt_ids, const std::vector<bool>& gt_valid,
                 Counts& counts) const {
    std::vector<bool> used_est(ests.size(), false);
    for (std::size_t g = 0; g < gt_ids.size(); ++g) {
      if (!gt_valid[g]) continue;
      const SE3d X_gt = image.gt[gt_ids[g]].X_CO();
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

  const Bop19Config& config_;
  const std::map<int, Model>& models_;
  const std::map<int, Scene>& scenes_;
  const GroupedResults& grouped_;
  const RenderScene& render_scene_;
  cv::Size image_size_;
  const Renderer renderer_;
  cv::Mat depth_est_;
  std::vector<cv::Mat> depth_gt_;
};

using TargetImageList = std::vector<std::pair<std::pair<int, int>, const std::map<int, int>*>>;

// Every image on `threads` threads (the caller's included); the first exception is rethrown.
std::vector<ImageCounts> scoreImages(const TargetImageList& images,
                                     const std::function<ImageScorer()>& make_scorer, int threads,
                                     const EvalProgress& progress) {
  std::vector<ImageCounts> image_counts(images.size());
  std::atomic<std::size_t> next{0};
  std::atomic<int> done{0};
  std::exception_ptr error;
  std::mutex error_mutex;
  auto work = [&]() {
    try {
      ImageScorer scorer = make_scorer();
      for (std::size_t i = next++; i < images.size(); i = next++) {
        image_counts[i] = scorer.score(images[i].first.first, images[i].first.second, *images[i].second);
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
  for (int t = 1; t < std::max(1, threads); ++t) pool.emplace_back(work);
  work();
  for (auto& th : pool) th.join();
  if (error) std::rethrow_exception(error);
  return image_counts;
}

// Pools the counts overall, per object and per scene into `scores`.
void poolScores(const TargetImageList& images, const std::vector<ImageCounts>& image_counts,
                const Bop19Config& config, Bop19Scores& scores) {
  auto empty = [&]() {
    Counts c;
    c.resize(config.vsd_taus.size() * config.vsd_thresholds.size(), config.mssd_thresholds.size(),
             config.mspd_thresholds.size());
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
    return toScores(c, config.vsd_taus, config.vsd_thresholds, config.mssd_thresholds, config.mspd_thresholds,
                    config);
  };
  scores.overall = score(all);
  for (const auto& [id, c] : per_object) scores.per_object[id] = score(c);
  for (const auto& [id, c] : per_scene) scores.per_scene[id] = score(c);
}

}  // namespace

Bop19Scores evaluateBop19(const std::string& root, const std::vector<bop::Result>& results,
                          const Bop19Config& config_in, const EvalProgress& progress) {
  const auto start = std::chrono::steady_clock::now();
  const Bop19Config config = withDefaultThresholds(config_in);
  const std::string targets_path = config.targets_path.empty()
                                       ? (fs::path(root) / "test_targets_bop19.json").string()
                                       : config.targets_path;
  const std::vector<bop::Target> targets = bop::readTargets(targets_path);
  const TargetImages target_images = groupTargets(targets);
  const std::string info_path = (fs::path(root) / "models" / "models_info.json").string();
  const bop::ModelsInfo models_info = bop::readModelsInfo(info_path);
  RenderScene render_scene;
  const std::map<int, Model> models = loadModels(root, targets, models_info, info_path, config, render_scene);
  const std::map<int, Scene> scenes = loadScenes(root, config.split, target_images);
  const cv::Size image_size = datasetImageSize(root);
  Bop19Scores scores;
  const GroupedResults grouped =
      groupResults(root, config.split, results, models_info, target_images, scores.estimates_ignored);
  TargetImageList images;
  for (const auto& [key, objects] : target_images) images.push_back({key, &objects});
  const auto make_scorer = [&] {
    return ImageScorer(config, models, scenes, grouped, render_scene, image_size);
  };
  poolScores(images, scoreImages(images, make_scorer, config.threads, progress), config, scores);
  scores.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return scores;
}

}  // namespace poseservo::eval
