// The PPF model: surface samples, quantised point pair features, colour points, shape symmetries,
// and its disk cache.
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
#include "ppf_localizer_impl.hpp"

namespace poseservo {

namespace {
constexpr char kMagic[4] = {'P', 'S', 'P', 'F'};
// 2: angles in 1/65536 turns; 3: by fastAtan2; 4: colour footprint; 5: near flips
constexpr std::uint32_t kVersion = 5;

}  // namespace

void readConfig(ConfigMap& map, PpfModelConfig& c) {
  map.field("sampling_step", c.sampling_step)
      .field("angle_bins", c.angle_bins)
      .field("normal_cluster_angle", c.normal_cluster_angle)
      .field("surface_samples", c.surface_samples)
      .field("max_bucket", c.max_bucket)
      .field("color_points", c.color_points)
      .field("color_footprint", c.color_footprint)
      .field("symmetry_tolerance", c.symmetry_tolerance)
      .field("flip_tolerance", c.flip_tolerance)
      .field("flip_misses", c.flip_misses)
      .field("seed", c.seed);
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

SE3d poseFromVote(const Eigen::Vector3f& m, const Eigen::Matrix3f& R_m, const Eigen::Vector3f& s,
                  const Eigen::Matrix3f& R_s, float alpha) {
  // s_j = s + R_s^T Rx(alpha) R_m (m_j - m): the model pair turned onto the scene pair.
  const Eigen::Matrix3d R =
      (R_s.transpose() * Eigen::AngleAxisf(alpha, Eigen::Vector3f::UnitX()).toRotationMatrix() * R_m)
          .cast<double>();
  // A product of three float rotations: orthogonal to ~1e-7, so a unit quaternion of it is its
  // projection onto SO(3) to that precision (an SVD per hypothesis was ~1 % of a frame).
  const SO3d rotation = SO3d::fromQuaternion(Eigen::Quaterniond(R));
  return SE3d(rotation, s.cast<double>() - rotation.matrix() * m.cast<double>());
}

namespace {
// The principal axes of a point set and a test of whether a rigid map carries it onto itself.
class SurfaceMatcher {
 public:
  SurfaceMatcher(const std::vector<Eigen::Vector3f>& points, float tolerance)
      : points_(points), tolerance_(tolerance) {
    centroid_ = Eigen::Vector3d::Zero();
    for (const auto& p : points) centroid_ += p.cast<double>();
    centroid_ /= double(points.size());
    Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
    for (const auto& p : points)
      cov += (p.cast<double>() - centroid_) * (p.cast<double>() - centroid_).transpose();
    axes_ = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(cov).eigenvectors();
    for (std::size_t i = 0; i < points.size(); ++i) grid_.push_back({cellKey(points[i]), std::uint32_t(i)});
    std::sort(grid_.begin(), grid_.end());
  }
  /// Principal axis `axis` (0-2), unit length.
  Eigen::Vector3d axis(int axis) const { return axes_.col(axis); }
  /// The rotation R about the centroid.
  SE3d about(const Eigen::Matrix3d& R) const {
    return SE3d(SO3d::projectFromMatrix(R), centroid_ - R * centroid_);
  }
  /// Whether S carries all but `miss_fraction` of (a spread subset of about 500) points to within
  /// the tolerance of another point. It gives up once the misses exceed that fraction of the
  /// points tested so far by more than two.
  bool maps(const SE3d& S, double miss_fraction) const {
    const Eigen::Matrix3f R = S.rotationMatrix().cast<float>();
    const Eigen::Vector3f t = S.translation().cast<float>();
    const std::size_t stride = std::max<std::size_t>(1, points_.size() / 500);
    std::size_t misses = 0, tested = 0;
    for (std::size_t i = 0; i < points_.size(); i += stride, ++tested)
      if (!hasNeighbour(R * points_[i] + t) && ++misses > std::size_t(miss_fraction * double(tested)) + 2)
        return false;
    return misses <= std::size_t(miss_fraction * double(tested));
  }

 private:
  // A hash grid of cell = tolerance: a neighbour within tolerance lies in one of the 27 cells around.
  std::int64_t cellKey(const Eigen::Vector3f& p) const {
    const Eigen::Vector3i c = (p / tolerance_).array().floor().cast<int>() + (1 << 19);
    return (std::int64_t(c.x()) << 40) | (std::int64_t(c.y()) << 20) | std::int64_t(c.z());
  }
  bool hasNeighbour(const Eigen::Vector3f& q) const {
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dz = -1; dz <= 1; ++dz) {
          const std::int64_t key = cellKey(q + tolerance_ * Eigen::Vector3f(float(dx), float(dy), float(dz)));
          auto it = std::lower_bound(grid_.begin(), grid_.end(), std::make_pair(key, std::uint32_t(0)));
          for (; it != grid_.end() && it->first == key; ++it)
            if ((points_[it->second] - q).squaredNorm() <= tolerance_ * tolerance_) return true;
        }
    return false;
  }
  const std::vector<Eigen::Vector3f>& points_;
  float tolerance_;
  Eigen::Vector3d centroid_;
  Eigen::Matrix3d axes_;
  std::vector<std::pair<std::int64_t, std::uint32_t>> grid_;
};

bool sameRotation(const SE3d& a, const SE3d& b, double angle) {
  return (a.rotationMatrix().transpose() * b.rotationMatrix()).trace() > 1 + 2 * std::cos(angle);
}
}  // namespace

std::vector<SE3d> shapeSymmetries(const std::vector<Eigen::Vector3f>& points, float tolerance) {
  std::vector<SE3d> group{SE3d()};
  if (points.size() < 10 || !(tolerance > 0)) return group;
  const SurfaceMatcher matcher(points, tolerance);
  std::vector<SE3d> generators;
  for (int axis = 0; axis < 3; ++axis)
    for (int k = 1; k < 36; ++k) {
      const SE3d S = matcher.about(
          Eigen::AngleAxisd(double(k) * std::numbers::pi / 18, matcher.axis(axis)).toRotationMatrix());
      if (matcher.maps(S, 0.02)) generators.push_back(S);
    }
  auto known = [&](const SE3d& S) {
    return std::any_of(group.begin(), group.end(), [&](const SE3d& G) { return sameRotation(G, S, 0.03); });
  };
  for (std::size_t i = 0; i < group.size() && group.size() < 144; ++i)
    for (const auto& g : generators) {
      const SE3d S = group[i] * g;
      if (!known(S) && group.size() < 144) group.push_back(S);
    }
  return group;
}

std::vector<SE3d> nearFlips(const std::vector<Eigen::Vector3f>& points, float tolerance, double miss_fraction,
                            const std::vector<SE3d>& symmetries) {
  std::vector<SE3d> flips;
  if (points.size() < 10 || !(tolerance > 0)) return flips;
  const SurfaceMatcher matcher(points, tolerance);
  for (int axis = 0; axis < 3; ++axis) {
    const SE3d F = matcher.about(Eigen::AngleAxisd(std::numbers::pi, matcher.axis(axis)).toRotationMatrix());
    const bool known = std::any_of(symmetries.begin(), symmetries.end(),
                                   [&](const SE3d& S) { return sameRotation(S, F, 0.03); });
    if (!known && matcher.maps(F, miss_fraction)) flips.push_back(F);
  }
  return flips;
}

}  // namespace ppf_detail

