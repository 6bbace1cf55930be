#pragma once
// A rendered test scene for perception: a textured box standing on a wood table, seen from an
// orbiting camera; the sparse view model tests use for it; pose error helpers.
#include <cmath>
#include <memory>
#include <vector>

#include "poseservo/geometry/primitives.hpp"
#include "poseservo/perception/rgbd_frame.hpp"
#include "poseservo/perception/view_model.hpp"
#include "poseservo/render/renderer.hpp"

namespace poseservo::test {

// A textured box standing on a textured table, seen from 0.6 m; frames rendered on demand.
struct BoxScene {
  PinholeCamerad camera{CameraIntrinsics{}};
  std::shared_ptr<const TriangleMesh> mesh = std::make_shared<const TriangleMesh>(loadObject("textured_box"));
  RenderScene scene;
  int box = -1;
  Renderer renderer;

  BoxScene() {
    box = scene.addInstance(scene.addMesh(mesh), SE3d::fromTranslation({0, 0, 0.11}));
    BackgroundPlane table;
    table.tile_size = 0.3;
    TextureConfig wood;
    wood.pattern = "wood", wood.size = 256, wood.seed = 5;
    table.material.texture = makeTexture(wood);
    scene.setBackgroundPlane(table);
    scene.commit();
  }
  // Camera 0.6 m from the box centre, looking at it from azimuth / elevation (radians).
  static SE3d cameraPose(double azimuth, double elevation) {
    const Eigen::Vector3d target(0, 0, 0.11);
    const Eigen::Vector3d eye =
        target + 0.6 * Eigen::Vector3d(std::cos(elevation) * std::cos(azimuth),
                                       std::cos(elevation) * std::sin(azimuth), std::sin(elevation));
    const Eigen::Vector3d z = (target - eye).normalized();
    const Eigen::Vector3d x = z.cross(Eigen::Vector3d::UnitZ()).normalized();
    Eigen::Matrix3d R;
    R << x, z.cross(x), z;
    return SE3d(SO3d::fromMatrix(R, 1e-9), eye);
  }
  RgbdFrame render(const SE3d& X_WC, SE3d* X_CO) {
    RenderImages images;
    renderer.render(scene, camera, X_WC, {true, false, false, true}, images);
    if (X_CO) *X_CO = X_WC.inverse() * scene.pose(box);
    return {0.0, images.color, images.depth};
  }
};

// An orbit of the box scene at 30 Hz: frame k seen from azimuth k * degrees_per_frame, elevation
// 0.5 rad, time k / 30 s, with the box's true pose in the camera.
struct RenderedOrbit {
  std::vector<RgbdFrame> frames;
  std::vector<SE3d> truth;
};
inline RenderedOrbit renderOrbit(double degrees_per_frame, int frames) {
  BoxScene s;
  RenderedOrbit o;
  for (int k = 0; k < frames; ++k) {
    SE3d X_CO;
    RgbdFrame f = s.render(BoxScene::cameraPose(degrees_per_frame * k * M_PI / 180.0, 0.5), &X_CO);
    f.time = k / 30.0;
    o.frames.push_back(std::move(f));
    o.truth.push_back(X_CO);
  }
  return o;
}

inline std::shared_ptr<const ViewModel> boxModel(const TriangleMesh& mesh) {
  ViewModelConfig c;
  c.sphere_subdivisions = 2;  // 162 views: fine for tests, quick to build
  c.image_size = 240;
  return std::make_shared<const ViewModel>(ViewModel::build(mesh, c));
}

inline double rotationErrorDeg(const SE3d& a, const SE3d& b) {
  return (a.rotation().inverse() * b.rotation()).log().norm() * 180.0 / M_PI;
}
inline double translationError(const SE3d& a, const SE3d& b) {
  return (a.translation() - b.translation()).norm();
}

// The textured box with a slab on its top face: the slab keeps the half-turn about the vertical
// axis a symmetry, and turns the two about the horizontal axes into near flips.
inline TriangleMesh boxWithSlab() {
  TriangleMesh mesh = loadObject("textured_box");  // 16 x 6 x 22 cm, z up
  const TriangleMesh slab = makeBox({0.08f, 0.04f, 0.015f});
  const Eigen::Index n = mesh.vertexCount(), m = slab.vertexCount();
  mesh.vertices.conservativeResize(3, n + m);
  mesh.vertices.rightCols(m) = slab.vertices.colwise() + Eigen::Vector3f(0, 0, 0.11f + 0.0075f);
  mesh.normals.conservativeResize(3, n + m);
  mesh.normals.rightCols(m) = slab.normals;
  mesh.uvs.conservativeResize(2, n + m);
  mesh.uvs.rightCols(m) = slab.uvs;
  const Eigen::Index f = mesh.triangleCount();
  mesh.faces.conservativeResize(3, f + slab.triangleCount());
  mesh.faces.rightCols(slab.triangleCount()) = slab.faces.array() + std::uint32_t(n);
  mesh.name = "box_with_slab";
  return mesh;
}

}  // namespace poseservo::test
