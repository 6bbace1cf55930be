// Renderer: shading of the visible surfaces (textures, lights, shadows) into the requested images.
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

using namespace render_detail;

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
