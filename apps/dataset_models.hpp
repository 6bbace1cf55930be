#pragma once
// The objects of a BOP dataset as the tracking apps need them: view models (built once per mesh
// and cached on disk), model points for ADD / ADD-S, and diameters.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "poseservo/dataset/bop.hpp"
#include "poseservo/eval/pose_error.hpp"
#include "poseservo/geometry/mesh.hpp"
#include "poseservo/perception/ppf_localizer.hpp"
#include "poseservo/perception/view_model.hpp"
#include "poseservo/runtime/stop_signal.hpp"

namespace poseservo::apps {

/// The view-model cache folder: `option` if given, else $XDG_CACHE_HOME/poseservo/view_models,
/// ~/.cache/poseservo/view_models, or the temp folder.
inline std::string viewModelCacheDir(const std::string& option) {
  if (!option.empty()) return option;
  if (const char* xdg = std::getenv("XDG_CACHE_HOME")) return std::string(xdg) + "/poseservo/view_models";
  if (const char* home = std::getenv("HOME")) return std::string(home) + "/.cache/poseservo/view_models";
  return (std::filesystem::temp_directory_path() / "poseservo_view_models").string();
}

/// The scene ids to use: `filter` if given, else every scene folder under <dataset>/<split>;
/// sorted. Throws InputError naming the folder when there is none.
inline std::vector<int> sceneIds(const std::string& dataset, const std::string& split,
                                 const std::vector<int>& filter) {
  namespace fs = std::filesystem;
  std::vector<int> scenes = filter.empty() ? bop::listSceneIds(dataset, split) : filter;
  std::sort(scenes.begin(), scenes.end());
  if (scenes.empty()) throw InputError({(fs::path(dataset) / split).string(), -1, {}}, "no scenes");
  return scenes;
}

/// The cache file of a mesh's view model in `view_model_cache_dir` (created).
inline std::string viewModelCacheFile(const std::string& view_model_cache_dir, const TriangleMesh& mesh,
                                      const ViewModelConfig& config = {}) {
  std::filesystem::create_directories(view_model_cache_dir);
  return (std::filesystem::path(view_model_cache_dir) /
          (std::to_string(ViewModel::cacheKey(mesh, config)) + ".psvm"))
      .string();
}

/// The cache file of a mesh's PPF model: ppf_models/ next to the view-model cache folder (created).
inline std::string ppfModelCacheFile(const std::string& view_model_cache_dir, const TriangleMesh& mesh,
                                     const PpfModelConfig& config = {}) {
  const std::filesystem::path dir = std::filesystem::path(view_model_cache_dir).parent_path() / "ppf_models";
  std::filesystem::create_directories(dir);
  return (dir / (std::to_string(PpfModel::cacheKey(mesh, config)) + ".psppf")).string();
}

struct DatasetModel {
  std::shared_ptr<const TriangleMesh> mesh;  ///< metres
  std::shared_ptr<const ViewModel> view_model;
  Eigen::Matrix3Xd points;                                  ///< m, at most ~2,000 mesh vertices
  double diameter = 0;                                      ///< m
  std::shared_ptr<const eval::NearestNeighbors> neighbors;  ///< ADD-S queries on `points`
};

class DatasetModels {
 public:
  DatasetModels(const std::string& root, const std::string& cache_dir, bool quiet)
      : root_(root),
        cache_(cache_dir),
        quiet_(quiet),
        info_(bop::readModelsInfo((std::filesystem::path(root) / "models" / "models_info.json").string())) {
    std::filesystem::create_directories(cache_);
  }

  /// Loads obj_XXXXXX.ply (mm) and its view model on first use. Throws InputError for unknown ids.
  /// The object ids of models_info.json, ascending.
  std::vector<int> ids() const {
    std::vector<int> out;
    for (const auto& [id, info] : info_) out.push_back(id);
    return out;
  }
  const std::string& cacheDir() const { return cache_; }

  /// The PPF model of an object, cached in ppf_models/ next to the view-model cache folder.
  std::shared_ptr<const PpfModel> ppfModel(int obj_id, const PpfModelConfig& config = {}) {
    const DatasetModel& m = get(obj_id);
    const std::string file = ppfModelCacheFile(cache_, *m.mesh, config);
    const auto start = std::chrono::steady_clock::now();
    std::string why;
    auto model = std::make_shared<const PpfModel>(
        PpfModel::loadOrBuild(*m.mesh, config, file, &why, [] { return stopRequested(); }));
    if (!quiet_ && !why.empty())
      std::cout << "built the PPF model of object " << obj_id << " (" << model->points().cols() << " points, "
                << model->pairCount() << " pairs) in "
                << std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() << " s\n";
    return model;
  }

  const DatasetModel& get(int obj_id) {
    const auto it = models_.find(obj_id);
    if (it != models_.end()) return it->second;
    const auto info = info_.find(obj_id);
    if (info == info_.end())
      throw InputError({root_ + "/models/models_info.json", -1, std::to_string(obj_id)}, "unknown object id");
    char name[32];
    std::snprintf(name, sizeof name, "obj_%06d.ply", obj_id);
    MeshLoadOptions mm;
    mm.unit = LengthUnit::millimeter;
    DatasetModel m;
    m.mesh = std::make_shared<const TriangleMesh>(
        loadMesh((std::filesystem::path(root_) / "models" / name).string(), mm));
    const TriangleMesh& mesh = *m.mesh;
    std::string why;
    const auto start = std::chrono::steady_clock::now();
    const std::string cache_file = viewModelCacheFile(cache_, mesh);
    if (!quiet_) std::cout << "object " << obj_id << ": loading or building its view model" << std::endl;
    m.view_model = std::make_shared<const ViewModel>(
        ViewModel::loadOrBuild(mesh, {}, cache_file, &why, [] { return stopRequested(); }));
    if (!quiet_ && !why.empty())
      std::cout << "built the view model of object " << obj_id << " in "
                << std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() << " s\n";
    const Eigen::Index n = mesh.vertices.cols(), stride = std::max<Eigen::Index>(1, n / 2000);
    m.points.resize(3, (n + stride - 1) / stride);
    for (Eigen::Index i = 0, k = 0; i < n; i += stride, ++k)
      m.points.col(k) = mesh.vertices.col(i).cast<double>();
    m.diameter = info->second.diameter / 1000.0;
    m.neighbors = std::make_shared<const eval::NearestNeighbors>(m.points);
    return models_.emplace(obj_id, std::move(m)).first->second;
  }

 private:
  std::string root_, cache_;
  bool quiet_;
  bop::ModelsInfo info_;
  std::map<int, DatasetModel> models_;
};

}  // namespace poseservo::apps
