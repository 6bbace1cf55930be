#include "poseservo/render/renderer.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <map>
#include <thread>
#include <vector>

#include <embree3/rtcore.h>
#include <Eigen/Geometry>
#include <opencv2/imgproc.hpp>

#include "poseservo/core/config.hpp"
#include "poseservo/core/error.hpp"

namespace poseservo {

namespace {

using Vec3f = Eigen::Vector3f;
using Vec3d = Eigen::Vector3d;

[[noreturn]] void embreeFail(RTCDevice device, const char* what) {
  throw Error(detail::concat("Embree: ", what, " failed (error ", int(rtcGetDeviceError(device)), ")"));
}

}  // namespace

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

RenderScene::RenderScene(const std::string& embree_config) : impl_(std::make_unique<Impl>()) {
  impl_->device = rtcNewDevice(embree_config.c_str());
  if (!impl_->device) throw Error("Embree: rtcNewDevice('" + embree_config + "') failed");
  impl_->top = rtcNewScene(impl_->device);
  if (!impl_->top) embreeFail(impl_->device, "rtcNewScene");
}
RenderScene::~RenderScene() = default;
RenderScene::RenderScene(RenderScene&&) noexcept = default;
RenderScene& RenderScene::operator=(RenderScene&&) noexcept = default;

namespace {
// True when the surface is a closed, consistently oriented 2-manifold once vertices at the same
// position are merged (UV seams split vertices without opening the surface).
bool isClosedAndOriented(const TriangleMesh& mesh) {
  std::map<std::array<float, 3>, std::uint32_t> welded;
  std::vector<std::uint32_t> id(static_cast<std::size_t>(mesh.vertexCount()));
  for (Eigen::Index v = 0; v < mesh.vertexCount(); ++v) {
    const std::array<float, 3> key{mesh.vertices(0, v), mesh.vertices(1, v), mesh.vertices(2, v)};
    id[std::size_t(v)] = welded.emplace(key, std::uint32_t(welded.size())).first->second;
  }
  std::map<std::pair<std::uint32_t, std::uint32_t>, int> directed;
  for (Eigen::Index f = 0; f < mesh.faces.cols(); ++f)
    for (int k = 0; k < 3; ++k) {
      const std::uint32_t a = id[mesh.faces(k, f)], b = id[mesh.faces((k + 1) % 3, f)];
      if (a == b) return false;                  // degenerate triangle
      if (++directed[{a, b}] > 1) return false;  // same direction twice: inconsistent or non-manifold
    }
  for (const auto& [edge, count] : directed)
    if (directed.find({edge.second, edge.first}) == directed.end()) return false;  // a boundary edge
  return true;
}
}  // namespace

int RenderScene::addMesh(std::shared_ptr<const TriangleMesh> mesh) {
  require(mesh != nullptr, "RenderScene::addMesh: null mesh");
  validateMesh(*mesh, "RenderScene::addMesh(" + mesh->name + ")");
  Impl& s = *impl_;
  RTCGeometry geom = rtcNewGeometry(s.device, RTC_GEOMETRY_TYPE_TRIANGLE);
  auto* vertices =
      static_cast<float*>(rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                                  3 * sizeof(float), std::size_t(mesh->vertexCount())));
  auto* indices = static_cast<unsigned*>(rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_INDEX, 0,
                                                                 RTC_FORMAT_UINT3, 3 * sizeof(unsigned),
                                                                 std::size_t(mesh->triangleCount())));
  if (!vertices || !indices) embreeFail(s.device, "rtcSetNewGeometryBuffer");
  std::copy_n(mesh->vertices.data(), 3 * mesh->vertexCount(), vertices);
  std::copy_n(mesh->faces.data(), 3 * mesh->triangleCount(), indices);
  rtcCommitGeometry(geom);
  Impl::MeshEntry entry;
  entry.scene = rtcNewScene(s.device);
  rtcSetSceneBuildQuality(entry.scene, RTC_BUILD_QUALITY_HIGH);
  rtcAttachGeometry(entry.scene, geom);
  rtcReleaseGeometry(geom);
  rtcCommitScene(entry.scene);
  entry.bounds = meshBounds(*mesh);
  entry.closed = isClosedAndOriented(*mesh);
  if (mesh->hasTexture()) {
    entry.mips = texturePyramid(mesh->material.texture);
    entry.texel_density = texelDensity(*mesh);
  }
  entry.mesh = std::move(mesh);
  return s.addEntry(std::move(entry));
}

namespace {
int attachInstance(RenderScene::Impl& s, int mesh_id, const SE3d& X_WO) {
  X_WO.requireFinite("RenderScene: instance pose X_WO");
  RTCGeometry geom = rtcNewGeometry(s.device, RTC_GEOMETRY_TYPE_INSTANCE);
  rtcSetGeometryInstancedScene(geom, s.meshes[std::size_t(mesh_id)].scene);
  RenderScene::Impl::Instance inst;
  inst.mesh = mesh_id;
  inst.X_WO = X_WO;
  inst.geom_id = rtcAttachGeometry(s.top, geom);
  rtcReleaseGeometry(geom);
  s.setTransform(inst);
  if (s.instance_of_geom.size() <= inst.geom_id) s.instance_of_geom.resize(inst.geom_id + 1, -1);
  s.instance_of_geom[inst.geom_id] = int(s.instances.size());
  s.instances.push_back(inst);
  s.dirty = true;
  return int(s.instances.size() - 1);
}
}  // namespace

int RenderScene::addInstance(int mesh_id, const SE3d& X_WO) {
  require(mesh_id >= 0 && mesh_id < int(impl_->meshes.size()) && impl_->meshes[std::size_t(mesh_id)].mesh,
          "RenderScene::addInstance: no mesh ", mesh_id);
  return attachInstance(*impl_, mesh_id, X_WO);
}

