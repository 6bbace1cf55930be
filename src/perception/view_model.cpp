#include "poseservo/perception/view_model.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <numbers>

#include <Eigen/Geometry>
#include <opencv2/imgproc.hpp>

#include "poseservo/core/binary_cache.hpp"
#include "poseservo/core/config.hpp"
#include "poseservo/core/error.hpp"
#include "poseservo/core/log.hpp"
#include "poseservo/render/renderer.hpp"

namespace poseservo {

namespace {
constexpr char kMagic[4] = {'P', 'S', 'V', 'M'};
constexpr std::uint32_t kVersion = 2;  // 2: contour points on the silhouette edge, not the pixel centre
using binary_cache::Fnv1a;
}  // namespace

std::vector<Eigen::Vector3d> geodesicSphere(int subdivisions) {
  require(subdivisions >= 0 && subdivisions <= 6, "geodesicSphere: subdivisions must be in [0, 6], got ",
          subdivisions);
  const double t = (1.0 + std::sqrt(5.0)) / 2.0;
  std::vector<Eigen::Vector3d> v{{-1, t, 0},  {1, t, 0},  {-1, -t, 0}, {1, -t, 0}, {0, -1, t},  {0, 1, t},
                                 {0, -1, -t}, {0, 1, -t}, {t, 0, -1},  {t, 0, 1},  {-t, 0, -1}, {-t, 0, 1}};
  for (auto& p : v) p.normalize();
  std::vector<std::array<int, 3>> faces{{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11},
                                        {1, 5, 9},  {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
                                        {3, 9, 4},  {3, 4, 2},  {3, 2, 6},   {3, 6, 8},  {3, 8, 9},
                                        {4, 9, 5},  {2, 4, 11}, {6, 2, 10},  {8, 6, 7},  {9, 8, 1}};
  for (int s = 0; s < subdivisions; ++s) {
    std::map<std::pair<int, int>, int> midpoint;
    auto mid = [&](int a, int b) {
      const auto key = std::minmax(a, b);
      const auto it = midpoint.find(key);
      if (it != midpoint.end()) return it->second;
      v.push_back((v[std::size_t(a)] + v[std::size_t(b)]).normalized());
      return midpoint[key] = int(v.size() - 1);
    };
    std::vector<std::array<int, 3>> next;
    for (const auto& f : faces) {
      const int ab = mid(f[0], f[1]), bc = mid(f[1], f[2]), ca = mid(f[2], f[0]);
      next.push_back({f[0], ab, ca});
      next.push_back({f[1], bc, ab});
      next.push_back({f[2], ca, bc});
      next.push_back({ab, bc, ca});
    }
    faces.swap(next);
  }
  return v;
}

void readConfig(ConfigMap& map, ViewModelConfig& c) {
  map.field("sphere_subdivisions", c.sphere_subdivisions)
      .field("sphere_radius", c.sphere_radius)
      .field("contour_points", c.contour_points)
      .field("surface_points", c.surface_points)
      .field("image_size", c.image_size);
}

std::uint64_t ViewModel::cacheKey(const TriangleMesh& mesh, const ViewModelConfig& c) {
  Fnv1a h;
  h.add(kVersion);
  h.add(c.sphere_subdivisions), h.add(c.sphere_radius), h.add(c.contour_points), h.add(c.surface_points);
  h.add(c.image_size);
  h.add(mesh.vertices.data(), sizeof(float) * std::size_t(mesh.vertices.size()));
  h.add(mesh.faces.data(), sizeof(std::uint32_t) * std::size_t(mesh.faces.size()));
  return h.h;
}

namespace {

// Camera at distance d along `direction` looking at the origin; optical y as close to -up as possible.
SE3d viewPose(const Eigen::Vector3d& direction, double distance) {
  const Eigen::Vector3d z = -direction.normalized();
  const Eigen::Vector3d up = std::abs(z.z()) < 0.9 ? Eigen::Vector3d::UnitZ() : Eigen::Vector3d::UnitX();
  const Eigen::Vector3d x = z.cross(up).normalized();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d R;
  R << x, y, z;
  return SE3d(SO3d::fromMatrix(R, 1e-9), distance * direction.normalized());
}

// Pixels along the ray from (x, y) in direction (dx, dy) until the mask value changes.
float runLength(const cv::Mat& mask, float x, float y, float dx, float dy, bool inside) {
  for (int step = 1; step < mask.cols + mask.rows; ++step) {
    const int u = int(std::lround(x + float(step) * dx)), v = int(std::lround(y + float(step) * dy));
    if (u < 0 || v < 0 || u >= mask.cols || v >= mask.rows) return float(step);
    if ((mask.at<uchar>(v, u) > 0) != inside) return float(step);
  }
  return float(mask.cols + mask.rows);
}

}  // namespace

ViewModel ViewModel::build(const TriangleMesh& mesh, const ViewModelConfig& c, const CancelCheck& cancelled) {
  validateMesh(mesh, "ViewModel::build(" + mesh.name + ")");
  require(c.sphere_radius > 0.0 && c.image_size >= 32 && c.contour_points > 0 && c.surface_points > 0,
          "ViewModelConfig: sphere_radius > 0, image_size >= 32 and point counts > 0 are required");
  const double radius = double(mesh.vertices.colwise().norm().maxCoeff());
  require(radius > 0.0 && radius < 0.9 * c.sphere_radius, "ViewModel::build: the object (radius ", radius,
          " m about its origin) must fit well inside sphere_radius ", c.sphere_radius, " m");
  ViewModel model;
  model.config_ = c;
  model.key_ = cacheKey(mesh, c);

  RenderScene scene;
  // Geometry only: the views need depth, normals and silhouettes, not the texture.
  auto geometry = std::make_shared<TriangleMesh>();
  geometry->vertices = mesh.vertices, geometry->normals = mesh.normals, geometry->faces = mesh.faces;
  const int id = scene.addInstance(scene.addMesh(geometry), SE3d());
  scene.commit();
  // The object's bounding sphere spans 90 % of the image.
  const double f = 0.45 * c.image_size * c.sphere_radius / radius;
  const double center = 0.5 * (c.image_size - 1);
  const auto camera = PinholeCamera<double>::fromK(
      (Eigen::Matrix3d() << f, 0, center, 0, f, center, 0, 0, 1).finished(), c.image_size, c.image_size);
  const Renderer renderer;
  RenderImages images;
  cv::Mat mask, smooth, gx, gy;
  const auto directions = geodesicSphere(c.sphere_subdivisions);
  for (const Eigen::Vector3d& direction : directions) {
    if (cancelled && cancelled())
      throw Cancelled(detail::concat("ViewModel::build(", mesh.name, "): cancelled after ",
                                     model.views_.size(), " of ", directions.size(), " views"));
    const SE3d X_OC = viewPose(direction, c.sphere_radius);
    renderer.render(scene, camera, X_OC, {true, true, true, false}, images);
    mask = images.instances == (id + 1);
    mask.convertTo(smooth, CV_32F, 1.0 / 255.0);
    cv::GaussianBlur(smooth, smooth, cv::Size(0, 0), 1.5);
    cv::Sobel(smooth, gx, CV_32F, 1, 0);
    cv::Sobel(smooth, gy, CV_32F, 0, 1);
    const Eigen::Matrix3f R_OC = X_OC.rotationMatrix().cast<float>();
    const Eigen::Vector3f t_OC = X_OC.translation().cast<float>();

    std::vector<cv::Point> boundary, inside;
    for (int y = 0; y < mask.rows; ++y)
      for (int x = 0; x < mask.cols; ++x) {
        if (!mask.at<uchar>(y, x)) continue;
        inside.emplace_back(x, y);
        const bool edge = x == 0 || y == 0 || x == mask.cols - 1 || y == mask.rows - 1 ||
                          !mask.at<uchar>(y, x - 1) || !mask.at<uchar>(y, x + 1) ||
                          !mask.at<uchar>(y - 1, x) || !mask.at<uchar>(y + 1, x);
        if (edge) boundary.emplace_back(x, y);
      }
    SparseView view;
    view.direction_O = direction.cast<float>();
    if (inside.empty()) {  // a degenerate (flat, edge-on) view: no points
      model.views_.push_back(std::move(view));
      continue;
    }
    // Spread the contour samples along the outline: order boundary pixels by angle about the centroid.
    cv::Point2f centroid(0, 0);
    for (const auto& p : boundary) centroid += cv::Point2f(float(p.x), float(p.y));
    centroid *= 1.f / float(boundary.size());
    std::sort(boundary.begin(), boundary.end(), [&](const cv::Point& a, const cv::Point& b) {
      return std::atan2(float(a.y) - centroid.y, float(a.x) - centroid.x) <
             std::atan2(float(b.y) - centroid.y, float(b.x) - centroid.x);
    });
    auto unproject = [&](const cv::Point& p) {
      const float z = images.depth.at<float>(p.y, p.x);
      const Eigen::Vector3f p_C(float((p.x - center) / f) * z, float((p.y - center) / f) * z, z);
      return Eigen::Vector3f(R_OC * p_C + t_OC);
    };
    const std::size_t n_contour = std::min<std::size_t>(std::size_t(c.contour_points), boundary.size());
    for (std::size_t k = 0; k < n_contour; ++k) {
      const cv::Point& p = boundary[k * boundary.size() / n_contour];
      Eigen::Vector2f n(-gx.at<float>(p.y, p.x), -gy.at<float>(p.y, p.x));  // mask falls outwards
      if (n.norm() < 1e-6f) continue;
      n.normalize();
      const float z = images.depth.at<float>(p.y, p.x);
      const float metres_per_px = z / float(f);
      ContourPoint point;
      point.normal_O = R_OC * Eigen::Vector3f(n.x(), n.y(), 0.f);
      // The boundary pixel's centre lies about half a pixel inside the silhouette edge.
      point.p_O = unproject(p) + (0.5f * metres_per_px) * point.normal_O;
      point.foreground_distance =
          runLength(mask, float(p.x), float(p.y), -n.x(), -n.y(), true) * metres_per_px;
      point.background_distance =
          runLength(mask, float(p.x), float(p.y), n.x(), n.y(), false) * metres_per_px;
      view.contour.push_back(point);
    }
    const std::size_t n_surface = std::min<std::size_t>(std::size_t(c.surface_points), inside.size());
    for (std::size_t k = 0; k < n_surface; ++k) {
      // Evenly spaced in raster order, offset by half a stride so that rows are not all at the top.
      const cv::Point& p = inside[(2 * k + 1) * inside.size() / (2 * n_surface)];
      const cv::Vec3f n = images.normals.at<cv::Vec3f>(p.y, p.x);
      view.surface.push_back({unproject(p), R_OC * Eigen::Vector3f(n[0], n[1], n[2])});
    }
    model.views_.push_back(std::move(view));
  }
  model.indexViews();
  return model;
}

namespace {
// The cube-map cell of a direction: the face of its largest coordinate (2 axis + negative), then
// the other two coordinates over it, in [-1, 1], in `cells` steps.
int cubeCell(const Eigen::Vector3f& d, int cells) {
  int axis = 0;
  for (int k = 1; k < 3; ++k)
    if (std::abs(d[k]) > std::abs(d[axis])) axis = k;
  const float scale = 1.f / std::abs(d[axis]);
  const auto step = [&](float x) {
    return std::clamp(int((x * scale + 1.f) * 0.5f * float(cells)), 0, cells - 1);
  };
  const int face = 2 * axis + (d[axis] < 0);
  return (face * cells + step(d[(axis + 1) % 3])) * cells + step(d[(axis + 2) % 3]);
}

// The direction through cube-face coordinates (u, v) in [-1, 1] of a face.
Eigen::Vector3d cubeDirection(int face, double u, double v) {
  const int axis = face / 2;
  Eigen::Vector3d d;
  d[axis] = face % 2 ? -1.0 : 1.0, d[(axis + 1) % 3] = u, d[(axis + 2) % 3] = v;
  return d.normalized();
}
}  // namespace

void ViewModel::indexViews() {
  cell_offsets_.clear(), cell_views_.clear(), exact_cos_ = 2.f;
  const std::size_t n = views_.size();
  if (n < 256) return;
  // The margin: twice the largest distance from a view to its nearest neighbour, over an even
  // sample of about 512 views (a geodesic sphere's covering radius is below it; where a view's
  // gap is wider, the lookup finds no view within the margin and scans), at least 3 degrees.
  double widest = 0;
  for (std::size_t i = 0; i < n; i += std::max<std::size_t>(1, n / 512)) {
    double nearest = -1;
    for (std::size_t j = 0; j < n; ++j)
      if (j != i) nearest = std::max(nearest, double(views_[i].direction_O.dot(views_[j].direction_O)));
    widest = std::max(widest, std::acos(std::clamp(nearest, -1.0, 1.0)));
  }
  const double margin = std::max(2 * widest, 3.0 * std::numbers::pi / 180);
  if (!(margin < 0.5)) return;  // sparse or degenerate directions: the scan is as good
  constexpr int cells = kCubeCells;
  cell_offsets_.assign(1, 0);
  for (int face = 0; face < 6; ++face)
    for (int i = 0; i < cells; ++i)
      for (int j = 0; j < cells; ++j) {
        const double u0 = -1 + 2.0 * i / cells, u1 = -1 + 2.0 * (i + 1) / cells;
        const double v0 = -1 + 2.0 * j / cells, v1 = -1 + 2.0 * (j + 1) / cells;
        const Eigen::Vector3d centre = cubeDirection(face, 0.5 * (u0 + u1), 0.5 * (v0 + v1));
        // Great-circle sides: the cell's farthest point from its centre is a corner.
        double radius = 0;
        for (const double u : {u0, u1})
          for (const double v : {v0, v1})
            radius =
                std::max(radius, std::acos(std::clamp(centre.dot(cubeDirection(face, u, v)), -1.0, 1.0)));
        const double listed = std::cos(radius + margin + 1e-4);
        for (std::size_t k = 0; k < n; ++k)
          if (views_[k].direction_O.cast<double>().dot(centre) >= listed)
            cell_views_.push_back(std::uint32_t(k));
        cell_offsets_.push_back(std::uint32_t(cell_views_.size()));
      }
  exact_cos_ = float(std::cos(margin - 1e-3));
}

std::size_t ViewModel::closestView(const Eigen::Vector3d& direction_O) const {
  require(!views_.empty(), "ViewModel::closestView: empty model");
  require(direction_O.allFinite() && direction_O.norm() > 0.0,
          "ViewModel::closestView: direction must be finite and non-zero");
  const Eigen::Vector3f d = direction_O.normalized().cast<float>();
  std::size_t best = 0;
  float best_dot = -2.f;
  if (exact_cos_ <= 1.f) {
    const auto cell = std::size_t(cubeCell(d, kCubeCells));
    for (std::uint32_t k = cell_offsets_[cell]; k < cell_offsets_[cell + 1]; ++k) {
      const float dot = views_[cell_views_[k]].direction_O.dot(d);
      if (dot > best_dot) best_dot = dot, best = cell_views_[k];
    }
    if (best_dot >= exact_cos_) return best;
    best = 0, best_dot = -2.f;
  }
  for (std::size_t i = 0; i < views_.size(); ++i) {
    const float dot = views_[i].direction_O.dot(d);
    if (dot > best_dot) best_dot = dot, best = i;
  }
  return best;
}

void ViewModel::write(const std::string& path) const {
  binary_cache::Writer out;
  auto putVector = [&out](const Eigen::Vector3f& v) { out.putBytes(v.data(), 3 * sizeof(float)); };
  out.put(std::uint32_t(views_.size()));
  for (const auto& v : views_) {
    putVector(v.direction_O);
    out.put(std::uint32_t(v.contour.size()));
    for (const auto& p : v.contour) {
      putVector(p.p_O), putVector(p.normal_O);
      out.put(p.foreground_distance), out.put(p.background_distance);
    }
    out.put(std::uint32_t(v.surface.size()));
    for (const auto& p : v.surface) putVector(p.p_O), putVector(p.normal_O);
  }
  out.write(path, kMagic, kVersion, key_);
}

std::optional<ViewModel> ViewModel::read(const std::string& path, std::uint64_t key, std::string* why) {
  auto in = binary_cache::Reader::open(path, kMagic, kVersion, key, why);
  if (!in) return std::nullopt;
  auto truncated = [why]() -> std::optional<ViewModel> {
    if (why) *why = "truncated";
    return std::nullopt;
  };
  auto getVector = [&in](Eigen::Vector3f& v) { return in->getBytes(v.data(), 3 * sizeof(float)); };
  ViewModel model;
  model.key_ = key;
  std::uint32_t count = 0;
  // Each view needs at least its direction and two counts: a corrupt count cannot allocate much.
  if (!in->get(count) || count > in->remaining() / 20) return truncated();
  model.views_.resize(count);
  for (auto& v : model.views_) {
    std::uint32_t n = 0;
    if (!getVector(v.direction_O) || !in->get(n) || n > in->remaining() / 32) return truncated();
    v.contour.resize(n);
    for (auto& p : v.contour)
      if (!getVector(p.p_O) || !getVector(p.normal_O) || !in->get(p.foreground_distance) ||
          !in->get(p.background_distance))
        return truncated();
    if (!in->get(n) || n > in->remaining() / 24) return truncated();
    v.surface.resize(n);
    for (auto& p : v.surface)
      if (!getVector(p.p_O) || !getVector(p.normal_O)) return truncated();
  }
  if (!in->atEnd()) {
    if (why) *why = "trailing bytes";
    return std::nullopt;
  }
  model.indexViews();
  return model;
}

ViewModel ViewModel::loadOrBuild(const TriangleMesh& mesh, const ViewModelConfig& config,
                                 const std::string& cache_path, std::string* rebuilt,
                                 const CancelCheck& cancelled) {
  const std::uint64_t key = cacheKey(mesh, config);
  std::string why;
  if (auto cached = read(cache_path, key, &why)) {
    cached->config_ = config;
    if (rebuilt) rebuilt->clear();
    return std::move(*cached);
  }
  log::info("view model cache ", cache_path, ": ", why, "; rebuilding");
  ViewModel model = build(mesh, config, cancelled);
  model.write(cache_path);
  if (rebuilt) *rebuilt = why;
  return model;
}

}  // namespace poseservo
