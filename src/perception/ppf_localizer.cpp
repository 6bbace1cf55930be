#include "poseservo/perception/ppf_localizer.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <limits>
#include <numbers>
#include <random>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>

#include "poseservo/core/binary_cache.hpp"
#include "poseservo/core/config.hpp"
#include "poseservo/core/error.hpp"
#include "poseservo/core/log.hpp"

namespace poseservo {

namespace {
constexpr char kMagic[4] = {'P', 'S', 'P', 'F'};
constexpr std::uint32_t kVersion = 1;
constexpr float kPi = std::numbers::pi_v<float>;

using Clock = std::chrono::steady_clock;
double msSince(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

}  // namespace

void readConfig(ConfigMap& map, PpfModelConfig& c) {
  map.field("sampling_step", c.sampling_step)
      .field("angle_bins", c.angle_bins)
      .field("normal_cluster_angle", c.normal_cluster_angle)
      .field("surface_samples", c.surface_samples)
      .field("max_bucket", c.max_bucket)
      .field("color_points", c.color_points)
      .field("symmetry_tolerance", c.symmetry_tolerance)
      .field("seed", c.seed);
}

void readConfig(ConfigMap& map, PpfLocalizerConfig& c) {
  map.field("max_depth", c.max_depth)
      .field("reference_stride", c.reference_stride)
      .field("scene_sampling_step", c.scene_sampling_step)
      .field("remove_support_plane", c.remove_support_plane)
      .field("plane_distance", c.plane_distance)
      .field("plane_min_fraction", c.plane_min_fraction)
      .field("plane_iterations", c.plane_iterations)
      .field("normal_radius", c.normal_radius)
      .field("peak_fraction", c.peak_fraction)
      .field("peaks_per_reference", c.peaks_per_reference)
      .field("cluster_translation", c.cluster_translation)
      .field("cluster_rotation", c.cluster_rotation)
      .field("verified_clusters", c.verified_clusters)
      .field("color_candidates", c.color_candidates)
      .field("orientations_per_placement", c.orientations_per_placement)
      .field("icp_iterations", c.icp_iterations)
      .field("icp_distance", c.icp_distance)
      .field("inlier_distance", c.inlier_distance)
      .field("min_score", c.min_score)
      .field("min_visible_fraction", c.min_visible_fraction)
      .field("max_instances", c.max_instances)
      .field("nms_distance", c.nms_distance)
      .field("tracker_refinement", c.tracker_refinement)
      .field("time_budget_ms", c.time_budget_ms)
      .field("tracker", c.tracker);
}

// ---------------------------------------------------------------------------------------------
// Geometry shared by model and scene

namespace ppf_detail {

Eigen::Matrix3f alignToX(const Eigen::Vector3f& n) {
  // Rotation about the axis n x e_x; n = -e_x turns about z (any axis perpendicular to x would do).
  const Eigen::Vector3f x = Eigen::Vector3f::UnitX();
  const float c = std::clamp(n.dot(x), -1.f, 1.f);
  const Eigen::Vector3f axis = n.cross(x);
  const float s = axis.norm();
  if (s < 1e-6f)
    return c > 0 ? Eigen::Matrix3f::Identity()
                 : Eigen::Matrix3f(Eigen::AngleAxisf(kPi, Eigen::Vector3f::UnitZ()));
  return Eigen::AngleAxisf(std::atan2(s, c), axis / s).toRotationMatrix();
}

float pairAngle(const Eigen::Vector3f& p1, const Eigen::Matrix3f& R1, const Eigen::Vector3f& p2) {
  const Eigen::Vector3f q = R1 * (p2 - p1);
  return std::atan2(q.z(), q.y());
}

SE3d poseFromVote(const Eigen::Vector3f& m, const Eigen::Matrix3f& R_m, const Eigen::Vector3f& s,
                  const Eigen::Matrix3f& R_s, float alpha) {
  // s_j = s + R_s^T Rx(alpha) R_m (m_j - m): the model pair turned onto the scene pair.
  const Eigen::Matrix3d R =
      (R_s.transpose() * Eigen::AngleAxisf(alpha, Eigen::Vector3f::UnitX()).toRotationMatrix() * R_m)
          .cast<double>();
  const SO3d rotation = SO3d::projectFromMatrix(R);
  return SE3d(rotation, s.cast<double>() - rotation.matrix() * m.cast<double>());
}

double colorAgreement(const PpfModel& model, const PinholeCamerad& camera, const SE3d& X_CO,
                      const RgbdFrame& frame, double inlier_distance, std::size_t stride) {
  if (!model.textured() || frame.color.empty()) return 1.0;
  const Eigen::Matrix3f R = X_CO.rotationMatrix().cast<float>();
  const Eigen::Vector3f t = X_CO.translation().cast<float>();
  const float tau = float(inlier_distance);
  const bool use_depth = !frame.depth.empty();
  // Sums per group of similar camera-frame normals: each face gets its own gain and offset
  // (its shading), which one correlation over all faces would mistake for a texture mismatch.
  struct Sums {
    double m = 0, o = 0, mm = 0, oo = 0, mo = 0;
    int count = 0;
  };
  std::array<Sums, 6> groups{};
  const auto& points = model.colorPoints();
  for (std::size_t i = 0; i < points.size(); i += std::max<std::size_t>(1, stride)) {
    const auto& cp = points[i];
    const Eigen::Vector3f p_C = R * cp.p + t, n_C = R * cp.n;
    if (n_C.dot(p_C) >= 0 || p_C.z() < 0.05f) continue;  // faces away
    const double u = camera.fx() * double(p_C.x() / p_C.z()) + camera.cx();
    const double v = camera.fy() * double(p_C.y() / p_C.z()) + camera.cy();
    const int iu = int(std::lround(u)), iv = int(std::lround(v));
    if (iu < 0 || iv < 0 || iu >= frame.color.cols || iv >= frame.color.rows) continue;
    if (use_depth) {
      const float z = frame.depth.at<float>(iv, iu);
      if (!(z > 0) || std::abs(z - p_C.z()) > tau) continue;  // occluded or unmeasured
    }
    int axis = 0;
    n_C.cwiseAbs().maxCoeff(&axis);
    Sums& g = groups[std::size_t(2 * axis + (n_C[axis] > 0))];
    const cv::Vec3b bgr = frame.color.at<cv::Vec3b>(iv, iu);
    for (int ch = 0; ch < 3; ++ch) {
      const double m = double(cp.rgb[ch]), o = double(bgr[2 - ch]) / 255.0;
      g.m += m, g.o += o, g.mm += m * m, g.oo += o * o, g.mo += m * o;
    }
    ++g.count;
  }
  // Count-weighted mean of the groups' correlations; groups without contrast say nothing. It is
  // averaged with the correlation over all points, which keeps the colour differences between
  // groups (what tells a can's label turned by one stripe).
  double weighted = 0, weight = 0;
  int total = 0;
  Sums all;
  for (const auto& g : groups) {
    all.m += g.m, all.o += g.o, all.mm += g.mm, all.oo += g.oo, all.mo += g.mo, all.count += g.count;
    total += g.count;
    if (g.count < 10) continue;
    const double n = 3.0 * g.count;
    const double var_m = g.mm / n - (g.m / n) * (g.m / n), var_o = g.oo / n - (g.o / n) * (g.o / n);
    if (var_m < 1e-4 || var_o < 1e-6) continue;
    weighted += double(g.count) * (g.mo / n - (g.m / n) * (g.o / n)) / std::sqrt(var_m * var_o);
    weight += double(g.count);
  }
  if (total < 20 || weight <= 0) return 0.0;
  const double n = 3.0 * all.count;
  const double var_m = all.mm / n - (all.m / n) * (all.m / n), var_o = all.oo / n - (all.o / n) * (all.o / n);
  const double global = var_m > 1e-8 && var_o > 1e-8
                            ? (all.mo / n - (all.m / n) * (all.o / n)) / std::sqrt(var_m * var_o)
                            : 0.0;
  return 0.5 * (weighted / weight + global);
}

std::vector<SE3d> shapeSymmetries(const std::vector<Eigen::Vector3f>& points, float tolerance) {
  std::vector<SE3d> group{SE3d()};
  if (points.size() < 10 || !(tolerance > 0)) return group;
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const auto& p : points) centroid += p.cast<double>();
  centroid /= double(points.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& p : points)
    cov += (p.cast<double>() - centroid) * (p.cast<double>() - centroid).transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
  // A hash grid of cell = tolerance: a neighbour within tolerance lies in one of the 27 cells around.
  auto cellKey = [tolerance](const Eigen::Vector3f& p) {
    const Eigen::Vector3i c = (p / tolerance).array().floor().cast<int>() + (1 << 19);
    return (std::int64_t(c.x()) << 40) | (std::int64_t(c.y()) << 20) | std::int64_t(c.z());
  };
  std::vector<std::pair<std::int64_t, std::uint32_t>> grid;
  for (std::size_t i = 0; i < points.size(); ++i) grid.push_back({cellKey(points[i]), std::uint32_t(i)});
  std::sort(grid.begin(), grid.end());
  auto hasNeighbour = [&](const Eigen::Vector3f& q) {
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dz = -1; dz <= 1; ++dz) {
          const std::int64_t key = cellKey(q + tolerance * Eigen::Vector3f(float(dx), float(dy), float(dz)));
          auto it = std::lower_bound(grid.begin(), grid.end(), std::make_pair(key, std::uint32_t(0)));
          for (; it != grid.end() && it->first == key; ++it)
            if ((points[it->second] - q).squaredNorm() <= tolerance * tolerance) return true;
        }
    return false;
  };
  const std::size_t test_stride = std::max<std::size_t>(1, points.size() / 500);
  auto isSymmetry = [&](const SE3d& S) {
    const Eigen::Matrix3f R = S.rotationMatrix().cast<float>();
    const Eigen::Vector3f t = S.translation().cast<float>();
    std::size_t misses = 0, tested = 0;
    for (std::size_t i = 0; i < points.size(); i += test_stride, ++tested)
      if (!hasNeighbour(R * points[i] + t) && ++misses > tested / 50 + 2) return false;
    return misses <= tested / 50;
  };
  auto about = [&](const Eigen::Matrix3d& R) {
    return SE3d(SO3d::projectFromMatrix(R), centroid - R * centroid);
  };
  std::vector<SE3d> generators;
  for (int axis = 0; axis < 3; ++axis)
    for (int k = 1; k < 36; ++k) {
      const SE3d S = about(Eigen::AngleAxisd(double(k) * std::numbers::pi / 18, eig.eigenvectors().col(axis))
                               .toRotationMatrix());
      if (isSymmetry(S)) generators.push_back(S);
    }
  auto known = [&](const SE3d& S) {
    return std::any_of(group.begin(), group.end(), [&](const SE3d& G) {
      return (G.rotationMatrix().transpose() * S.rotationMatrix()).trace() > 1 + 2 * std::cos(0.03);
    });
  };
  for (std::size_t i = 0; i < group.size() && group.size() < 144; ++i)
    for (const auto& g : generators) {
      const SE3d S = group[i] * g;
      if (!known(S) && group.size() < 144) group.push_back(S);
    }
  return group;
}

}  // namespace ppf_detail

