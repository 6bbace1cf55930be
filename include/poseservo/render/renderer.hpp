#pragma once
/// CPU renderer: depth (z along the optical axis), normals, instance masks and a shaded colour
/// image of several textured objects, analytic spheres, a background plane and a background
/// image, seen through a pinhole camera (with or without distortion). Embree casts the rays
/// (shadows; primary visibility through distorted cameras or objects crossing the image plane);
/// an exact z-buffer rasteriser gives primary visibility otherwise. Both give the same images.
///
/// RenderScene is the mutable world (objects and their poses X_WO); Renderer holds the lighting
/// settings and is const while rendering, so several threads may render one committed scene.
#include <array>
#include <memory>
#include <optional>
#include <string>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "poseservo/core/camera.hpp"
#include "poseservo/core/se3.hpp"
#include "poseservo/geometry/mesh.hpp"

namespace poseservo {

class ConfigMap;

/// Infinite plane n_W . p_W = offset (a table or floor) with a tiled texture or a flat colour.
struct BackgroundPlane {
  Eigen::Vector3d normal_W{0.0, 0.0, 1.0};
  double offset = 0.0;     ///< metres along normal_W from the world origin
  double tile_size = 0.5;  ///< metres covered by one repetition of the texture
  Material material{};     ///< texture (tiled) or diffuse colour
};

/// The objects of a scene: meshes (shared by instances) placed at poses X_WO.
class RenderScene {
 public:
  /// `embree_config` is passed to rtcNewDevice ("threads=1" keeps BVH builds on the caller's core).
  explicit RenderScene(const std::string& embree_config = "threads=1");
  ~RenderScene();
  RenderScene(RenderScene&&) noexcept;
  RenderScene& operator=(RenderScene&&) noexcept;
  RenderScene(const RenderScene&) = delete;
  RenderScene& operator=(const RenderScene&) = delete;

  /// Adds a mesh (validated; the scene keeps it alive) and returns its id.
  int addMesh(std::shared_ptr<const TriangleMesh> mesh);
  /// Places an instance of mesh `mesh_id` at X_WO; returns the instance id (mask value = id + 1).
  int addInstance(int mesh_id, const SE3d& X_WO);
  /// An analytic sphere (exact depth, no tessellation) centred at X_WO's origin.
  int addSphere(double radius, const SE3d& X_WO, const Material& material = {});

  void setPose(int instance, const SE3d& X_WO);
  const SE3d& pose(int instance) const;
  void setVisible(int instance, bool visible);
  bool visible(int instance) const;
  int instanceCount() const;
  /// The mesh of an instance (nullptr for an analytic sphere).
  const TriangleMesh* instanceMesh(int instance) const;

  void setBackgroundPlane(const BackgroundPlane& plane);
  void clearBackgroundPlane();
  const std::optional<BackgroundPlane>& backgroundPlane() const;
  /// Shown where rays hit nothing (resized to the image); empty to use the settings' colour.
  void setBackgroundImage(const cv::Mat& bgr);
  const cv::Mat& backgroundImage() const;

  /// Rebuilds the acceleration structure after additions, pose or visibility changes.
  /// Rendering an uncommitted scene throws InvalidArgument.
  void commit();
  bool committed() const;

  struct Impl;
  const Impl& impl() const { return *impl_; }

 private:
  std::unique_ptr<Impl> impl_;
};

/// A light of the colour image. Directional lights shine along `vector`; point lights sit at it.
struct Light {
  bool enabled = true;
  bool point = false;            ///< false: directional
  bool in_camera_frame = false;  ///< vector is in the camera frame C (a head lamp) instead of W
  std::array<double, 3> vector{0.3, 0.2, -1.0};
  std::array<double, 3> color{1.0, 1.0, 1.0};
  double intensity = 0.7;
};
void readConfig(ConfigMap& map, Light& light);

/// Lighting and output options; readConfig keys = field names.
struct RenderSettings {
  std::array<double, 3> ambient{0.35, 0.35, 0.35};
  Light key_light{};                                                            ///< directional, world frame
  Light fill_light{true, true, true, {0.0, -0.1, 0.0}, {1.0, 1.0, 1.0}, 0.25};  ///< point light at the camera
  bool shadows = false;                                      ///< occlusion rays towards each light
  std::array<double, 3> background_color{0.25, 0.25, 0.28};  ///< RGB [0, 1] where nothing is hit
  int threads = 1;                                           ///< rows are interleaved over this many threads
  bool cull_to_bounds = true;  ///< trace only pixels inside the projected boxes of the objects
  /// Primary visibility by exact z-buffer rasterisation when the camera has no distortion and all
  /// objects are in front of it (~10x faster); false: Embree ray casting for every pixel.
  bool rasterize = true;
};
void readConfig(ConfigMap& map, RenderSettings& settings);

/// Which images to produce.
struct RenderRequest {
  bool depth = true;
  bool normals = false;
  bool instances = true;
  bool color = false;
};

/// Rendered images, camera-sized. Pixels with nothing are 0 (depth, normals, instances) or the
/// background (colour).
struct RenderImages {
  cv::Mat depth;      ///< CV_32F, metres along the optical axis
  cv::Mat normals;    ///< CV_32FC3, unit normals in the camera frame, facing the camera
  cv::Mat instances;  ///< CV_16U, instance id + 1 of the visible surface (the plane counts as 0)
  cv::Mat color;      ///< CV_8UC3, BGR
};

class Renderer {
 public:
  explicit Renderer(RenderSettings settings = {});
  const RenderSettings& settings() const { return settings_; }

  /// Renders the committed scene seen from camera pose X_WC (optical frame: x right, y down, z forward).
  void render(const RenderScene& scene, const PinholeCamera<double>& camera, const SE3d& X_WC,
              const RenderRequest& request, RenderImages& images) const;

  /// Depth (CV_32F) and silhouette (CV_8U 255/0) of one instance alone: other objects and the
  /// plane are ignored (BOP's `mask/`). `mask` may be nullptr.
  void renderInstance(const RenderScene& scene, int instance, const PinholeCamera<double>& camera,
                      const SE3d& X_WC, cv::Mat& depth, cv::Mat* mask) const;

 private:
  RenderSettings settings_;
};

}  // namespace poseservo