int RenderScene::addSphere(double radius, const SE3d& X_WO, const Material& material) {
  require(std::isfinite(radius) && radius > 0.0, "RenderScene::addSphere: radius must be positive, got ",
          radius);
  Impl& s = *impl_;
  RTCGeometry geom = rtcNewGeometry(s.device, RTC_GEOMETRY_TYPE_SPHERE_POINT);
  auto* point = static_cast<float*>(
      rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT4, 4 * sizeof(float), 1));
  if (!point) embreeFail(s.device, "rtcSetNewGeometryBuffer");
  point[0] = point[1] = point[2] = 0.f;
  point[3] = float(radius);
  rtcCommitGeometry(geom);
  Impl::MeshEntry entry;
  entry.scene = rtcNewScene(s.device);
  rtcAttachGeometry(entry.scene, geom);
  rtcReleaseGeometry(geom);
  rtcCommitScene(entry.scene);
  entry.sphere_radius = radius;
  entry.sphere_material = material;
  entry.bounds.min = Vec3f::Constant(-float(radius));
  entry.bounds.max = Vec3f::Constant(float(radius));
  return attachInstance(s, s.addEntry(std::move(entry)), X_WO);
}

void RenderScene::setPose(int instance, const SE3d& X_WO) {
  X_WO.requireFinite("RenderScene::setPose: X_WO");
  auto& inst = impl_->instance(instance);
  inst.X_WO = X_WO;
  impl_->setTransform(inst);
  impl_->dirty = true;
}
const SE3d& RenderScene::pose(int instance) const { return impl_->instance(instance).X_WO; }

void RenderScene::setVisible(int instance, bool visible) {
  auto& inst = impl_->instance(instance);
  if (inst.visible == visible) return;
  inst.visible = visible;
  RTCGeometry geom = rtcGetGeometry(impl_->top, inst.geom_id);
  if (visible)
    rtcEnableGeometry(geom);
  else
    rtcDisableGeometry(geom);
  rtcCommitGeometry(geom);
  impl_->dirty = true;
}
bool RenderScene::visible(int instance) const { return impl_->instance(instance).visible; }
int RenderScene::instanceCount() const { return int(impl_->instances.size()); }
const TriangleMesh* RenderScene::instanceMesh(int instance) const {
  return impl_->meshes[std::size_t(impl_->instance(instance).mesh)].mesh.get();
}