// ---------------------------------------------------------------------------------------------
// Model

std::uint64_t PpfModel::cacheKey(const TriangleMesh& mesh, const PpfModelConfig& c) {
  binary_cache::Fnv1a h;
  h.add(kVersion);
  h.add(c.sampling_step), h.add(c.angle_bins), h.add(c.normal_cluster_angle), h.add(c.surface_samples);
  h.add(c.max_bucket), h.add(c.color_points), h.add(c.color_footprint), h.add(c.symmetry_tolerance),
      h.add(c.flip_tolerance), h.add(c.flip_misses), h.add(c.seed);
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

namespace {

struct SurfaceSample {
  Eigen::Vector3f p, n, rgb;
  std::int64_t voxel;  ///< key of the voxel (edge `step`) it falls in
};

// Dense area-weighted surface samples with face normals and texture colours, in random order.
std::vector<SurfaceSample> sampleSurface(const TriangleMesh& mesh, const PpfModelConfig& c, double step) {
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
  const std::vector<cv::Mat> mips =
      mesh.hasTexture() ? texturePyramid(mesh.material.texture) : std::vector<cv::Mat>{};
  const std::vector<float> density = texelDensity(mesh);
  const float footprint_area = float(c.color_footprint * c.color_footprint);
  std::vector<SurfaceSample> samples;
  samples.reserve(std::size_t(c.surface_samples));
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
      const int level = mipLevel(density[std::size_t(face)], footprint_area, int(mips.size()));
      rgb = sampleTexture(mips[std::size_t(level)], uv.x(), uv.y());
    } else if (mesh.hasVertexColors()) {
      rgb = w0 * mesh.colors.col(i0) + w1 * mesh.colors.col(i1) + w2 * mesh.colors.col(i2);
    }
    const Eigen::Vector3i cell = ((p - lower) / float(step)).array().floor().cast<int>();
    samples.push_back({p, normal.normalized(), rgb,
                       (std::int64_t(cell.x()) << 40) | (std::int64_t(cell.y()) << 20) | cell.z()});
  }
  return samples;
}