// ---------------------------------------------------------------------------------------------
// Model

std::uint64_t PpfModel::cacheKey(const TriangleMesh& mesh, const PpfModelConfig& c) {
  binary_cache::Fnv1a h;
  h.add(kVersion);
  h.add(c.sampling_step), h.add(c.angle_bins), h.add(c.normal_cluster_angle), h.add(c.surface_samples);
  h.add(c.max_bucket), h.add(c.color_points), h.add(c.symmetry_tolerance), h.add(c.seed);
  if (mesh.hasTexture())
    h.add(mesh.material.texture.data, mesh.material.texture.total() * mesh.material.texture.elemSize());
  h.add(mesh.uvs.data(), sizeof(float) * std::size_t(mesh.uvs.size()));
  h.add(mesh.colors.data(), sizeof(float) * std::size_t(mesh.colors.size()));
  h.add(mesh.material.diffuse.data(), 3 * sizeof(float));
  h.add(mesh.vertices.data(), sizeof(float) * std::size_t(mesh.vertices.size()));
  h.add(mesh.faces.data(), sizeof(std::uint32_t) * std::size_t(mesh.faces.size()));
  return h.h;
}

// Angle bins of a cosine through a table: acos for every scene pair would dominate the voting.
void PpfModel::prepareQuantizer() {
  angle_bins_ = std::max(1, config_.angle_bins / 2);
  distance_bins_ = int(1.0 / config_.sampling_step) + 1;
  cos_bins_.resize(kCosTable + 1);
  const double step = std::numbers::pi / angle_bins_;
  for (int i = 0; i <= kCosTable; ++i) {
    const double angle = std::acos(std::clamp(-1.0 + 2.0 * i / kCosTable, -1.0, 1.0));
    cos_bins_[std::size_t(i)] = std::uint8_t(std::min(angle_bins_ - 1, int(angle / step)));
  }
}

int PpfModel::featureKey(const Eigen::Vector3f& p1, const Eigen::Vector3f& n1, const Eigen::Vector3f& p2,
                         const Eigen::Vector3f& n2) const {
  const int a = angle_bins_;
  auto quantize = [this](float c) {
    return int(cos_bins_[std::size_t((std::clamp(c, -1.f, 1.f) + 1.f) * (0.5f * kCosTable) + 0.5f)]);
  };
  const Eigen::Vector3f d = p2 - p1;
  const float dist = d.norm();
  const float step = float(distanceStep());
  const int dist_bin = int(dist / step);
  if (dist < 1e-6f || dist_bin >= distance_bins_) return -1;
  const Eigen::Vector3f u = d / dist;
  return ((dist_bin * a + quantize(n1.dot(u))) * a + quantize(n2.dot(u))) * a + quantize(n1.dot(n2));
}