void RenderScene::setBackgroundPlane(const BackgroundPlane& plane) {
  require(plane.normal_W.allFinite() && plane.normal_W.norm() > 1e-9 && std::isfinite(plane.offset) &&
              plane.tile_size > 0.0,
          "RenderScene::setBackgroundPlane: normal must be non-zero, offset finite and tile_size positive");
  BackgroundPlane p = plane;
  p.offset /= p.normal_W.norm();
  p.normal_W.normalize();
  impl_->plane = p;
  const Eigen::Vector3d& n = p.normal_W;
  impl_->plane_e1 =
      (std::abs(n.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY()).cross(n).normalized();
  impl_->plane_e2 = n.cross(impl_->plane_e1);
  impl_->plane_mips.clear();
  if (!p.material.texture.empty()) {
    require(p.material.texture.type() == CV_8UC3,
            "RenderScene::setBackgroundPlane: texture must be CV_8UC3 (BGR)");
    impl_->plane_mips = texturePyramid(p.material.texture);
  }
}
void RenderScene::clearBackgroundPlane() { impl_->plane.reset(); }
const std::optional<BackgroundPlane>& RenderScene::backgroundPlane() const { return impl_->plane; }
void RenderScene::setBackgroundImage(const cv::Mat& bgr) {
  require(bgr.empty() || bgr.type() == CV_8UC3,
          "RenderScene::setBackgroundImage: expected a CV_8UC3 BGR image");
  impl_->background = bgr.clone();
}
const cv::Mat& RenderScene::backgroundImage() const { return impl_->background; }

void RenderScene::commit() {
  rtcCommitScene(impl_->top);
  if (rtcGetDeviceError(impl_->device) != RTC_ERROR_NONE) embreeFail(impl_->device, "rtcCommitScene");
  impl_->dirty = false;
}
bool RenderScene::committed() const { return !impl_->dirty; }

void readConfig(ConfigMap& map, Light& l) {
  map.field("enabled", l.enabled)
      .field("point", l.point)
      .field("in_camera_frame", l.in_camera_frame)
      .field("vector", l.vector)
      .field("color", l.color, Range::closed(0, 1000000.0))
      .field("intensity", l.intensity, Range::closed(0, 1000000.0));
}

void readConfig(ConfigMap& map, RenderSettings& s) {
  map.field("ambient", s.ambient, Range::closed(0, 1000000.0))
      .field("key_light", s.key_light)
      .field("fill_light", s.fill_light)
      .field("shadows", s.shadows)
      .field("background_color", s.background_color, Range::closed(0, 1))
      .field("threads", s.threads, Range::closed(1, 1024))
      .field("cull_to_bounds", s.cull_to_bounds)
      .field("rasterize", s.rasterize);
}

Renderer::Renderer(RenderSettings settings) : settings_(std::move(settings)) {
  require(settings_.threads >= 1, "RenderSettings.threads must be >= 1, got ", settings_.threads);
}

namespace {

struct Ray {
  Vec3f origin, direction;  // direction has z = 1 in the camera frame, so t is the depth
};

// Per-row spans [x0, x1) of pixels that may see an object, from the projected bounding boxes.
struct PixelSpans {
  std::vector<std::vector<std::pair<int, int>>> rows;
};

// The 8 corners of an instance's bounding box in the camera frame.
std::array<Vec3d, 8> boxCornersInCamera(const RenderScene::Impl& s, std::size_t instance, const SE3d& X_CW) {
  const auto& inst = s.instances[instance];
  const Aabb& box = s.meshes[std::size_t(inst.mesh)].bounds;
  const SE3d X_CO = X_CW * inst.X_WO;
  std::array<Vec3d, 8> corners;
  for (int corner = 0; corner < 8; ++corner)
    corners[std::size_t(corner)] =
        X_CO * Vec3d((corner & 1 ? box.max : box.min).x(), (corner & 2 ? box.max : box.min).y(),
                     (corner & 4 ? box.max : box.min).z());
  return corners;
}

PixelSpans objectSpans(const RenderScene::Impl& s, const PinholeCamera<double>& camera, const SE3d& X_CW,
                       bool cull, const std::vector<int>& only) {
  const int w = camera.width(), h = camera.height();
  PixelSpans spans;
  spans.rows.resize(std::size_t(h));
  auto full = [&]() {
    for (auto& r : spans.rows) r = {{0, w}};
  };
  if (!cull || camera.hasDistortion()) {  // distortion bends box edges: trace everything
    full();
    return spans;
  }
  for (std::size_t i = 0; i < s.instances.size(); ++i) {
    const auto& inst = s.instances[i];
    if (!only.empty() && std::find(only.begin(), only.end(), int(i)) == only.end()) continue;
    if (only.empty() && !inst.visible) continue;
    const std::array<Vec3d, 8> corners = boxCornersInCamera(s, i, X_CW);
    double u0 = 1e300, v0 = 1e300, u1 = -1e300, v1 = -1e300;
    bool behind = false;
    for (const Vec3d& p_C : corners) {
      if (p_C.z() < 1e-6) {
        behind = true;
        break;
      }
      const double u = camera.fx() * p_C.x() / p_C.z() + camera.cx(),
                   v = camera.fy() * p_C.y() / p_C.z() + camera.cy();
      u0 = std::min(u0, u), u1 = std::max(u1, u), v0 = std::min(v0, v), v1 = std::max(v1, v);
    }
    if (behind) {
      // The box reaches behind the camera: its projection is unbounded, unless it is all behind.
      const bool all_behind =
          std::all_of(corners.begin(), corners.end(), [](const Vec3d& p_C) { return p_C.z() <= 0.0; });
      if (all_behind) continue;
      full();
      return spans;
    }
    const int x0 = std::max(0, int(std::floor(u0)) - 1), x1 = std::min(w, int(std::ceil(u1)) + 2);
    const int y0 = std::max(0, int(std::floor(v0)) - 1), y1 = std::min(h, int(std::ceil(v1)) + 2);
    if (x0 >= x1 || y0 >= y1) continue;
    for (int y = y0; y < y1; ++y) spans.rows[std::size_t(y)].push_back({x0, x1});
  }
  for (auto& row : spans.rows) {  // merge overlapping spans
    if (row.size() < 2) continue;
    std::sort(row.begin(), row.end());
    std::vector<std::pair<int, int>> merged{row.front()};
    for (std::size_t k = 1; k < row.size(); ++k) {
      if (row[k].first <= merged.back().second)
        merged.back().second = std::max(merged.back().second, row[k].second);
      else
        merged.push_back(row[k]);
    }
    row.swap(merged);
  }
  return spans;
}

// Ray directions of one image row in the camera frame (z = 1).
void rowDirections(const PinholeCamera<double>& camera, int y, std::vector<Vec3d>& out) {
  const int w = camera.width();
  out.resize(std::size_t(w));
  if (!camera.hasDistortion()) {
    const double yn = (y - camera.cy()) / camera.fy();
    for (int x = 0; x < w; ++x) out[std::size_t(x)] = Vec3d((x - camera.cx()) / camera.fx(), yn, 1.0);
  } else {
    for (int x = 0; x < w; ++x) {
      const Eigen::Vector2d n = camera.normalizedRay(Eigen::Vector2d(x, y));
      out[std::size_t(x)] = Vec3d(n.x(), n.y(), 1.0);
    }
  }
}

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

struct Hit {
  float t = std::numeric_limits<float>::infinity();
  int instance = -1;  // -1: none, -2: background plane
  unsigned prim = 0;
  float u = 0.f, v = 0.f;
};

// Traces the rays `pixels` of one row (directions dir_W[x], far limits tfar[x]) in packets of
// 16: coherent primary rays traverse the BVH together, several times faster than one by one.
void traceRow(RTCScene scene, const RenderScene::Impl& s, const Vec3f& origin,
              const std::vector<Vec3f>& dir_W, const std::vector<float>& tfar, const std::vector<int>& pixels,
              std::vector<Hit>& hits) {
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
  for (std::size_t first = 0; first < pixels.size(); first += 16) {
    const std::size_t count = std::min<std::size_t>(16, pixels.size() - first);
    alignas(64) int valid[16];
    alignas(64) RTCRayHit16 rh;
    for (std::size_t k = 0; k < 16; ++k) {
      const bool active = k < count;
      valid[k] = active ? -1 : 0;
      const std::size_t x = std::size_t(pixels[first + (active ? k : 0)]);
      rh.ray.org_x[k] = origin.x(), rh.ray.org_y[k] = origin.y(), rh.ray.org_z[k] = origin.z();
      rh.ray.dir_x[k] = dir_W[x].x(), rh.ray.dir_y[k] = dir_W[x].y(), rh.ray.dir_z[k] = dir_W[x].z();
      rh.ray.tnear[k] = 0.f;
      rh.ray.tfar[k] = tfar[x];
      rh.ray.mask[k] = 0xFFFFFFFFu;
      rh.ray.flags[k] = 0;
      rh.ray.time[k] = 0.f;
      rh.ray.id[k] = unsigned(k);
      rh.hit.geomID[k] = RTC_INVALID_GEOMETRY_ID;
      rh.hit.instID[0][k] = RTC_INVALID_GEOMETRY_ID;
    }
    rtcIntersect16(valid, scene, &context, &rh);
    for (std::size_t k = 0; k < count; ++k) {
      Hit& hit = hits[std::size_t(pixels[first + k])];
      hit = Hit{};
      if (rh.hit.geomID[k] == RTC_INVALID_GEOMETRY_ID) continue;
      hit.t = rh.ray.tfar[k];
      hit.instance =
          rh.hit.instID[0][k] == RTC_INVALID_GEOMETRY_ID ? 0 : s.instance_of_geom[rh.hit.instID[0][k]];
      hit.prim = rh.hit.primID[k];
      hit.u = rh.hit.u[k], hit.v = rh.hit.v[k];
    }
  }
}

bool occluded(RTCScene scene, const Vec3f& origin, const Vec3f& dir, float tfar) {
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  RTCRay ray;
  ray.org_x = origin.x(), ray.org_y = origin.y(), ray.org_z = origin.z();
  ray.dir_x = dir.x(), ray.dir_y = dir.y(), ray.dir_z = dir.z();
  ray.tnear = 0.f, ray.tfar = tfar, ray.mask = 0xFFFFFFFFu, ray.flags = 0, ray.time = 0.f;
  rtcOccluded1(scene, &context, &ray);
  return ray.tfar < 0.f;
}

Vec3f toVec3f(const std::array<double, 3>& a) { return Vec3f(float(a[0]), float(a[1]), float(a[2])); }

// Surface attributes at a hit, world frame.
struct Surface {
  Vec3f normal_W;  // shading normal facing the viewer
  Vec3f albedo;
  float specular = 0.f, shininess = 1.f;
};

// Texture lookup at the pyramid level whose texel size matches the pixel's footprint on the
// surface (`pixel_area`, m^2, and `density`, level-0 texels per m^2).
Eigen::Vector3f sampleFiltered(const std::vector<cv::Mat>& mips, float u, float v, float density,
                               float pixel_area) {
  return sampleTexture(mips[std::size_t(mipLevel(density, pixel_area, int(mips.size())))], u, v);
}

// `footprint`: area of the pixel's cone at unit depth, head-on (1 / (fx fy)).
// `albedo`: false when only the normal is wanted (no texture lookup).
Surface surfaceAt(const RenderScene::Impl& s, const Hit& hit, const Vec3f& p_W, const Vec3f& dir_W,
                  float footprint, bool albedo = true) {
  Surface out;
  // Pixel area on a surface of normal n: footprint t^2 |dir|^2 ... / cos; |dir| ~ 1 near the centre.
  auto pixelArea = [&](const Vec3f& n) {
    const float cos_view = std::max(0.05f, std::abs(n.dot(dir_W)) / dir_W.norm());
    return footprint * hit.t * hit.t / cos_view;
  };
  if (hit.instance == -2) {
    const BackgroundPlane& plane = *s.plane;
    out.normal_W = plane.normal_W.cast<float>();
    out.albedo = plane.material.diffuse;
    if (albedo && !s.plane_mips.empty()) {
      const Vec3d p = p_W.cast<double>();
      const float density = float(plane.material.texture.cols * plane.material.texture.rows) /
                            float(plane.tile_size * plane.tile_size);
      out.albedo =
          sampleFiltered(s.plane_mips, float(p.dot(s.plane_e1) / plane.tile_size),
                         float(p.dot(s.plane_e2) / plane.tile_size), density, pixelArea(out.normal_W));
    }
    out.specular = plane.material.specular;
    out.shininess = plane.material.shininess;
  } else {
    const auto& inst = s.instances[std::size_t(hit.instance)];
    const auto& entry = s.meshes[std::size_t(inst.mesh)];
    const Eigen::Matrix3f R_WO = inst.X_WO.rotationMatrix().cast<float>();
    if (!entry.mesh) {  // analytic sphere
      out.normal_W = (p_W - inst.X_WO.translation().cast<float>()).normalized();
      out.albedo = entry.sphere_material.diffuse;
      out.specular = entry.sphere_material.specular;
      out.shininess = entry.sphere_material.shininess;
    } else {
      const TriangleMesh& mesh = *entry.mesh;
      const auto i0 = mesh.faces(0, hit.prim), i1 = mesh.faces(1, hit.prim), i2 = mesh.faces(2, hit.prim);
      const float w0 = 1.f - hit.u - hit.v;
      out.normal_W =
          (R_WO * (w0 * mesh.normals.col(i0) + hit.u * mesh.normals.col(i1) + hit.v * mesh.normals.col(i2)))
              .normalized();
      if (!albedo) {
        // normals only
      } else if (!entry.mips.empty()) {
        const Eigen::Vector2f uv =
            w0 * mesh.uvs.col(i0) + hit.u * mesh.uvs.col(i1) + hit.v * mesh.uvs.col(i2);
        out.albedo = sampleFiltered(entry.mips, uv.x(), uv.y(), entry.texel_density[hit.prim],
                                    pixelArea(out.normal_W));
      } else if (mesh.hasVertexColors()) {
        out.albedo = w0 * mesh.colors.col(i0) + hit.u * mesh.colors.col(i1) + hit.v * mesh.colors.col(i2);
      } else {
        out.albedo = mesh.material.diffuse;
      }
      out.specular = mesh.material.specular;
      out.shininess = mesh.material.shininess;
    }
  }
  if (out.normal_W.dot(dir_W) > 0.f) out.normal_W = -out.normal_W;  // seen from behind
  return out;
}

// Embree intersects in float; the depth is recomputed in double on the surface that was hit
// (the triangle's plane, the sphere, the background plane), so it is exact to ~1e-9 m.
double refinedDepth(const RenderScene::Impl& s, const Hit& hit, const Vec3d& origin_W, const Vec3d& dir_W) {
  if (hit.instance == -2) {
    const Vec3d& n = s.plane->normal_W;
    return (s.plane->offset - n.dot(origin_W)) / n.dot(dir_W);
  }
  const auto& inst = s.instances[std::size_t(hit.instance)];
  const auto& entry = s.meshes[std::size_t(inst.mesh)];
  if (!entry.mesh) {
    const Vec3d oc = origin_W - inst.X_WO.translation();
    const double a = dir_W.squaredNorm(), b = oc.dot(dir_W),
                 c = oc.squaredNorm() - entry.sphere_radius * entry.sphere_radius;
    const double disc = std::max(0.0, b * b - a * c);
    // Stable roots: q = -(b + sign(b) sqrt(disc)); t1 = q / a, t2 = c / q.
    const double q = -(b + std::copysign(std::sqrt(disc), b));
    const double t1 = q / a, t2 = q != 0.0 ? c / q : t1;
    const double near = std::min(t1, t2), far = std::max(t1, t2);
    return near > 0.0 ? near : far;
  }
  const TriangleMesh& mesh = *entry.mesh;
  const Vec3d p0 = inst.X_WO * Vec3d(mesh.vertices.col(mesh.faces(0, hit.prim)).cast<double>());
  const Vec3d p1 = inst.X_WO * Vec3d(mesh.vertices.col(mesh.faces(1, hit.prim)).cast<double>());
  const Vec3d p2 = inst.X_WO * Vec3d(mesh.vertices.col(mesh.faces(2, hit.prim)).cast<double>());
  const Vec3d n = (p1 - p0).cross(p2 - p0);
  const double denom = n.dot(dir_W);
  if (std::abs(denom) < 1e-300) return double(hit.t);
  return n.dot(p0 - origin_W) / denom;
}

}  // namespace

namespace {

// ---------------------------------------------------------------- visibility
// Both paths fill one Hit per pixel (t = depth along the optical axis). Rasterisation is exact
// (1/z is affine in the image of a planar triangle; evaluated in double) and ~10x faster than
// ray casting for primary visibility, so it is used whenever it applies: a pinhole camera without
// distortion and every object in front of the camera. Otherwise Embree traces the rays.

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

std::vector<int> instancesOf(const VisibilityJob& job) {
  std::vector<int> ids;
  for (int i = 0; i < int(job.s.instances.size()); ++i)
    if (job.only >= 0 ? i == job.only : job.s.instances[std::size_t(i)].visible) ids.push_back(i);
  return ids;
}

bool inFront(const RenderScene::Impl& s, int instance, const SE3d& X_CW, double near) {
  const std::array<Vec3d, 8> corners = boxCornersInCamera(s, std::size_t(instance), X_CW);
  return std::all_of(corners.begin(), corners.end(), [near](const Vec3d& p_C) { return p_C.z() >= near; });
}

// Rasterises one mesh instance into the rows [y0, y1) of the hit buffer (z-test against it).
// Back faces of a closed, consistently oriented mesh are never the nearest surface seen from
// outside it, so they are skipped for such meshes.
void rasterizeMesh(const TriangleMesh& mesh, bool cull_back_faces, const std::vector<Vec3d>& screen,
                   int instance, int width, int y0, int y1, std::vector<Hit>& hits) {
  for (Eigen::Index f = 0; f < mesh.faces.cols(); ++f) {
    const Vec3d& a = screen[mesh.faces(0, f)];  // (u, v, 1 / z)
    const Vec3d& b = screen[mesh.faces(1, f)];
    const Vec3d& c = screen[mesh.faces(2, f)];
    const double area = (b.x() - a.x()) * (c.y() - a.y()) - (b.y() - a.y()) * (c.x() - a.x());
    if (std::abs(area) < 1e-14) continue;
    const int xmin = std::max(0, int(std::ceil(std::min({a.x(), b.x(), c.x()}))));
    const int xmax = std::min(width - 1, int(std::floor(std::max({a.x(), b.x(), c.x()}))));
    const int ymin = std::max(y0, int(std::ceil(std::min({a.y(), b.y(), c.y()}))));
    const int ymax = std::min(y1 - 1, int(std::floor(std::max({a.y(), b.y(), c.y()}))));
    if (xmin > xmax || ymin > ymax) continue;
    if (cull_back_faces && area > 0.0) continue;  // counter-clockwise in the image = facing away (y down)
    const double inv_area = 1.0 / area;
    // Barycentric weights are affine in (x, y): w = w0(y) + dw_dx x. Each row only visits the x where
    // all three are >= 0 (the exact span, found from the three lines), stepping the weights.
    const double dwa_dx = -(c.y() - b.y()) * inv_area, dwb_dx = -(a.y() - c.y()) * inv_area;
    const double dwc_dx = -(dwa_dx + dwb_dx);
    for (int y = ymin; y <= ymax; ++y) {
      const double wa0 = ((c.x() - b.x()) * (y - b.y()) + (c.y() - b.y()) * b.x()) * inv_area;  // at x = 0
      const double wb0 = ((a.x() - c.x()) * (y - c.y()) + (a.y() - c.y()) * c.x()) * inv_area;
      const double wc0 = 1.0 - wa0 - wb0;
      double lo = xmin, hi = xmax;
      bool empty = false;
      for (const auto& [w0, dw] : {std::pair{wa0, dwa_dx}, std::pair{wb0, dwb_dx}, std::pair{wc0, dwc_dx}}) {
        if (dw > 0.0)
          lo = std::max(lo, -w0 / dw);
        else if (dw < 0.0)
          hi = std::min(hi, -w0 / dw);
        else if (w0 < 0.0)
          empty = true;
      }
      if (empty || lo > hi) continue;
      const int x0 = std::max(xmin, int(std::ceil(lo)) - 1), x1 = std::min(xmax, int(std::floor(hi)) + 1);
      Hit* row = hits.data() + std::size_t(y) * std::size_t(width);
      double wa = wa0 + dwa_dx * x0, wb = wb0 + dwb_dx * x0;
      for (int x = x0; x <= x1; ++x, wa += dwa_dx, wb += dwb_dx) {
        const double wc = 1.0 - wa - wb;
        // A pixel centre on a shared edge has w = 0 for both triangles; rounding could reject it
        // from both (a crack), so edges are inclusive by a margin. Covering it twice is harmless.
        constexpr double kEdge = -1e-9;
        if (wa < kEdge || wb < kEdge || wc < kEdge) continue;
        const double inv_z = wa * a.z() + wb * b.z() + wc * c.z();
        Hit& hit = row[x];
        if (!(inv_z * double(hit.t) > 1.0)) continue;  // z = 1 / inv_z is not nearer (no division)
        const double z = 1.0 / inv_z;
        hit.t = float(z);
        hit.instance = instance;
        hit.prim = unsigned(f);
        hit.u = float(wb * b.z() * z);  // perspective-correct weights of vertices 1 and 2, as Embree's u, v
        hit.v = float(wc * c.z() * z);
      }
    }
  }
}

// Analytic sphere over its projected box, rows [y0, y1).
void rasterizeSphere(const Vec3d& c_C, double radius, int instance, const PinholeCamera<double>& camera,
                     const std::vector<std::pair<int, int>>& rect, int y0, int y1, std::vector<Hit>& hits) {
  const int width = camera.width();
  for (int y = std::max(y0, rect[0].first); y < std::min(y1, rect[0].second); ++y)
    for (int x = rect[1].first; x < rect[1].second; ++x) {
      const Vec3d d((x - camera.cx()) / camera.fx(), (y - camera.cy()) / camera.fy(), 1.0);
      const double a = d.squaredNorm(), b = -d.dot(c_C), cc = c_C.squaredNorm() - radius * radius;
      const double disc = b * b - a * cc;
      if (disc < 0.0) continue;
      const double q = -(b + std::copysign(std::sqrt(disc), b));
      const double t1 = q / a, t2 = q != 0.0 ? cc / q : t1;
      const double near = std::min(t1, t2), far = std::max(t1, t2);
      const double t = near > 0.0 ? near : far;
      Hit& hit = hits[std::size_t(y) * std::size_t(width) + std::size_t(x)];
      if (!(t > 0.0) || !(t < double(hit.t))) continue;
      hit.t = float(t);
      hit.instance = instance;
      hit.prim = 0;
      hit.u = hit.v = 0.f;
    }
}

// Pixel rectangle [y0, y1) x [x0, x1) covered by an instance's projected bounding box.
std::vector<std::pair<int, int>> projectedRect(const RenderScene::Impl& s, int instance,
                                               const PinholeCamera<double>& camera, const SE3d& X_CW) {
  double u0 = 1e300, v0 = 1e300, u1 = -1e300, v1 = -1e300;
  for (const Vec3d& p_C : boxCornersInCamera(s, std::size_t(instance), X_CW)) {
    const double u = camera.fx() * p_C.x() / p_C.z() + camera.cx(),
                 v = camera.fy() * p_C.y() / p_C.z() + camera.cy();
    u0 = std::min(u0, u), u1 = std::max(u1, u), v0 = std::min(v0, v), v1 = std::max(v1, v);
  }
  const auto clampTo = [](double value, int hi) { return int(std::clamp(value, 0.0, double(hi))); };
  return {{clampTo(std::floor(v0) - 1, camera.height()), clampTo(std::ceil(v1) + 2, camera.height())},
          {clampTo(std::floor(u0) - 1, camera.width()), clampTo(std::ceil(u1) + 2, camera.width())}};
}

// Fills `hits` inside `region` = {y0, y1, x0, x1}: the whole image, or for one object alone its box.
void visibility(const VisibilityJob& job, std::vector<Hit>& hits, std::array<int, 4>& region) {
  const RenderScene::Impl& s = job.s;
  const PinholeCamera<double>& camera = job.camera;
  const int w = camera.width(), h = camera.height();
  const SE3d X_CW = job.X_WC.inverse();
  const std::vector<int> ids = instancesOf(job);

  // The background plane, analytic, in the camera frame: n_C . p_C = offset_C.
  const bool plane = job.with_plane && s.plane.has_value();
  const Vec3d n_C = plane ? Vec3d(X_CW.rotationMatrix() * s.plane->normal_W) : Vec3d::Zero();
  const double offset_C = plane ? s.plane->offset - s.plane->normal_W.dot(job.X_WC.translation()) : 0.0;

  bool raster = job.rasterize && !camera.hasDistortion();
  for (int id : ids) raster = raster && inFront(s, id, X_CW, 1e-4);

  // Vertices of each rasterised mesh instance in image coordinates (u, v, 1 / z).
  std::vector<std::vector<Vec3d>> screens(ids.size());
  std::vector<std::vector<std::pair<int, int>>> rects(ids.size());
  if (raster)
    for (std::size_t k = 0; k < ids.size(); ++k) rects[k] = projectedRect(s, ids[k], camera, X_CW);
  // One object alone (silhouettes on enlarged canvases): only its box needs clearing; the caller
  // reads nothing else (`region`).
  region = {0, h, 0, w};
  if (raster && job.only >= 0 && !plane)
    region = {rects[0][0].first, rects[0][0].second, rects[0][1].first, rects[0][1].second};
  hits.resize(std::size_t(w) * std::size_t(h));
  for (int y = region[0]; y < region[1]; ++y)
    std::fill_n(hits.begin() + std::ptrdiff_t(y) * w + region[2], region[3] - region[2], Hit{});
  if (raster) {
    for (std::size_t k = 0; k < ids.size(); ++k) {
      const auto& inst = s.instances[std::size_t(ids[k])];
      const auto& entry = s.meshes[std::size_t(inst.mesh)];
      if (!entry.mesh) continue;
      const SE3d X_CO = X_CW * inst.X_WO;
      const Eigen::Matrix3d R = X_CO.rotationMatrix();
      const Vec3d t = X_CO.translation();
      auto& screen = screens[k];
      screen.resize(std::size_t(entry.mesh->vertexCount()));
      for (Eigen::Index v = 0; v < entry.mesh->vertexCount(); ++v) {
        const Vec3d p = R * entry.mesh->vertices.col(v).cast<double>() + t;
        const double inv_z = 1.0 / p.z();
        screen[std::size_t(v)] = Vec3d(camera.fx() * p.x() * inv_z + camera.cx(),
                                       camera.fy() * p.y() * inv_z + camera.cy(), inv_z);
      }
    }
  }
  const PixelSpans spans = raster
                               ? PixelSpans{}
                               : objectSpans(s, camera, X_CW, job.cull,
                                             job.only >= 0 ? std::vector<int>{job.only} : std::vector<int>{});
  const Vec3f origin_f = job.X_WC.translation().cast<float>();
  const Eigen::Matrix3f R_WC_f = job.X_WC.rotationMatrix().cast<float>();

  const int threads = std::max(1, std::min(job.threads, h));
  auto band = [&](int t) {
    const int y0 = h * t / threads, y1 = h * (t + 1) / threads;
    std::vector<Vec3d> dirs;
    if (plane || !raster)
      for (int y = y0; y < y1; ++y) {
        rowDirections(camera, y, dirs);
        Hit* row = hits.data() + std::size_t(y) * std::size_t(w);
        if (plane)
          for (int x = 0; x < w; ++x) {
            const double t_plane = offset_C / n_C.dot(dirs[std::size_t(x)]);
            if (t_plane > 0.0 && std::isfinite(t_plane)) row[x].t = float(t_plane), row[x].instance = -2;
          }
        if (raster) continue;
        // Embree: rays in W (all instances) or in the instance's frame O (one instance alone).
        std::vector<Vec3f> dirs_f(static_cast<std::size_t>(w));
        std::vector<float> tfar(static_cast<std::size_t>(w));
        std::vector<int> to_trace;
        Vec3f origin = origin_f;
        Eigen::Matrix3f R = R_WC_f;
        RTCScene scene = s.top;
        if (job.only >= 0) {
          const auto& inst = s.instances[std::size_t(job.only)];
          const SE3d X_OC = inst.X_WO.inverse() * job.X_WC;
          origin = X_OC.translation().cast<float>();
          R = X_OC.rotationMatrix().cast<float>();
          scene = s.meshes[std::size_t(inst.mesh)].scene;
        }
        for (const auto& [x0, x1] : spans.rows[std::size_t(y)])
          for (int x = x0; x < x1; ++x) {
            dirs_f[std::size_t(x)] = R * dirs[std::size_t(x)].cast<float>();
            tfar[std::size_t(x)] = row[x].t;
            to_trace.push_back(x);
          }
        std::vector<Hit> traced(static_cast<std::size_t>(w));
        traceRow(scene, s, origin, dirs_f, tfar, to_trace, traced);
        for (int x : to_trace) {
          Hit hit = traced[std::size_t(x)];
          if (hit.instance < 0) continue;
          if (job.only >= 0) hit.instance = job.only;
          hit.t = float(
              refinedDepth(s, hit, job.X_WC.translation(), job.X_WC.rotationMatrix() * dirs[std::size_t(x)]));
          row[x] = hit;
        }
      }
    if (!raster) return;
    for (std::size_t k = 0; k < ids.size(); ++k) {
      const auto& inst = s.instances[std::size_t(ids[k])];
      const auto& entry = s.meshes[std::size_t(inst.mesh)];
      if (entry.mesh)
        rasterizeMesh(*entry.mesh, entry.closed, screens[k], ids[k], w, std::max(y0, rects[k][0].first),
                      std::min(y1, rects[k][0].second), hits);
      else
        rasterizeSphere(X_CW * inst.X_WO.translation(), entry.sphere_radius, ids[k], camera, rects[k], y0, y1,
                        hits);
    }
  };
  if (threads == 1) {
    band(0);
  } else {
    std::vector<std::thread> pool;
    for (int t = 0; t < threads; ++t) pool.emplace_back(band, t);
    for (auto& th : pool) th.join();
  }
}

}  // namespace

void Renderer::render(const RenderScene& scene, const PinholeCamera<double>& camera, const SE3d& X_WC,
                      const RenderRequest& request, RenderImages& images) const {
  const RenderScene::Impl& s = scene.impl();
  require(!s.dirty, "Renderer::render: the scene changed since its last commit(); call commit() first");
  X_WC.requireFinite("Renderer::render: camera pose X_WC");
  const int w = camera.width(), h = camera.height();
  thread_local std::vector<Hit> scratch;
  std::vector<Hit>& hits = scratch;  // a named reference: worker threads must see this thread's buffer
  std::array<int, 4> region{};
  visibility(VisibilityJob{s, camera, X_WC, -1, true, settings_.threads, settings_.cull_to_bounds,
                           settings_.rasterize},
             hits, region);

  if (request.depth) images.depth.create(h, w, CV_32F);
  if (request.normals) images.normals.create(h, w, CV_32FC3);
  if (request.instances) images.instances.create(h, w, CV_16U);
  cv::Mat background;
  if (request.color) {
    images.color.create(h, w, CV_8UC3);
    if (!s.background.empty()) cv::resize(s.background, background, cv::Size(w, h), 0, 0, cv::INTER_AREA);
  }
  const cv::Vec3b bg_bgr(cv::saturate_cast<uchar>(255.0 * settings_.background_color[2]),
                         cv::saturate_cast<uchar>(255.0 * settings_.background_color[1]),
                         cv::saturate_cast<uchar>(255.0 * settings_.background_color[0]));
  const Eigen::Matrix3f R_WC = X_WC.rotationMatrix().cast<float>();
  const Eigen::Matrix3f R_CW = R_WC.transpose();
  const Vec3f origin = X_WC.translation().cast<float>();

  // Lights in the world frame for this camera pose.
  struct WorldLight {
    bool point;
    Vec3f vector, radiance;
  };
  std::vector<WorldLight> lights;
  for (const Light* l : {&settings_.key_light, &settings_.fill_light}) {
    if (!l->enabled || l->intensity <= 0.0) continue;
    Vec3f v = toVec3f(l->vector);
    if (l->in_camera_frame) v = l->point ? Vec3f(R_WC * v + origin) : Vec3f(R_WC * v);
    if (!l->point) v.normalize();
    lights.push_back({l->point, v, float(l->intensity) * toVec3f(l->color)});
  }
  const Vec3f ambient = toVec3f(settings_.ambient);
  const float footprint = float(1.0 / (camera.fx() * camera.fy()));

  forRows(h, settings_.threads, [&](int y) {
    std::vector<Vec3d> dirs;
    if (request.normals || request.color) rowDirections(camera, y, dirs);
    const Hit* row = hits.data() + std::size_t(y) * std::size_t(w);
    float* depth_row = request.depth ? images.depth.ptr<float>(y) : nullptr;
    cv::Vec3f* normal_row = request.normals ? images.normals.ptr<cv::Vec3f>(y) : nullptr;
    std::uint16_t* inst_row = request.instances ? images.instances.ptr<std::uint16_t>(y) : nullptr;
    cv::Vec3b* color_row = request.color ? images.color.ptr<cv::Vec3b>(y) : nullptr;
    const cv::Vec3b* bg_row = background.empty() ? nullptr : background.ptr<cv::Vec3b>(y);
    for (int x = 0; x < w; ++x) {
      const Hit& hit = row[x];
      if (depth_row) depth_row[x] = hit.instance == -1 ? 0.f : hit.t;
      if (inst_row) inst_row[x] = hit.instance >= 0 ? std::uint16_t(hit.instance + 1) : std::uint16_t(0);
      if (hit.instance == -1) {
        if (normal_row) normal_row[x] = cv::Vec3f(0.f, 0.f, 0.f);
        if (color_row) color_row[x] = bg_row ? bg_row[x] : bg_bgr;
        continue;
      }
      if (!normal_row && !color_row) continue;
      const Vec3f dir_W = R_WC * dirs[std::size_t(x)].cast<float>();
      const Vec3f p_W = origin + hit.t * dir_W;
      const Surface surface = surfaceAt(s, hit, p_W, dir_W, footprint, color_row != nullptr);
      if (normal_row) {
        const Vec3f n_C = R_CW * surface.normal_W;
        normal_row[x] = cv::Vec3f(n_C.x(), n_C.y(), n_C.z());
      }
      if (!color_row) continue;
      const Vec3f view = -dir_W.normalized();
      Vec3f diffuse = ambient, specular = Vec3f::Zero();
      const Vec3f p_lifted = p_W + 1e-4f * std::max(1.f, hit.t) * surface.normal_W;
      for (const auto& light : lights) {
        Vec3f to_light;
        float distance = std::numeric_limits<float>::infinity();
        if (light.point) {
          to_light = light.vector - p_W;
          distance = to_light.norm();
          to_light /= distance;
        } else {
          to_light = -light.vector;
        }
        const float lambert = surface.normal_W.dot(to_light);
        if (lambert <= 0.f) continue;
        if (settings_.shadows && occluded(s.top, p_lifted, to_light, distance)) continue;
        diffuse += lambert * light.radiance;
        if (surface.specular > 0.f) {
          // Schlick's rational stand-in for nh^shininess: same peak and width, no pow().
          const float nh = std::max(0.f, surface.normal_W.dot((to_light + view).normalized()));
          const float lobe = nh / (surface.shininess - surface.shininess * nh + nh);
          specular += surface.specular * lobe * light.radiance;
        }
      }
      const Vec3f rgb = surface.albedo.cwiseProduct(diffuse) + specular;
      color_row[x] =
          cv::Vec3b(cv::saturate_cast<uchar>(255.f * rgb.z()), cv::saturate_cast<uchar>(255.f * rgb.y()),
                    cv::saturate_cast<uchar>(255.f * rgb.x()));
    }
  });
}

void Renderer::renderInstance(const RenderScene& scene, int instance, const PinholeCamera<double>& camera,
                              const SE3d& X_WC, cv::Mat& depth, cv::Mat* mask) const {
  const RenderScene::Impl& s = scene.impl();
  s.instance(instance);  // checks the id
  require(!s.dirty,
          "Renderer::renderInstance: the scene changed since its last commit(); call commit() first");
  X_WC.requireFinite("Renderer::renderInstance: camera pose X_WC");
  const int w = camera.width(), h = camera.height();
  thread_local std::vector<Hit> hits;
  std::array<int, 4> region{};
  visibility(VisibilityJob{s, camera, X_WC, instance, false, settings_.threads, settings_.cull_to_bounds,
                           settings_.rasterize},
             hits, region);
  depth.create(h, w, CV_32F);
  depth.setTo(0);
  if (mask) mask->create(h, w, CV_8U), mask->setTo(0);
  for (int y = region[0]; y < region[1]; ++y) {
    const Hit* row = hits.data() + std::size_t(y) * std::size_t(w);
    float* depth_row = depth.ptr<float>(y);
    uchar* mask_row = mask ? mask->ptr<uchar>(y) : nullptr;
    for (int x = region[2]; x < region[3]; ++x) {
      const bool hit = row[x].instance >= 0;
      depth_row[x] = hit ? row[x].t : 0.f;
      if (mask_row) mask_row[x] = hit ? 255 : 0;
    }
  }
}

}  // namespace poseservo