// Whether the colour points vary enough (grey-level deviation > 0.04) for colour to tell poses apart.
bool variesInColour(const std::vector<PpfModel::ColorPoint>& points) {
  double sum = 0, sum2 = 0;
  for (const auto& cp : points) {
    const double grey = double(cp.rgb.mean());
    sum += grey, sum2 += grey * grey;
  }
  const double n = double(std::max<std::size_t>(1, points.size()));
  return std::sqrt(std::max(0.0, sum2 / n - (sum / n) * (sum / n))) > 0.04;
}

// Per voxel, one point per cluster of similar normals (Vidal: keeps both sides of thin parts and
// edges). `samples` sorted by voxel.
void subsampleByVoxel(const std::vector<SurfaceSample>& samples, double cluster_angle,
                      std::vector<Eigen::Vector3f>& points, std::vector<Eigen::Vector3f>& normals) {
  const float cos_cluster = std::cos(float(cluster_angle));
  struct Cluster {
    Eigen::Vector3f p_sum, n_sum, n_first;
    int count;
  };
  std::vector<Cluster> clusters;
  for (std::size_t i = 0; i < samples.size();) {
    std::size_t j = i;
    while (j < samples.size() && samples[j].voxel == samples[i].voxel) ++j;
    clusters.clear();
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
}

}  // namespace