PpfModel PpfModel::build(const TriangleMesh& mesh, const PpfModelConfig& c) {
  validateMesh(mesh, "PpfModel::build(" + mesh.name + ")");
  require(c.sampling_step > 0.005 && c.sampling_step <= 0.5,
          "PpfModelConfig.sampling_step must be in (0.005, 0.5], got ", c.sampling_step);
  require(c.angle_bins >= 4 && c.angle_bins <= 256, "PpfModelConfig.angle_bins must be in [4, 256], got ",
          c.angle_bins);
  require(c.surface_samples >= 100, "PpfModelConfig.surface_samples must be >= 100");
  PpfModel model;
  model.config_ = c;
  model.key_ = cacheKey(mesh, c);
  model.diameter_ = meshDiameter(mesh);
  model.prepareQuantizer();
  require(model.diameter_ > 0, "PpfModel::build(", mesh.name, "): the mesh has no extent");

  // Dense area-weighted surface samples with face normals.
  std::vector<double> cumulative(std::size_t(mesh.triangleCount()));
  double area = 0;
  for (Eigen::Index f = 0; f < mesh.triangleCount(); ++f) {
    const Eigen::Vector3f a = mesh.vertices.col(mesh.faces(0, f)), b = mesh.vertices.col(mesh.faces(1, f)),
                          d = mesh.vertices.col(mesh.faces(2, f));
    area += 0.5 * double((b - a).cross(d - a).norm());
    cumulative[std::size_t(f)] = area;
  }
  require(area > 0, "PpfModel::build(", mesh.name, "): the mesh has no area");
  std::mt19937 rng(std::uint32_t(c.seed));
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  struct Sample {
    Eigen::Vector3f p, n, rgb;
    std::int64_t voxel;
  };
  std::vector<Sample> samples;
  samples.reserve(std::size_t(c.surface_samples));
  const double step = model.distanceStep();
  const Eigen::Vector3f lower = mesh.vertices.rowwise().minCoeff();
  for (int i = 0; i < c.surface_samples; ++i) {
    const auto f = Eigen::Index(std::lower_bound(cumulative.begin(), cumulative.end(), uniform(rng) * area) -
                                cumulative.begin());
    const Eigen::Index face = std::min(f, mesh.triangleCount() - 1);
    const Eigen::Vector3f a = mesh.vertices.col(mesh.faces(0, face)),
                          b = mesh.vertices.col(mesh.faces(1, face)),
                          d = mesh.vertices.col(mesh.faces(2, face));
    const Eigen::Vector3f normal = (b - a).cross(d - a);
    if (normal.norm() < 1e-12f) continue;
    const double r1 = std::sqrt(uniform(rng)), r2 = uniform(rng);
    const float w0 = float(1 - r1), w1 = float(r1 * (1 - r2)), w2 = float(r1 * r2);
    const Eigen::Vector3f p = w0 * a + w1 * b + w2 * d;
    const auto i0 = mesh.faces(0, face), i1 = mesh.faces(1, face), i2 = mesh.faces(2, face);
    Eigen::Vector3f rgb = mesh.material.diffuse;
    if (mesh.hasTexture()) {
      const Eigen::Vector2f uv = w0 * mesh.uvs.col(i0) + w1 * mesh.uvs.col(i1) + w2 * mesh.uvs.col(i2);
      rgb = sampleTexture(mesh.material.texture, uv.x(), uv.y());
    } else if (mesh.hasVertexColors()) {
      rgb = w0 * mesh.colors.col(i0) + w1 * mesh.colors.col(i1) + w2 * mesh.colors.col(i2);
    }
    const Eigen::Vector3i cell = ((p - lower) / float(step)).array().floor().cast<int>();
    samples.push_back({p, normal.normalized(), rgb,
                       (std::int64_t(cell.x()) << 40) | (std::int64_t(cell.y()) << 20) | cell.z()});
  }
  // The first samples are a random subset: the colour points, and the points of the symmetry search.
  for (std::size_t i = 0; i < samples.size() && int(i) < c.color_points; ++i)
    model.color_points_.push_back({samples[i].p, samples[i].n, samples[i].rgb});
  {
    double sum = 0, sum2 = 0;
    for (const auto& cp : model.color_points_) {
      const double grey = double(cp.rgb.mean());
      sum += grey, sum2 += grey * grey;
    }
    const double n_color = double(std::max<std::size_t>(1, model.color_points_.size()));
    model.textured_ = std::sqrt(std::max(0.0, sum2 / n_color - (sum / n_color) * (sum / n_color))) > 0.04;
  }
  {
    std::vector<Eigen::Vector3f> all;
    for (const auto& sample : samples) all.push_back(sample.p);
    model.symmetries_ = ppf_detail::shapeSymmetries(all, float(c.symmetry_tolerance * model.diameter_));
  }
  std::stable_sort(samples.begin(), samples.end(),
                   [](const Sample& x, const Sample& y) { return x.voxel < y.voxel; });

  // Per voxel, one point per cluster of similar normals (Vidal: keeps both sides of thin parts and edges).
  const float cos_cluster = std::cos(float(c.normal_cluster_angle));
  std::vector<Eigen::Vector3f> points, normals;
  for (std::size_t i = 0; i < samples.size();) {
    std::size_t j = i;
    while (j < samples.size() && samples[j].voxel == samples[i].voxel) ++j;
    struct Cluster {
      Eigen::Vector3f p_sum, n_sum, n_first;
      int count;
    };
    std::vector<Cluster> clusters;
    for (std::size_t k = i; k < j; ++k) {
      auto it = std::find_if(clusters.begin(), clusters.end(),
                             [&](const Cluster& cl) { return cl.n_first.dot(samples[k].n) > cos_cluster; });
      if (it == clusters.end())
        clusters.push_back({samples[k].p, samples[k].n, samples[k].n, 1});
      else
        it->p_sum += samples[k].p, it->n_sum += samples[k].n, ++it->count;
    }
    for (const auto& cl : clusters) {
      points.push_back(cl.p_sum / float(cl.count));
      normals.push_back(cl.n_sum.normalized());
    }
    i = j;
  }
  require(points.size() >= 3 && points.size() < 65535, "PpfModel::build(", mesh.name, "): ", points.size(),
          " model points (need 3 to 65534; change sampling_step)");
  const auto n = Eigen::Index(points.size());
  model.points_.resize(3, n);
  model.normals_.resize(3, n);
  for (Eigen::Index i = 0; i < n; ++i)
    model.points_.col(i) = points[std::size_t(i)], model.normals_.col(i) = normals[std::size_t(i)];

  // Hash table of all ordered pairs (compressed rows: offsets per feature key, then entries).
  const int keys = model.distance_bins_ * model.angle_bins_ * model.angle_bins_ * model.angle_bins_;
  std::vector<int> pair_key(std::size_t(n * n), -1);
  model.table_offsets_.assign(std::size_t(keys) + 1, 0);
  for (Eigen::Index i = 0; i < n; ++i)
    for (Eigen::Index j = 0; j < n; ++j) {
      if (i == j) continue;
      const int key = model.featureKey(points[std::size_t(i)], normals[std::size_t(i)],
                                       points[std::size_t(j)], normals[std::size_t(j)]);
      pair_key[std::size_t(i * n + j)] = key;
      if (key >= 0) ++model.table_offsets_[std::size_t(key) + 1];
    }
  // Over-full keys keep an evenly spread subset: every k-th of their pairs.
  std::vector<std::uint32_t> full(model.table_offsets_.begin() + 1, model.table_offsets_.end());
  const auto cap = std::uint32_t(c.max_bucket > 0 ? c.max_bucket : std::numeric_limits<int>::max());
  for (int k = 0; k < keys; ++k)
    model.table_offsets_[std::size_t(k) + 1] =
        model.table_offsets_[std::size_t(k)] + std::min(full[std::size_t(k)], cap);
  model.table_.resize(model.table_offsets_.back());
  std::vector<std::uint32_t> seen(std::size_t(keys), 0), kept(std::size_t(keys), 0);
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::Matrix3f R = ppf_detail::alignToX(normals[std::size_t(i)]);
    for (Eigen::Index j = 0; j < n; ++j) {
      const int key = pair_key[std::size_t(i * n + j)];
      if (key < 0) continue;
      const auto k = std::size_t(key);
      // Keep pair number `seen` if it is the next of `cap` evenly spaced ones among `full`.
      const std::uint64_t next = std::uint64_t(kept[k]) * full[k] / std::min(full[k], cap);
      if (kept[k] < cap && seen[k] == next)
        model.table_[model.table_offsets_[k] + kept[k]++] = {
            std::uint16_t(i), ppf_detail::pairAngle(points[std::size_t(i)], R, points[std::size_t(j)])};
      ++seen[k];
    }
  }
  return model;
}

void PpfModel::write(const std::string& path) const {
  binary_cache::Writer out;
  out.put(config_.sampling_step), out.put(config_.angle_bins), out.put(config_.normal_cluster_angle);
  out.put(config_.surface_samples), out.put(config_.max_bucket), out.put(config_.color_points);
  out.put(config_.symmetry_tolerance), out.put(config_.seed);
  out.put(diameter_);
  out.put(std::uint32_t(points_.cols()));
  out.putBytes(points_.data(), sizeof(float) * std::size_t(points_.size()));
  out.putBytes(normals_.data(), sizeof(float) * std::size_t(normals_.size()));
  out.put(std::uint32_t(table_offsets_.size()));
  out.putBytes(table_offsets_.data(), sizeof(std::uint32_t) * table_offsets_.size());
  out.put(std::uint32_t(table_.size()));
  out.putBytes(table_.data(), sizeof(Entry) * table_.size());
  out.put(std::uint32_t(color_points_.size()));
  out.putBytes(color_points_.data(), sizeof(ColorPoint) * color_points_.size());
  out.put(std::uint8_t(textured_));
  out.put(std::uint32_t(symmetries_.size()));
  for (const auto& S : symmetries_) {
    const Eigen::Matrix4d M = S.matrix();
    out.putBytes(M.data(), sizeof(double) * 16);
  }
  out.write(path, kMagic, kVersion, key_);
}

