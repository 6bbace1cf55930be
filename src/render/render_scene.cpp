// RenderScene: meshes, instances and the background plane in an Embree scene of instanced meshes.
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
#include "render_impl.hpp"

namespace poseservo {

namespace render_detail {

[[noreturn]] void embreeFail(RTCDevice device, const char* what) {
  throw Error(detail::concat("Embree: ", what, " failed (error ", int(rtcGetDeviceError(device)), ")"));
}

}  // namespace render_detail

using render_detail::embreeFail;
using render_detail::Vec3f;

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

}  // namespace poseservo