PpfModel PpfModel::build(const TriangleMesh& mesh, const PpfModelConfig& c,
                         const ViewModel::CancelCheck& cancelled) {
  validateMesh(mesh, "PpfModel::build(" + mesh.name + ")");
  require(c.sampling_step > 0.005 && c.sampling_step <= 0.5,
          "PpfModelConfig.sampling_step must be in (0.005, 0.5], got ", c.sampling_step);
  require(c.angle_bins >= 4 && c.angle_bins <= 256, "PpfModelConfig.angle_bins must be in [4, 256], got ",
          c.angle_bins);
  require(c.surface_samples >= 100, "PpfModelConfig.surface_samples must be >= 100");
  require(c.color_footprint >= 0 && c.color_footprint <= 0.1,
          "PpfModelConfig.color_footprint must be in [0, 0.1] m, got ", c.color_footprint);
  require(c.flip_tolerance >= 0 && c.flip_tolerance <= 0.2,
          "PpfModelConfig.flip_tolerance must be in [0, 0.2] of the diameter, got ", c.flip_tolerance);
  require(c.flip_misses >= 0 && c.flip_misses <= 0.5, "PpfModelConfig.flip_misses must be in [0, 0.5], got ",
          c.flip_misses);
  PpfModel model;
  model.config_ = c;
  model.key_ = cacheKey(mesh, c);
  model.diameter_ = meshDiameter(mesh);
  model.prepareQuantizer();
  require(model.diameter_ > 0, "PpfModel::build(", mesh.name, "): the mesh has no extent");
  std::vector<SurfaceSample> samples = sampleSurface(mesh, c, model.distanceStep());
  // The first samples are a random subset: the colour points, and the points of the symmetry search.
  for (std::size_t i = 0; i < samples.size() && int(i) < c.color_points; ++i)
    model.color_points_.push_back({samples[i].p, samples[i].n, samples[i].rgb});
  model.textured_ = variesInColour(model.color_points_);
  std::vector<Eigen::Vector3f> all;
  for (const auto& sample : samples) all.push_back(sample.p);
  model.symmetries_ = ppf_detail::shapeSymmetries(all, float(c.symmetry_tolerance * model.diameter_));
  model.flips_ =
      ppf_detail::nearFlips(all, float(c.flip_tolerance * model.diameter_), c.flip_misses, model.symmetries_);
  std::stable_sort(samples.begin(), samples.end(),
                   [](const SurfaceSample& x, const SurfaceSample& y) { return x.voxel < y.voxel; });
  std::vector<Eigen::Vector3f> points, normals;
  subsampleByVoxel(samples, c.normal_cluster_angle, points, normals);
  require(points.size() >= 3 && points.size() < 65535, "PpfModel::build(", mesh.name, "): ", points.size(),
          " model points (need 3 to 65534; change sampling_step)");
  const auto n = Eigen::Index(points.size());
  model.points_.resize(3, n);
  model.normals_.resize(3, n);
  for (Eigen::Index i = 0; i < n; ++i)
    model.points_.col(i) = points[std::size_t(i)], model.normals_.col(i) = normals[std::size_t(i)];
  model.buildPairTable(points, normals, cancelled);
  return model;
}

// Hash table of all ordered pairs (compressed rows: offsets per feature key, then entries).
void PpfModel::buildPairTable(const std::vector<Eigen::Vector3f>& points,
                              const std::vector<Eigen::Vector3f>& normals,
                              const ViewModel::CancelCheck& cancelled) {
  const auto n = Eigen::Index(points.size());
  auto stopIfCancelled = [&](Eigen::Index i) {
    if (i % 64 == 0 && cancelled && cancelled())
      throw Cancelled(detail::concat("PpfModel::build: cancelled at model point ", i, " of ", n));
  };
  const int keys = distance_bins_ * angle_bins_ * angle_bins_ * angle_bins_;
  std::vector<int> pair_key(std::size_t(n * n), -1);
  table_offsets_.assign(std::size_t(keys) + 1, 0);
  for (Eigen::Index i = 0; i < n; ++i) {
    stopIfCancelled(i);
    for (Eigen::Index j = 0; j < n; ++j) {
      if (i == j) continue;
      const int key = featureKey(points[std::size_t(i)], normals[std::size_t(i)], points[std::size_t(j)],
                                 normals[std::size_t(j)]);
      pair_key[std::size_t(i * n + j)] = key;
      if (key >= 0) ++table_offsets_[std::size_t(key) + 1];
    }
  }
  // Over-full keys keep an evenly spread subset: every k-th of their pairs.
  std::vector<std::uint32_t> full(table_offsets_.begin() + 1, table_offsets_.end());
  const auto cap =
      std::uint32_t(config_.max_bucket > 0 ? config_.max_bucket : std::numeric_limits<int>::max());
  for (int k = 0; k < keys; ++k)
    table_offsets_[std::size_t(k) + 1] = table_offsets_[std::size_t(k)] + std::min(full[std::size_t(k)], cap);
  table_.resize(table_offsets_.back());
  std::vector<std::uint32_t> seen(std::size_t(keys), 0), kept(std::size_t(keys), 0);
  for (Eigen::Index i = 0; i < n; ++i) {
    stopIfCancelled(i);
    const Eigen::Matrix3f R = ppf_detail::alignToX(normals[std::size_t(i)]);
    for (Eigen::Index j = 0; j < n; ++j) {
      const int key = pair_key[std::size_t(i * n + j)];
      if (key < 0) continue;
      const auto k = std::size_t(key);
      // Keep pair number `seen` if it is the next of `cap` evenly spaced ones among `full`.
      const std::uint64_t next = std::uint64_t(kept[k]) * full[k] / std::min(full[k], cap);
      if (kept[k] < cap && seen[k] == next)
        table_[table_offsets_[k] + kept[k]++] = {
            std::uint16_t(i),
            ppf_detail::angleTurns(ppf_detail::pairAngle(points[std::size_t(i)], R, points[std::size_t(j)]))};
      ++seen[k];
    }
  }
}