std::optional<PpfModel> PpfModel::read(const std::string& path, std::uint64_t key, std::string* why) {
  auto in = binary_cache::Reader::open(path, kMagic, kVersion, key, why);
  if (!in) return std::nullopt;
  auto bad = [why](const char* reason) -> std::optional<PpfModel> {
    if (why) *why = reason;
    return std::nullopt;
  };
  PpfModel model;
  model.key_ = key;
  std::uint32_t points = 0, offsets = 0, entries = 0;
  PpfModelConfig& c = model.config_;
  if (!in->get(c.sampling_step) || !in->get(c.angle_bins) || !in->get(c.normal_cluster_angle) ||
      !in->get(c.surface_samples) || !in->get(c.max_bucket) || !in->get(c.color_points) ||
      !in->get(c.symmetry_tolerance) || !in->get(c.seed) || !(c.sampling_step > 0.005) || c.angle_bins < 4 ||
      c.angle_bins > 256)
    return bad("truncated");
  if (!in->get(model.diameter_) || !in->get(points) || points > in->remaining() / 24) return bad("truncated");
  model.points_.resize(3, points);
  model.normals_.resize(3, points);
  if (!in->getBytes(model.points_.data(), 12 * std::size_t(points)) ||
      !in->getBytes(model.normals_.data(), 12 * std::size_t(points)) || !in->get(offsets) ||
      offsets > in->remaining() / 4)
    return bad("truncated");
  model.table_offsets_.resize(offsets);
  if (!in->getBytes(model.table_offsets_.data(), 4 * std::size_t(offsets)) || !in->get(entries) ||
      entries > in->remaining() / sizeof(Entry))
    return bad("truncated");
  model.table_.resize(entries);
  if (!in->getBytes(model.table_.data(), sizeof(Entry) * entries)) return bad("truncated");
  std::uint32_t colors = 0, symmetries = 0;
  std::uint8_t textured = 0;
  if (!in->get(colors) || colors > in->remaining() / sizeof(ColorPoint)) return bad("truncated");
  model.color_points_.resize(colors);
  if (!in->getBytes(model.color_points_.data(), sizeof(ColorPoint) * colors) || !in->get(textured) ||
      !in->get(symmetries) || symmetries > in->remaining() / (16 * sizeof(double)))
    return bad("truncated");
  model.textured_ = textured != 0;
  for (std::uint32_t k = 0; k < symmetries; ++k) {
    Eigen::Matrix4d M;
    if (!in->getBytes(M.data(), sizeof(double) * 16)) return bad("truncated");
    try {
      model.symmetries_.push_back(SE3d::fromMatrix(M, 1e-6));
    } catch (const std::exception&) {
      return bad("inconsistent symmetries");
    }
  }
  if (!in->atEnd()) return bad("trailing bytes");
  if (offsets < 2 || model.table_offsets_.back() != entries ||
      !std::is_sorted(model.table_offsets_.begin(), model.table_offsets_.end()))
    return bad("inconsistent table");
  model.prepareQuantizer();
  const auto keys =
      std::size_t(model.distance_bins_ * model.angle_bins_ * model.angle_bins_ * model.angle_bins_);
  if (offsets != keys + 1) return bad("inconsistent table");
  for (const auto& e : model.table_)
    if (e.point >= points) return bad("inconsistent table");
  return model;
}

PpfModel PpfModel::loadOrBuild(const TriangleMesh& mesh, const PpfModelConfig& config,
                               const std::string& cache_path, std::string* rebuilt) {
  const std::uint64_t key = cacheKey(mesh, config);
  std::string why;
  if (auto cached = read(cache_path, key, &why)) {
    if (rebuilt) rebuilt->clear();
    return std::move(*cached);
  }
  log::info("PPF model cache ", cache_path, ": ", why, "; rebuilding");
  PpfModel model = build(mesh, config);
  model.write(cache_path);
  if (rebuilt) *rebuilt = why;
  return model;
}

// ---------------------------------------------------------------------------------------------
// Localizer

namespace {

struct ScenePoint {
  Eigen::Vector3f p, n;
};

struct Hypothesis {
  SE3d X_CO;
  float votes;
};

// A planar patch: points of similar normal and offset; centroid, unit normal, in-plane principal axes.
struct PlanarPatch {
  Eigen::Vector3d centroid, normal, axis1, axis2;
  double extent1 = 0, extent2 = 0;  // standard deviations along the axes
  int count = 0;
};

// Greedy grouping of points (positions, unit normals) into planar patches of at least `min_count`.
template <class Points>
std::vector<PlanarPatch> planarPatches(const Points& points, double offset_tolerance, double max_extent,
                                       int min_count, std::size_t max_patches) {
  const float cos_limit = std::cos(0.17f);  // 10 degrees
  std::vector<char> used(points.size(), 0);
  std::vector<PlanarPatch> patches;
  for (std::size_t seed = 0; seed < points.size(); ++seed) {
    if (used[seed]) continue;
    const Eigen::Vector3f n0 = points[seed].n, p0 = points[seed].p;
    std::vector<std::size_t> members;
    for (std::size_t j = seed; j < points.size(); ++j)
      if (!used[j] && points[j].n.dot(n0) > cos_limit &&
          double(std::abs(n0.dot(points[j].p - p0))) < offset_tolerance &&
          double((points[j].p - p0).norm()) < max_extent)
        members.push_back(j);
    if (int(members.size()) < min_count) continue;
    PlanarPatch patch;
    Eigen::Vector3d c = Eigen::Vector3d::Zero(), n = Eigen::Vector3d::Zero();
    for (std::size_t j : members)
      c += points[j].p.template cast<double>(), n += points[j].n.template cast<double>(), used[j] = 1;
    c /= double(members.size());
    n.normalize();
    Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
    for (std::size_t j : members) {
      Eigen::Vector3d d = points[j].p.template cast<double>() - c;
      d -= n * n.dot(d);
      cov += d * d.transpose();
    }
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov / double(members.size()));
    patch.centroid = c, patch.normal = n;
    patch.axis1 = eig.eigenvectors().col(2);
    patch.axis2 = n.cross(patch.axis1).normalized();
    patch.extent1 = std::sqrt(std::max(0.0, eig.eigenvalues()(2)));
    patch.extent2 = std::sqrt(std::max(0.0, eig.eigenvalues()(1)));
    patch.count = int(members.size());
    patches.push_back(patch);
  }
  std::sort(patches.begin(), patches.end(), [](const auto& a, const auto& b) { return a.count > b.count; });
  if (patches.size() > max_patches) patches.resize(max_patches);
  return patches;
}

struct Candidate {
  SE3d X_CO;
  double votes = 0;
  PoseVerification check;
};

// Smallest-eigenvalue direction of the neighbourhood's covariance, facing the camera.
bool pcaNormal(const Eigen::Matrix3Xf& neighbours, int count, const Eigen::Vector3f& p,
               Eigen::Vector3f& normal) {
  if (count < 5) return false;
  const Eigen::Vector3f mean = neighbours.leftCols(count).rowwise().mean();
  const Eigen::Matrix3Xf centred = neighbours.leftCols(count).colwise() - mean;
  const Eigen::Matrix3f cov = centred * centred.transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3f> eig;
  eig.computeDirect(cov);
  normal = eig.eigenvectors().col(0);
  // A line-like neighbourhood (two small eigenvalues) has no reliable normal.
  if (!(eig.eigenvalues()(1) > 4 * eig.eigenvalues()(0)) || !normal.allFinite()) return false;
  if (normal.dot(p) > 0) normal = -normal;
  return true;
}

}  // namespace

