#pragma once
/// Sparse viewpoint model of an object for region + depth tracking (the ICG family): virtual
/// cameras on a geodesic sphere around the object; per view, contour points with their normals
/// and the foreground/background extent along them, and surface points with normals. Rendered
/// with the project's renderer; cached on disk in a versioned, checksummed file that is rebuilt
/// whenever it is stale (other mesh or config), truncated or corrupt.
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "poseservo/geometry/mesh.hpp"

namespace poseservo {

class ConfigMap;

/// Unit vectors of an icosahedron subdivided `subdivisions` times (10 * 4^n + 2 of them).
std::vector<Eigen::Vector3d> geodesicSphere(int subdivisions);

/// readConfig keys = field names. Defaults: the reference tracker's (2,562 views at 0.8 m).
struct ViewModelConfig {
  int sphere_subdivisions = 4;  ///< 4 -> 2,562 views
  double sphere_radius = 0.8;   ///< m, camera distance of the views
  int contour_points = 200;
  int surface_points = 200;
  int image_size = 400;  ///< px, square render per view; the object fills ~90 % of it
};
void readConfig(ConfigMap& map, ViewModelConfig& config);

/// A point on the silhouette contour of one view, in the object frame O.
struct ContourPoint {
  Eigen::Vector3f p_O;        ///< surface point on the contour
  Eigen::Vector3f normal_O;   ///< contour normal (outwards, perpendicular to the view direction)
  float foreground_distance;  ///< m, inside the silhouette along -normal (at the view distance)
  float background_distance;  ///< m, outside along +normal until the silhouette or image ends
};

/// A visible surface point of one view, in O.
struct SurfacePoint {
  Eigen::Vector3f p_O;
  Eigen::Vector3f normal_O;
};

struct SparseView {
  Eigen::Vector3f direction_O;  ///< unit vector from the object origin to the view's camera
  std::vector<ContourPoint> contour;
  std::vector<SurfacePoint> surface;
};

/// The immutable model (shared read-only by every tracker thread).
class ViewModel {
 public:
  /// Asked between views while a model is built (~10 s for 2,562 views); true throws Cancelled.
  using CancelCheck = std::function<bool()>;

  /// Renders every view of `mesh` (validated). `cancelled` (may be empty) is polled after each
  /// view, so a build stops within one view's time (a few ms).
  static ViewModel build(const TriangleMesh& mesh, const ViewModelConfig& config = {},
                         const CancelCheck& cancelled = {});
  /// Loads `cache_path` if it holds the model of this mesh and config, intact; otherwise builds
  /// it and writes the cache (`rebuilt`, if given, says which happened and why). A cancelled
  /// build writes no cache.
  static ViewModel loadOrBuild(const TriangleMesh& mesh, const ViewModelConfig& config,
                               const std::string& cache_path, std::string* rebuilt = nullptr,
                               const CancelCheck& cancelled = {});

  const std::vector<SparseView>& views() const { return views_; }
  const ViewModelConfig& config() const { return config_; }
  /// Index of the view whose direction is closest to `direction_O` (camera position seen from O):
  /// the largest dot product, the lowest index among equals. With 256 views or more it looks at
  /// the views listed for the direction's cell of a cube map (about 30 of 2,562), and scans them
  /// all only when the best listed one is too far off for the list to be sure to hold the closest.
  std::size_t closestView(const Eigen::Vector3d& direction_O) const;

  /// Writes / reads the cache file. read returns nullopt with `why` set when the file is missing,
  /// of another version, for another mesh or config (`key`), truncated or failing its checksum.
  void write(const std::string& path) const;
  static std::optional<ViewModel> read(const std::string& path, std::uint64_t key, std::string* why);
  /// Identifies mesh geometry + config; stored in the cache.
  static std::uint64_t cacheKey(const TriangleMesh& mesh, const ViewModelConfig& config);
  std::uint64_t key() const { return key_; }

 private:
  ViewModelConfig config_;
  std::uint64_t key_ = 0;
  std::vector<SparseView> views_;
  // closestView's lookup: a cube map of kCubeCells x kCubeCells cells per face. Cell k lists, in
  // index order, cell_views_[cell_offsets_[k] .. cell_offsets_[k + 1]): every view within the
  // cell's angular radius plus a margin of its centre. A listed view whose dot product with the
  // direction is >= exact_cos_ is within the margin, so no unlisted view can be closer.
  static constexpr int kCubeCells = 16;
  std::vector<std::uint32_t> cell_offsets_, cell_views_;
  float exact_cos_ = 2.f;  // > 1: no lookup (few views)
  void indexViews();
};

}  // namespace poseservo
