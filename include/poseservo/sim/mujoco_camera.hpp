#pragma once
/// Colour and depth rendered by MuJoCo (offscreen, headless through EGL): an independent renderer
/// beside the project's ray caster (render/renderer.hpp), to cross-check the camera model and
/// depth and to feed the tracker images it was not built with.
///
/// The meshes become mocap bodies of a MuJoCo model (vertices, normals, texture coordinates and
/// the texture as given; contacts off), the camera a mocap body with a camera on it, a
/// background plane MuJoCo's plane geom. Camera
/// conventions: poseservo's optical frame C (x right, y down, z forward) is MuJoCo's camera
/// frame (x right, y up, looking along -z) turned by pi about x; MuJoCo's camera has square
/// pixels and the principal point at the image centre, so fx = fy, cx = (width - 1) / 2,
/// cy = (height - 1) / 2 and no distortion are required, and fovy = 2 atan(height / (2 fy)).
/// Depth is the OpenGL z-buffer z in [0, 1] turned into metres along the optical axis,
/// d = n / (1 - z (1 - n / f)) with the near and far planes n, f; pixels with nothing are 0.
/// Multisampling is off, so every pixel is sampled at its centre as the ray caster samples it
/// (with MuJoCo's default 4x MSAA the depth read back is one sample's, 0.125 / 0.375 px off the
/// centre, and the whole image moved by that much).
#include <memory>
#include <vector>

#include <opencv2/core.hpp>

#include "poseservo/core/camera.hpp"
#include "poseservo/core/se3.hpp"
#include "poseservo/geometry/mesh.hpp"
#include "poseservo/render/renderer.hpp"

namespace poseservo {

struct MujocoRendererConfig {
  double near = 0.05;  ///< m
  double far = 10.0;   ///< m
};

class MujocoRenderer {
 public:
  /// One renderer for `camera` and these meshes (copied into MuJoCo). Throws InvalidArgument for a
  /// camera MuJoCo cannot model (see above), Error when no EGL/OpenGL context can be made
  /// (the message says what failed) or in a build without MuJoCo.
  /// `plane`: an infinite textured plane as the project renderer's background (MuJoCo's plane
  /// geom, its texture repeated every tile_size); none when null.
  MujocoRenderer(const PinholeCamerad& camera, const std::vector<const TriangleMesh*>& meshes,
                 const MujocoRendererConfig& config = {}, const BackgroundPlane* plane = nullptr);
  ~MujocoRenderer();
  MujocoRenderer(const MujocoRenderer&) = delete;
  MujocoRenderer& operator=(const MujocoRenderer&) = delete;

  /// Renders mesh i at X_WO[i] seen from X_WC: `color` CV_8UC3 BGR, `depth` CV_32F metres.
  /// One thread at a time. Throws InvalidArgument when X_WO has another size than the meshes.
  void render(const SE3d& X_WC, const std::vector<SE3d>& X_WO, cv::Mat& color, cv::Mat& depth);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace poseservo
