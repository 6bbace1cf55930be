// Primary visibility: one Hit per pixel, by rasterisation where it applies, else Embree rays.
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

namespace poseservo::render_detail {

namespace {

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

// ---------------------------------------------------------------- visibility
// Both paths fill one Hit per pixel (t = depth along the optical axis). Rasterisation is exact
// (1/z is affine in the image of a planar triangle; evaluated in double) and ~10x faster than
// ray casting for primary visibility, so it is used whenever it applies: a pinhole camera without
// distortion and every object in front of the camera. Otherwise Embree traces the rays.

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

}  // namespace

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

}  // namespace poseservo::render_detail
