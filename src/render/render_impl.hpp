#pragma once
// Internals shared by the renderer's sources: the scene's data (render_scene.cpp), primary
// visibility by rasterisation or Embree rays (render_visibility.cpp) and shading (renderer.cpp).

#include <array>
#include <limits>
#include <optional>
#include <thread>
#include <vector>

#include <embree3/rtcore.h>
#include <Eigen/Core>

#include "poseservo/render/renderer.hpp"

namespace poseservo {

struct RenderScene::Impl {
  struct MeshEntry {
    std::shared_ptr<const TriangleMesh> mesh;  // null for a sphere
    double sphere_radius = 0.0;
    Material sphere_material;
    RTCScene scene = nullptr;
    Aabb bounds;
    bool closed =
        false;  // every edge shared by two faces of opposite orientation (vertices welded by position)
    std::vector<cv::Mat> mips;         // texture pyramid, level 0 = the texture
    std::vector<float> texel_density;  // per face: level-0 texels per square metre of surface
  };
  struct Instance {
    int mesh = -1;
    SE3d X_WO;
    bool visible = true;
    unsigned geom_id = RTC_INVALID_GEOMETRY_ID;
  };

  RTCDevice device = nullptr;
  RTCScene top = nullptr;
  std::vector<MeshEntry> meshes;
  std::vector<Instance> instances;
  std::vector<int> instance_of_geom;  // top-level geometry id -> instance id
  std::optional<BackgroundPlane> plane;
  Eigen::Vector3d plane_e1, plane_e2;  // in-plane axes of the plane's texture
  std::vector<cv::Mat> plane_mips;
  cv::Mat background;
  bool dirty = true;

  ~Impl() {
    for (auto& m : meshes)
      if (m.scene) rtcReleaseScene(m.scene);
    if (top) rtcReleaseScene(top);
    if (device) rtcReleaseDevice(device);
  }

  void setTransform(const Instance& inst) {
    RTCGeometry geom = rtcGetGeometry(top, inst.geom_id);
    // Column-major 3x4 [R | t].
    float xfm[12];
    const Eigen::Matrix3d& R = inst.X_WO.rotationMatrix();
    for (int c = 0; c < 3; ++c)
      for (int r = 0; r < 3; ++r) xfm[3 * c + r] = float(R(r, c));
    for (int r = 0; r < 3; ++r) xfm[9 + r] = float(inst.X_WO.translation()[r]);
    rtcSetGeometryTransform(geom, 0, RTC_FORMAT_FLOAT3X4_COLUMN_MAJOR, xfm);
    rtcCommitGeometry(geom);
  }

  const Instance& instance(int id) const {
    require(id >= 0 && id < int(instances.size()), "RenderScene: no instance ", id, " (scene has ",
            instances.size(), ")");
    return instances[std::size_t(id)];
  }
  Instance& instance(int id) { return const_cast<Instance&>(std::as_const(*this).instance(id)); }

  int addEntry(MeshEntry entry) {
    meshes.push_back(std::move(entry));
    return int(meshes.size() - 1);
  }
};

namespace render_detail {

using Vec3f = Eigen::Vector3f;
using Vec3d = Eigen::Vector3d;

[[noreturn]] void embreeFail(RTCDevice device, const char* what);

// What a pixel sees: the nearest surface along its ray.
struct Hit {
  float t = std::numeric_limits<float>::infinity();
  int instance = -1;  // -1: none, -2: background plane
  unsigned prim = 0;
  float u = 0.f, v = 0.f;
};

struct VisibilityJob {
  const RenderScene::Impl& s;
  const PinholeCamera<double>& camera;
  const SE3d& X_WC;
  int only = -1;  // one instance alone (renderInstance), or -1 for all visible ones
  bool with_plane = true;
  int threads = 1;
  bool cull = true;
  bool rasterize = true;
};

// Fills `hits` inside `region` = {y0, y1, x0, x1}: the whole image, or for one object alone its box.
void visibility(const VisibilityJob& job, std::vector<Hit>& hits, std::array<int, 4>& region);

// Ray directions of one image row in the camera frame (z = 1).
void rowDirections(const PinholeCamera<double>& camera, int y, std::vector<Vec3d>& out);

// Runs row(y) for every image row, rows dealt out in turn to `threads` threads.
template <class RowFunction>
void forRows(int height, int threads, RowFunction&& row) {
  if (threads <= 1) {
    for (int y = 0; y < height; ++y) row(y);
    return;
  }
  std::vector<std::thread> pool;
  for (int t = 0; t < threads; ++t)
    pool.emplace_back([&, t]() {
      for (int y = t; y < height; y += threads) row(y);
    });
  for (auto& th : pool) th.join();
}

}  // namespace render_detail
}  // namespace poseservo