struct PpfLocalizer::Impl {
  struct Object {
    int obj_id;
    std::shared_ptr<const PpfModel> model;
    std::shared_ptr<const ViewModel> view_model;
    std::vector<Eigen::Matrix3f> model_frames;  // alignToX of each model normal
    int tracker_index = -1;
    std::vector<PlanarPatch> faces;  // the model's large flat faces (for views that show one plane)
  };

  PinholeCamerad camera;
  PpfLocalizerConfig config;
  std::vector<Object> objects;
  Tracker tracker;
  PpfTiming timing;
  std::vector<ScenePoint> scene;
  std::vector<float> accumulator;

  Impl(const PinholeCamerad& cam, const PpfLocalizerConfig& c)
      : camera(cam), config(c), tracker(cam, c.tracker) {}

  const Object& object(int obj_id) const {
    for (const auto& o : objects)
      if (o.obj_id == obj_id) return o;
    throw InvalidArgument(detail::concat("PpfLocalizer: object ", obj_id, " was not added"));
  }

  static float depthAt(const cv::Mat& depth, int u, int v) {
    if (u < 0 || v < 0 || u >= depth.cols || v >= depth.rows) return 0.f;
    const float z = depth.at<float>(v, u);
    return std::isfinite(z) && z > 0 ? z : 0.f;
  }

  void preprocess(const cv::Mat& depth, double step) {
    scene.clear();
    const float max_depth = float(config.max_depth);
    // Back-project every pixel on a grid about half a voxel apart at the median depth.
    std::vector<float> valid;
    for (int v = 0; v < depth.rows; v += 8)
      for (int u = 0; u < depth.cols; u += 8)
        if (const float z = depthAt(depth, u, v); z > 0 && z < max_depth) valid.push_back(z);
    if (valid.empty()) return;
    std::nth_element(valid.begin(), valid.begin() + std::ptrdiff_t(valid.size() / 2), valid.end());
    const float median = valid[valid.size() / 2];
    const int stride = std::clamp(int(camera.fx() * step / (2.0 * double(median))), 1, 8);
    struct Pixel {
      std::int64_t voxel;
      int u, v;
      Eigen::Vector3f p;
    };
    std::vector<Pixel> pixels;
    pixels.reserve(std::size_t(depth.rows / stride + 1) * std::size_t(depth.cols / stride + 1));
    const float inv_step = float(1.0 / step);
    for (int v = 0; v < depth.rows; v += stride)
      for (int u = 0; u < depth.cols; u += stride) {
        const float z = depthAt(depth, u, v);
        if (z <= 0 || z >= max_depth) continue;
        const Eigen::Vector3f p = camera.unproject(Eigen::Vector2d(u, v), z).cast<float>();
        const Eigen::Vector3i c = (p * inv_step).array().floor().cast<int>() + (1 << 19);
        pixels.push_back({(std::int64_t(c.x()) << 40) | (std::int64_t(c.y()) << 20) | c.z(), u, v, p});
      }
    std::sort(pixels.begin(), pixels.end(), [](const Pixel& a, const Pixel& b) { return a.voxel < b.voxel; });
    Eigen::Matrix3Xf neighbours(3, 49);
    for (std::size_t i = 0; i < pixels.size();) {
      std::size_t j = i;
      Eigen::Vector3f sum = Eigen::Vector3f::Zero();
      while (j < pixels.size() && pixels[j].voxel == pixels[i].voxel) sum += pixels[j++].p;
      const Eigen::Vector3f p = sum / float(j - i);
      // Normal from a 7 x 7 pixel neighbourhood of the voxel's middle pixel spanning normal_radius.
      const Pixel& centre = pixels[(i + j) / 2];
      const float z = centre.p.z();
      const int spacing = std::max(1, int(camera.fx() * config.normal_radius / double(z) / 3.0));
      int count = 0;
      for (int dv = -3; dv <= 3; ++dv)
        for (int du = -3; du <= 3; ++du) {
          const int u = centre.u + du * spacing, v = centre.v + dv * spacing;
          const float zn = depthAt(depth, u, v);
          if (zn <= 0 || double(std::abs(zn - z)) > 2 * config.normal_radius) continue;
          neighbours.col(count++) = camera.unproject(Eigen::Vector2d(u, v), zn).cast<float>();
        }
      Eigen::Vector3f normal;
      if (pcaNormal(neighbours, count, p, normal)) scene.push_back({p, normal});
      i = j;
    }
    if (config.remove_support_plane) removeSupportPlane();
  }

  void removeSupportPlane() {
    const std::size_t n = scene.size();
    if (n < 50) return;
    std::mt19937 rng(7);
    std::uniform_int_distribution<std::size_t> pick(0, n - 1);
    const float threshold = float(config.plane_distance);
    std::size_t best_count = 0;
    Eigen::Vector3f best_normal = Eigen::Vector3f::Zero();
    float best_offset = 0;
    for (int it = 0; it < config.plane_iterations; ++it) {
      const Eigen::Vector3f &a = scene[pick(rng)].p, &b = scene[pick(rng)].p, &c = scene[pick(rng)].p;
      Eigen::Vector3f normal = (b - a).cross(c - a);
      if (normal.norm() < 1e-9f) continue;
      normal.normalize();
      const float offset = normal.dot(a);
      std::size_t count = 0;
      for (const auto& s : scene)
        count += std::abs(normal.dot(s.p) - offset) < threshold && std::abs(normal.dot(s.n)) > 0.9f;
      if (count > best_count) best_count = count, best_normal = normal, best_offset = offset;
    }
    if (double(best_count) < config.plane_min_fraction * double(n)) return;
    // Orient the plane towards the camera (the origin): drop the plane and everything behind it.
    if (best_offset > 0) best_normal = -best_normal, best_offset = -best_offset;
    std::erase_if(scene, [&](const ScenePoint& s) { return best_normal.dot(s.p) - best_offset < threshold; });
  }

  // Votes of every reference point for (model point, alpha); returns the best poses.
  // The scene cloud at an object's own step (voxel means of the finer base cloud).
  std::vector<ScenePoint> resample(double step) const {
    struct Keyed {
      std::int64_t voxel;
      std::uint32_t index;
    };
    std::vector<Keyed> keyed;
    keyed.reserve(scene.size());
    const float inv = float(1.0 / step);
    for (std::size_t i = 0; i < scene.size(); ++i) {
      const Eigen::Vector3i c = (scene[i].p * inv).array().floor().cast<int>() + (1 << 19);
      keyed.push_back({(std::int64_t(c.x()) << 40) | (std::int64_t(c.y()) << 20) | c.z(), std::uint32_t(i)});
    }
    std::sort(keyed.begin(), keyed.end(), [](const Keyed& a, const Keyed& b) {
      return a.voxel != b.voxel ? a.voxel < b.voxel : a.index < b.index;
    });
    std::vector<ScenePoint> out;
    for (std::size_t i = 0; i < keyed.size();) {
      std::size_t j = i;
      Eigen::Vector3f p = Eigen::Vector3f::Zero(), n = Eigen::Vector3f::Zero();
      while (j < keyed.size() && keyed[j].voxel == keyed[i].voxel)
        p += scene[keyed[j].index].p, n += scene[keyed[j++].index].n;
      if (n.norm() > 1e-3f) out.push_back({p / float(j - i), n.normalized()});
      i = j;
    }
    return out;
  }