void PpfModel::write(const std::string& path) const {
  binary_cache::Writer out;
  out.put(config_.sampling_step), out.put(config_.angle_bins), out.put(config_.normal_cluster_angle);
  out.put(config_.surface_samples), out.put(config_.max_bucket), out.put(config_.color_points);
  out.put(config_.color_footprint), out.put(config_.symmetry_tolerance), out.put(config_.flip_tolerance);
  out.put(config_.flip_misses), out.put(config_.seed);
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
  for (const auto* list : {&symmetries_, &flips_}) {
    out.put(std::uint32_t(list->size()));
    for (const auto& S : *list) {
      const Eigen::Matrix4d M = S.matrix();
      out.putBytes(M.data(), sizeof(double) * 16);
    }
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
      !in->get(c.color_footprint) || !in->get(c.symmetry_tolerance) || !in->get(c.flip_tolerance) ||
      !in->get(c.flip_misses) || !in->get(c.seed) || !(c.sampling_step > 0.005) || c.angle_bins < 4 ||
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
  std::uint32_t colors = 0;
  std::uint8_t textured = 0;
  if (!in->get(colors) || colors > in->remaining() / sizeof(ColorPoint)) return bad("truncated");
  model.color_points_.resize(colors);
  if (!in->getBytes(model.color_points_.data(), sizeof(ColorPoint) * colors) || !in->get(textured))
    return bad("truncated");
  model.textured_ = textured != 0;
  for (auto* list : {&model.symmetries_, &model.flips_}) {
    std::uint32_t count = 0;
    if (!in->get(count) || count > in->remaining() / (16 * sizeof(double))) return bad("truncated");
    for (std::uint32_t k = 0; k < count; ++k) {
      Eigen::Matrix4d M;
      if (!in->getBytes(M.data(), sizeof(double) * 16)) return bad("truncated");
      try {
        list->push_back(SE3d::fromMatrix(M, 1e-6));
      } catch (const std::exception&) {
        return bad("inconsistent symmetries");
      }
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
                               const std::string& cache_path, std::string* rebuilt,
                               const ViewModel::CancelCheck& cancelled) {
  const std::uint64_t key = cacheKey(mesh, config);
  std::string why;
  if (auto cached = read(cache_path, key, &why)) {
    if (rebuilt) rebuilt->clear();
    return std::move(*cached);
  }
  log::info("PPF model cache ", cache_path, ": ", why, "; rebuilding");
  PpfModel model = build(mesh, config, cancelled);
  model.write(cache_path);
  if (rebuilt) *rebuilt = why;
  return model;
}

}  // namespace poseservo