  std::vector<Hypothesis> vote(const Object& object, const std::vector<ScenePoint>& cloud) {
    const PpfModel& model = *object.model;
    const int alpha_bins = model.config().angle_bins;
    const float alpha_scale = float(alpha_bins) / (2 * kPi);
    const auto model_points = std::size_t(model.points().cols());
    accumulator.assign(model_points * std::size_t(alpha_bins), 0.f);
    const float max_distance2 = float(model.diameter() * model.diameter());
    std::vector<Hypothesis> hypotheses;
    const int stride = std::max(1, config.reference_stride);
    for (std::size_t r = 0; r < cloud.size(); r += std::size_t(stride)) {
      const ScenePoint& ref = cloud[r];
      const Eigen::Matrix3f R_s = ppf_detail::alignToX(ref.n);
      std::fill(accumulator.begin(), accumulator.end(), 0.f);
      for (std::size_t j = 0; j < cloud.size(); ++j) {
        if (j == r || (cloud[j].p - ref.p).squaredNorm() > max_distance2) continue;
        const int key = model.featureKey(ref.p, ref.n, cloud[j].p, cloud[j].n);
        if (key < 0) continue;
        const float alpha_s = ppf_detail::pairAngle(ref.p, R_s, cloud[j].p);
        for (const auto* e = model.entriesBegin(key); e != model.entriesEnd(key); ++e) {
          float a = (alpha_s - e->alpha) * alpha_scale;  // in (-bins, bins)
          if (a < 0) a += float(alpha_bins);
          const int bin = std::min(alpha_bins - 1, int(a));
          accumulator[std::size_t(e->point) * std::size_t(alpha_bins) + std::size_t(bin)] += 1.f;
        }
      }
      // Peaks with their neighbouring alpha bins (Vidal's neighbour voting, done at read-out).
      float best = 0;
      std::vector<std::pair<float, std::size_t>> peaks;
      for (std::size_t m = 0; m < model_points; ++m) {
        const float* row = accumulator.data() + m * std::size_t(alpha_bins);
        for (int b = 0; b < alpha_bins; ++b) {
          if (row[b] == 0) continue;
          const float v =
              row[b] + 0.5f * (row[(b + 1) % alpha_bins] + row[(b + alpha_bins - 1) % alpha_bins]);
          if (v >= float(config.peak_fraction) * best) {
            peaks.push_back({v, m * std::size_t(alpha_bins) + std::size_t(b)});
            best = std::max(best, v);
          }
        }
      }
      std::sort(peaks.begin(), peaks.end(), [](const auto& x, const auto& y) { return x.first > y.first; });
      for (std::size_t k = 0; k < peaks.size() && int(k) < config.peaks_per_reference &&
                              peaks[k].first >= float(config.peak_fraction) * best;
           ++k) {
        const std::size_t m = peaks[k].second / std::size_t(alpha_bins);
        const int bin = int(peaks[k].second % std::size_t(alpha_bins));
        const float alpha = (float(bin) + 0.5f) / alpha_scale;
        hypotheses.push_back({ppf_detail::poseFromVote(model.points().col(Eigen::Index(m)),
                                                       object.model_frames[m], ref.p, R_s, alpha),
                              peaks[k].first});
      }
    }
    return hypotheses;
  }

  // Greedy clustering in SE(3), heaviest first; each cluster's pose is its vote-weighted mean.
  // Symmetric poses of a symmetric shape are one placement: map each hypothesis to the variant whose
  // rotation is closest to the identity, so that their votes meet in one cluster.
  static void canonicalize(std::vector<Hypothesis>& hypotheses, const std::vector<SE3d>& symmetries) {
    if (symmetries.size() < 2) return;
    for (auto& h : hypotheses) {
      const Eigen::Matrix3d& R = h.X_CO.rotationMatrix();
      std::size_t best = 0;
      double best_trace = -4;
      for (std::size_t k = 0; k < symmetries.size(); ++k) {
        const double trace = (R * symmetries[k].rotationMatrix()).trace();
        if (trace > best_trace) best_trace = trace, best = k;
      }
      if (best) h.X_CO = h.X_CO * symmetries[best];
    }
  }

  std::vector<Candidate> cluster(std::vector<Hypothesis>& hypotheses, double diameter) const {
    std::sort(hypotheses.begin(), hypotheses.end(),
              [](const auto& a, const auto& b) { return a.votes > b.votes; });
    struct Cluster {
      SE3d seed;
      Eigen::Vector3d t_sum = Eigen::Vector3d::Zero();
      Eigen::Vector4d q_sum = Eigen::Vector4d::Zero();
      double votes = 0;
    };
    std::vector<Cluster> clusters;
    const double max_t2 = std::pow(config.cluster_translation * diameter, 2);
    const double min_trace = 1 + 2 * std::cos(config.cluster_rotation);
    for (const auto& h : hypotheses) {
      Cluster* home = nullptr;
      for (auto& c : clusters) {
        if ((c.seed.translation() - h.X_CO.translation()).squaredNorm() > max_t2) continue;
        if ((c.seed.rotationMatrix().transpose() * h.X_CO.rotationMatrix()).trace() < min_trace) continue;
        home = &c;
        break;
      }
      if (!home) home = &clusters.emplace_back(Cluster{h.X_CO});
      Eigen::Quaterniond q = h.X_CO.quaternion();
      if (q.coeffs().dot(home->seed.quaternion().coeffs()) < 0) q.coeffs() = -q.coeffs();
      home->t_sum += h.votes * h.X_CO.translation();
      home->q_sum += h.votes * q.coeffs();
      home->votes += double(h.votes);
    }
    std::vector<Candidate> candidates;
    for (const auto& c : clusters) {
      Eigen::Quaterniond q;
      q.coeffs() = c.q_sum / c.q_sum.norm();  // normalised: a proper rotation, not an average of matrices
      candidates.push_back({SE3d::fromQuaternion(q, c.t_sum / c.votes), c.votes, {}});
    }
    std::sort(candidates.begin(), candidates.end(),
              [](const auto& a, const auto& b) { return a.votes > b.votes; });
    return candidates;
  }

  const SparseView& viewFor(const Object& object, const SE3d& X_CO) const {
    const Eigen::Vector3d camera_O = -(X_CO.rotationMatrix().transpose() * X_CO.translation());
    return object.view_model->views()[object.view_model->closestView(camera_O.normalized())];
  }

  // Point-to-plane ICP against the measured depth, associating each visible model point with the
  // measurement at its pixel (projective association); the window shrinks to a third.
  SE3d icp(const Object& object, SE3d X_CO, const cv::Mat& depth) const {
    for (int it = 0; it < config.icp_iterations; ++it) {
      const double window = config.icp_distance *
                            (1.0 - (2.0 / 3.0) * double(it) / double(std::max(1, config.icp_iterations - 1)));
      const SparseView& view = viewFor(object, X_CO);
      Eigen::Matrix<double, 6, 6> H = Eigen::Matrix<double, 6, 6>::Zero();
      Eigen::Matrix<double, 6, 1> g = Eigen::Matrix<double, 6, 1>::Zero();
      int used = 0;
      for (const auto& s : view.surface) {
        const Eigen::Vector3d p_C = X_CO * s.p_O.cast<double>();
        Eigen::Vector2d pixel;
        if (!camera.tryProject(p_C, pixel, 0.05) || !camera.isInImage(pixel)) continue;
        const float z = depthAt(depth, int(std::lround(pixel.x())), int(std::lround(pixel.y())));
        if (z <= 0 || std::abs(double(z) - p_C.z()) > window) continue;
        const Eigen::Vector3d q_C = camera.unproject(pixel, z);
        Eigen::Matrix<double, 6, 1> J;
        const double r = tracker_detail::pointToPlaneResidual(X_CO, s.p_O.cast<double>(),
                                                              s.normal_O.cast<double>(), q_C, &J);
        H += J * J.transpose();
        g += J * r;
        ++used;
      }
      if (used < 12) break;
      H.diagonal().array() += 1e-6 * double(used);
      const Eigen::Matrix<double, 6, 1> step = -H.ldlt().solve(g);
      if (!step.allFinite()) break;
      X_CO = X_CO * SE3d::exp(step);
      if (step.norm() < 1e-5) break;
    }
    return X_CO;
  }

  double colorAgreement(const Object& object, const SE3d& X_CO, const RgbdFrame& frame,
                        std::size_t stride = 1) const {
    return ppf_detail::colorAgreement(*object.model, camera, X_CO, frame, config.inlier_distance, stride);
  }

  // The shape symmetry of X_CO whose colours agree best (a geometric match cannot tell them apart).
  SE3d bestSymmetry(const Object& object, const SE3d& X_CO, const RgbdFrame& frame) const {
    const auto& symmetries = object.model->shapeSymmetries();
    if (symmetries.size() < 2 || !object.model->textured() || frame.color.empty()) return X_CO;
    SE3d best = X_CO;
    // A fifth of the colour points ranks the symmetries; the score then uses all.
    double best_agreement = colorAgreement(object, X_CO, frame, 5);
    for (std::size_t k = 1; k < symmetries.size(); ++k) {
      const SE3d candidate = X_CO * symmetries[k];
      const double agreement = colorAgreement(object, candidate, frame, 5);
      if (agreement > best_agreement) best_agreement = agreement, best = candidate;
    }
    return best;
  }

  PoseVerification check(const Object& object, const SE3d& X_CO, const RgbdFrame& frame,
                         bool with_color = true) const {
    const cv::Mat& depth = frame.depth;
    PoseVerification result;
    if (!X_CO.allFinite() || X_CO.translation().z() <= 0.05) return result;
    const SparseView& view = viewFor(object, X_CO);
    const double tau = config.inlier_distance;
    int support = 0, violation = 0, missing = 0, total = 0;
    for (const auto& s : view.surface) {
      ++total;
      const Eigen::Vector3d p_C = X_CO * s.p_O.cast<double>();
      Eigen::Vector2d pixel;
      if (!camera.tryProject(p_C, pixel, 0.05) || !camera.isInImage(pixel)) continue;
      const float z = depthAt(depth, int(std::lround(pixel.x())), int(std::lround(pixel.y())));
      if (z <= 0)
        ++missing;
      else if (double(z) < p_C.z() - tau)
        continue;  // occluded
      else if (double(z) <= p_C.z() + tau)
        ++support;
      else
        ++violation;  // the sensor sees through where the object would be
    }
    // Silhouette: just outside the projected contour the surface must not continue at the object's depth.
    int edge_good = 0, edge_bad = 0;
    for (const auto& c : view.contour) {
      const Eigen::Vector3d p_C = X_CO * c.p_O.cast<double>();
      const Eigen::Vector3d q_C = p_C + 0.005 * (X_CO.rotationMatrix() * c.normal_O.cast<double>());
      Eigen::Vector2d pixel, outward;
      if (!camera.tryProject(p_C, pixel, 0.05) || !camera.tryProject(q_C, outward, 0.05)) continue;
      Eigen::Vector2d direction = outward - pixel;
      if (direction.norm() < 1e-9) continue;
      direction.normalize();
      const Eigen::Vector2d out = pixel + 4.0 * direction;
      if (!camera.isInImage(out) || !camera.isInImage(pixel)) continue;
      const float z = depthAt(depth, int(std::lround(out.x())), int(std::lround(out.y())));
      if (z > 0 && double(z) < p_C.z() - tau) continue;  // an occluder: says nothing
      if (z > 0 && std::abs(double(z) - p_C.z()) <= 0.5 * tau)
        ++edge_bad;
      else
        ++edge_good;
    }
    const int seen = support + violation + missing;
    result.visible_fraction = total ? double(seen) / double(total) : 0.0;
    result.depth_agreement =
        seen ? double(support) / (double(support + violation) + 0.5 * double(missing)) : 0.0;
    result.depth_agreement = std::min(1.0, result.depth_agreement);
    result.edge_agreement = edge_good + edge_bad ? double(edge_good) / double(edge_good + edge_bad) : 0.0;
    if (result.visible_fraction < config.min_visible_fraction) return result;
    result.color_agreement = with_color ? colorAgreement(object, X_CO, frame) : 1.0;
    result.score = result.depth_agreement * std::sqrt(result.edge_agreement) *
                   std::min(1.0, result.visible_fraction / 0.3) *
                   std::min(1.0, std::max(0.0, result.color_agreement) / 0.75);
    return result;
  }

  // The object's hints as a filter on scene points: near a hinted pose's centre or in a hinted box.
  std::vector<ScenePoint> withinHints(const Object& object, const std::vector<ScenePoint>& cloud,
                                      const std::vector<LocalizerHint>& hints) const {
    std::vector<ScenePoint> kept;
    const double radius = config.roi_radius * object.model->diameter();
    for (const auto& p : cloud) {
      const Eigen::Vector3d q = p.p.cast<double>();
      Eigen::Vector2d pixel;
      const bool projected = camera.tryProject(q, pixel, 0.05);
      for (const auto& h : hints) {
        if (h.obj_id != object.obj_id) continue;
        if (h.X_CO && h.X_CO->allFinite() && (q - h.X_CO->translation()).norm() < radius) {
          kept.push_back(p);
          break;
        }
        if (h.box && projected) {
          const auto& b = *h.box;
          const double margin = 0.1 * std::max(b[2], b[3]);
          if (pixel.x() >= b[0] - margin && pixel.x() <= b[0] + b[2] + margin && pixel.y() >= b[1] - margin &&
              pixel.y() <= b[1] + b[3] + margin) {
            kept.push_back(p);
            break;
          }
        }
      }
    }
    return kept;
  }

  std::vector<Detection> detect(const RgbdFrame& frame, const std::vector<LocalizerHint>& hints = {}) {
    const auto start = Clock::now();
    timing = {};
    checkFrame(frame, camera, false, true, "PpfLocalizer: frame");
    std::vector<Detection> detections;
    if (objects.empty()) return detections;
    double step = config.scene_sampling_step;
    if (step <= 0) {
      step = 1e9;
      for (const auto& o : objects) step = std::min(step, o.model->distanceStep());
    }
    preprocess(frame.depth, step);
    timing.scene_points = int(scene.size());
    timing.reference_points = int((scene.size() + std::size_t(std::max(1, config.reference_stride)) - 1) /
                                  std::size_t(std::max(1, config.reference_stride)));
    timing.preprocess_ms = msSince(start);
    if (scene.size() < 10) return (timing.total_ms = msSince(start)), detections;

    for (const auto& object : objects) {
      auto t0 = Clock::now();
      const double object_step =
          std::max(step, config.scene_sampling_step > 0 ? 0.0 : object.model->distanceStep());
      const bool hinted = std::any_of(hints.begin(), hints.end(), [&](const LocalizerHint& h) {
        return h.obj_id == object.obj_id && ((h.X_CO && h.X_CO->allFinite()) || h.box);
      });
      std::vector<ScenePoint> cloud = object_step > step * 1.2 ? resample(object_step) : scene;
      if (hinted) cloud = withinHints(object, cloud, hints);
      auto hypotheses = vote(object, cloud);
      timing.vote_ms += msSince(t0);
      t0 = Clock::now();
      canonicalize(hypotheses, object.model->shapeSymmetries());
      auto candidates = cluster(hypotheses, object.model->diameter());
      // Each instance looked for gets its own share of clusters and colour checks.
      const int share = std::clamp(config.max_instances, 1, 4);
      if (candidates.size() > std::size_t(std::max(1, config.verified_clusters * share)))
        candidates.resize(std::size_t(std::max(1, config.verified_clusters * share)));
      // A view that shows one flat face gives point pairs nothing to go on: also lay each of the
      // model's large faces onto each large scene patch (four turns about the normal).
      if (!object.faces.empty()) {
        const double step_o = object.model->distanceStep();
        for (const auto& patch : planarPatches(cloud, 0.5 * step_o, object.model->diameter(), 8, 3)) {
          for (const auto& face : object.faces) {
            // The whole face in view, no more and no less (a partly seen face has other faces beside it).
            if (std::abs(patch.extent1 - face.extent1) > 0.25 * face.extent1 + 0.5 * step_o ||
                std::abs(patch.extent2 - face.extent2) > 0.25 * face.extent2 + 0.5 * step_o)
              continue;
            for (int turn = 0; turn < 4; ++turn) {
              const double angle = turn * std::numbers::pi / 2;
              const Eigen::Vector3d s1 = std::cos(angle) * patch.axis1 + std::sin(angle) * patch.axis2;
              const Eigen::Vector3d s2 = patch.normal.cross(s1);
              Eigen::Matrix3d S, F;
              S << s1, s2, patch.normal;
              F << face.axis1, face.normal.cross(face.axis1), face.normal;
              const SO3d R = SO3d::projectFromMatrix(S * F.transpose());
              candidates.push_back({SE3d(R, patch.centroid - R.matrix() * face.centroid), 0.0, {}});
            }
          }
        }
      }
      // A hinted pose is a candidate too (verified like the clusters).
      for (const auto& h : hints)
        if (h.obj_id == object.obj_id && h.X_CO && h.X_CO->allFinite() && h.X_CO->translation().z() > 0.05)
          candidates.insert(candidates.begin(), Candidate{*h.X_CO, 0.0, {}});
      timing.cluster_ms += msSince(t0);
      t0 = Clock::now();
      // Geometry first (ICP, depth and silhouette) for every cluster, then colour and the choice among
      // shape symmetries for the best few.
      auto by_score = [](const auto& a, const auto& b) { return a.check.score > b.check.score; };
      for (auto& c : candidates) {
        if (config.time_budget_ms > 0 && msSince(start) > config.time_budget_ms) {
          c.check = {};
          continue;
        }
        c.X_CO = icp(object, c.X_CO, frame.depth);
        c.check = check(object, c.X_CO, frame, false);
      }
      std::sort(candidates.begin(), candidates.end(), by_score);
      // A few orientations per placement: more would crowd out other instances and look-alikes;
      // fewer would lose the orientation only colour can tell.
      std::vector<Candidate> distinct;
      const double nms = config.nms_distance * object.model->diameter();
      for (const auto& c : candidates) {
        if (int(distinct.size()) >= std::max(1, config.color_candidates * share)) break;
        const auto same_place = std::count_if(distinct.begin(), distinct.end(), [&](const Candidate& d) {
          return (d.X_CO.translation() - c.X_CO.translation()).norm() < nms;
        });
        if (same_place < config.orientations_per_placement) distinct.push_back(c);
      }
      for (auto& c : distinct) {
        c.X_CO = bestSymmetry(object, c.X_CO, frame);
        c.check = check(object, c.X_CO, frame, true);
      }
      candidates = std::move(distinct);
      std::sort(candidates.begin(), candidates.end(), by_score);
      timing.verify_ms += msSince(t0);
      // Non-maximum suppression among instances of this object.
      std::vector<Candidate> accepted;
      for (const auto& c : candidates) {
        if (int(accepted.size()) >= config.max_instances || c.check.score < config.min_score) break;
        const bool duplicate = std::any_of(accepted.begin(), accepted.end(), [&](const Candidate& a) {
          return (a.X_CO.translation() - c.X_CO.translation()).norm() <
                 config.nms_distance * object.model->diameter();
        });
        if (!duplicate) accepted.push_back(c);
      }
      t0 = Clock::now();
      for (auto& a : accepted) {
        if (config.tracker_refinement) refineWithTracker(object, frame, a);
        detections.push_back({object.obj_id, a.X_CO, a.check.score});
      }
      timing.refine_ms += msSince(t0);
    }
    timing.total_ms = msSince(start);
    return detections;
  }

  // A few tracker iterations on the same frame; kept only if the verification does not get worse.
  void refineWithTracker(const Object& object, const RgbdFrame& frame, Candidate& candidate) {
    const bool color = !frame.color.empty();
    if (!color && !config.tracker.depth.enabled) return;
    for (int i = 0; i < tracker.objectCount(); ++i) tracker.setActive(i, i == object.tracker_index);
    try {
      tracker.initialize(object.tracker_index, candidate.X_CO, frame);
      tracker.track(frame);
      const SE3d refined = tracker.poses()[std::size_t(object.tracker_index)].X_CO;
      const PoseVerification again = check(object, refined, frame);
      if (again.score >= candidate.check.score - 0.02) candidate.X_CO = refined, candidate.check = again;
    } catch (const InvalidArgument&) {
      // A frame without colour for a tracker that needs it: keep the ICP pose.
    }
  }
};

PpfLocalizer::PpfLocalizer(const PinholeCamerad& camera, const PpfLocalizerConfig& config)
    : impl_(std::make_unique<Impl>(camera, config)) {
  require(config.reference_stride >= 1, "PpfLocalizerConfig.reference_stride must be >= 1");
  require(config.max_depth > 0 && config.inlier_distance > 0 && config.icp_distance > 0,
          "PpfLocalizerConfig: max_depth, inlier_distance and icp_distance must be > 0");
}
PpfLocalizer::~PpfLocalizer() = default;
PpfLocalizer::PpfLocalizer(PpfLocalizer&&) noexcept = default;
PpfLocalizer& PpfLocalizer::operator=(PpfLocalizer&&) noexcept = default;

void PpfLocalizer::addObject(int obj_id, std::shared_ptr<const PpfModel> model,
                             std::shared_ptr<const ViewModel> view_model) {
  require(model && view_model, "PpfLocalizer::addObject: object ", obj_id,
          " needs a PPF model and a view model");
  require(!view_model->views().empty(), "PpfLocalizer::addObject: the view model of object ", obj_id,
          " is empty");
  for (const auto& o : impl_->objects)
    require(o.obj_id != obj_id, "PpfLocalizer::addObject: object ", obj_id, " added twice");
  Impl::Object object{obj_id, std::move(model), view_model, {}, -1, {}};
  for (Eigen::Index i = 0; i < object.model->normals().cols(); ++i)
    object.model_frames.push_back(ppf_detail::alignToX(object.model->normals().col(i)));
  struct Point {
    Eigen::Vector3f p, n;
  };
  std::vector<Point> points;
  for (Eigen::Index i = 0; i < object.model->points().cols(); ++i)
    points.push_back({object.model->points().col(i), object.model->normals().col(i)});
  object.faces = planarPatches(points, 0.5 * object.model->distanceStep(), object.model->diameter(), 12, 8);
  object.tracker_index = impl_->tracker.addObject(std::to_string(obj_id), std::move(view_model));
  impl_->objects.push_back(std::move(object));
}

int PpfLocalizer::objectCount() const { return int(impl_->objects.size()); }

std::vector<Detection> PpfLocalizer::detect(const RgbdFrame& frame) { return impl_->detect(frame); }
std::vector<Detection> PpfLocalizer::detect(const RgbdFrame& frame, const std::vector<LocalizerHint>& hints) {
  return impl_->detect(frame, hints);
}

std::vector<Detection> PpfLocalizer::localize(const LocalizerInput& input) {
  require(input.frame != nullptr, "PpfLocalizer::localize: no frame");
  return impl_->detect(*input.frame);
}

PoseVerification PpfLocalizer::verify(int obj_id, const SE3d& X_CO, const RgbdFrame& frame) const {
  checkFrame(frame, impl_->camera, false, true, "PpfLocalizer::verify: frame");
  return impl_->check(impl_->object(obj_id), X_CO, frame);
}

const PpfTiming& PpfLocalizer::timing() const { return impl_->timing; }
const PpfLocalizerConfig& PpfLocalizer::config() const { return impl_->config; }

}  // namespace poseservo
