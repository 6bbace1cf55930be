// The PPF localizer's scene cloud: pixels into voxels (a radix sort), the support plane, the
// voxels' normals and colour classes, and the cloud at an object's own step.
#include <algorithm>
#include <array>
#include <cmath>
#include <functional>
#include <numeric>
#include <random>
#include <tuple>
#include <utility>

#include <Eigen/Eigenvalues>

#include "poseservo/core/error.hpp"
#include "poseservo/perception/ppf_localizer.hpp"
#include "ppf_localizer_impl.hpp"

namespace poseservo {

using ppf_detail::pcaNormal;

namespace {
// The colour class of the 3 x 3 mean of a BGR image around (u, v) (inside the image).
std::uint8_t colorClassAround(const cv::Mat& color, int u, int v) {
  int sum[3] = {0, 0, 0}, n = 0;
  for (int y = std::max(0, v - 1); y <= std::min(color.rows - 1, v + 1); ++y)
    for (int x = std::max(0, u - 1); x <= std::min(color.cols - 1, u + 1); ++x, ++n) {
      const cv::Vec3b& bgr = color.at<cv::Vec3b>(y, x);
      sum[0] += bgr[0], sum[1] += bgr[1], sum[2] += bgr[2];
    }
  const float scale = 1.f / (255.f * float(std::max(1, n)));
  return std::uint8_t(
      ppf_detail::colorClass(float(sum[2]) * scale, float(sum[1]) * scale, float(sum[0]) * scale));
}
}  // namespace

namespace ppf_detail {
void radixSortByKey(std::vector<std::uint64_t>& keyed, int key_bits, std::vector<std::uint64_t>& scratch) {
  require(key_bits >= 0 && key_bits <= 32, "radixSortByKey: key_bits must be in [0, 32], got ", key_bits);
  constexpr int kDigit = 11;
  scratch.resize(keyed.size());
  std::vector<std::size_t> count(std::size_t(1) << kDigit);
  // The indices in the low 32 bits are already in order; the key's digits from the lowest up.
  for (int shift = 32; shift < 32 + key_bits; shift += kDigit) {
    std::fill(count.begin(), count.end(), 0);
    const std::uint64_t mask = (std::uint64_t(1) << kDigit) - 1;
    for (const std::uint64_t k : keyed) ++count[std::size_t((k >> shift) & mask)];
    std::size_t offset = 0;
    for (auto& c : count) offset += std::exchange(c, offset);
    for (const std::uint64_t k : keyed) scratch[count[std::size_t((k >> shift) & mask)]++] = k;
    keyed.swap(scratch);
  }
}
}  // namespace ppf_detail

namespace {
// The indices of `cells` in voxel order (x, then y, then z; equal cells by index), as
// (key << 32) | index: the cells relative to the lowest, packed x-major into one key and
// radix-sorted, or by std::sort where the span does not pack into 32 bits.
std::vector<std::uint64_t> voxelOrder(const std::vector<Eigen::Vector3i>& cells) {
  std::vector<std::uint64_t> keyed(cells.size()), scratch;
  if (cells.empty()) return keyed;
  Eigen::Vector3i low = cells[0], high = cells[0];
  for (const auto& c : cells) low = low.cwiseMin(c), high = high.cwiseMax(c);
  std::array<int, 3> bits{};
  for (int axis = 0; axis < 3; ++axis)
    while ((std::int64_t(1) << bits[std::size_t(axis)]) <= std::int64_t(high[axis]) - low[axis])
      ++bits[std::size_t(axis)];
  if (bits[0] + bits[1] + bits[2] <= 32) {
    for (std::size_t i = 0; i < cells.size(); ++i) {
      const Eigen::Vector3i c = cells[i] - low;
      const std::uint64_t key = (std::uint64_t(c.x()) << (bits[1] + bits[2])) |
                                (std::uint64_t(c.y()) << bits[2]) | std::uint64_t(c.z());
      keyed[i] = (key << 32) | i;
    }
    ppf_detail::radixSortByKey(keyed, bits[0] + bits[1] + bits[2], scratch);
  } else {  // a scene too deep or too finely sampled for 32-bit keys
    std::iota(keyed.begin(), keyed.end(), std::uint64_t(0));
    std::sort(keyed.begin(), keyed.end(), [&](std::uint64_t a, std::uint64_t b) {
      const Eigen::Vector3i &ca = cells[a], &cb = cells[b];
      return std::tie(ca.x(), ca.y(), ca.z(), a) < std::tie(cb.x(), cb.y(), cb.z(), b);
    });
  }
  return keyed;
}

// The cell of side 1 / inv_step holding p.
Eigen::Vector3i cellOf(const Eigen::Vector3f& p, float inv_step) {
  return (p * inv_step).array().floor().cast<int>();
}
}  // namespace

float PpfLocalizer::Impl::depthAt(const cv::Mat& depth, int u, int v) {
  if (u < 0 || v < 0 || u >= depth.cols || v >= depth.rows) return 0.f;
  const float z = depth.at<float>(v, u);
  return std::isfinite(z) && z > 0 ? z : 0.f;
}

// The voxels of side `step` of the depth image's points (every stride-th pixel, nearer than
// max_depth), in voxel order (x, then y, then z): each one's mean and its middle pixel in scan
// order.
std::vector<PpfLocalizer::Impl::VoxelMean> PpfLocalizer::Impl::voxelMeans(const cv::Mat& depth, double step,
                                                                          int stride) const {
  const float max_depth = float(config.max_depth);
  struct Pixel {
    int u, v;
    Eigen::Vector3f p;
  };
  // Rows are split between the voting threads, their pixels joined in scan order.
  const std::size_t rows = std::size_t((depth.rows + stride - 1) / stride);
  std::vector<std::vector<Pixel>> pixel_parts{std::size_t(threadCount())};
  std::vector<std::vector<Eigen::Vector3i>> cell_parts(pixel_parts.size());
  const float inv_step = float(1.0 / step);
  const int shares = inShares(rows, 64, [&](int w, std::size_t first, std::size_t last) {
    // Filled locally: the threads' vectors side by side would share a cache line.
    std::vector<Pixel> pixels;
    std::vector<Eigen::Vector3i> cells;
    const std::size_t expected = (last - first) * std::size_t(depth.cols / stride + 1);
    pixels.reserve(expected), cells.reserve(expected);
    for (int v = int(first) * stride; v < int(last) * stride && v < depth.rows; v += stride)
      for (int u = 0; u < depth.cols; u += stride) {
        const float z = depthAt(depth, u, v);
        if (z <= 0 || z >= max_depth) continue;
        const Eigen::Vector3f p = camera.unproject(Eigen::Vector2d(u, v), z).cast<float>();
        pixels.push_back({u, v, p});
        cells.push_back(cellOf(p, inv_step));
      }
    pixel_parts[std::size_t(w)] = std::move(pixels), cell_parts[std::size_t(w)] = std::move(cells);
  });
  const std::vector<Pixel> pixels = joined(pixel_parts, shares);
  const std::vector<Eigen::Vector3i> cells = joined(cell_parts, shares);
  // Within a voxel, scan order.
  const std::vector<std::uint64_t> keyed = voxelOrder(cells);
  const auto index = [&](std::size_t i) { return std::size_t(keyed[i] & 0xFFFFFFFFu); };
  const auto pixel = [&](std::size_t i) -> const Pixel& { return pixels[index(i)]; };
  std::vector<std::size_t> voxel_starts;
  for (std::size_t i = 0; i < keyed.size(); ++i)
    if (i == 0 || cells[index(i)] != cells[index(i - 1)]) voxel_starts.push_back(i);
  voxel_starts.push_back(keyed.size());
  const std::size_t voxels = voxel_starts.size() - 1;
  // Each voxel's mean, and its middle pixel (where its normal is estimated).
  std::vector<VoxelMean> means(voxels);
  for (std::size_t k = 0; k < voxels; ++k) {
    const std::size_t i = voxel_starts[k], j = voxel_starts[k + 1];
    Eigen::Vector3f sum = Eigen::Vector3f::Zero();
    for (std::size_t q = i; q < j; ++q) sum += pixel(q).p;
    const Pixel& centre = pixel((i + j) / 2);
    means[k] = {sum / float(j - i), centre.p, centre.u, centre.v};
  }
  return means;
}

std::vector<PpfLocalizer::Impl::VoxelMean> PpfLocalizer::Impl::sceneVoxels(const cv::Mat& depth,
                                                                           double step) const {
  const float max_depth = float(config.max_depth);
  // Back-project every pixel on a grid about half a voxel apart at the median depth.
  std::vector<float> valid;
  for (int v = 0; v < depth.rows; v += 8)
    for (int u = 0; u < depth.cols; u += 8)
      if (const float z = depthAt(depth, u, v); z > 0 && z < max_depth) valid.push_back(z);
  if (valid.empty()) return {};
  std::nth_element(valid.begin(), valid.begin() + std::ptrdiff_t(valid.size() / 2), valid.end());
  const float median = valid[valid.size() / 2];
  const int stride = std::clamp(int(camera.fx() * step / (2.0 * double(median))), 1, 8);
  return voxelMeans(depth, step, stride);
}

bool PpfLocalizer::Impl::voxelPoint(const cv::Mat& depth, const cv::Mat& color, const VoxelMean& m,
                                    Eigen::Matrix3Xf& neighbours, ScenePoint& out) const {
  const float z = m.centre.z();
  const int spacing = std::max(1, int(camera.fx() * config.normal_radius / double(z) / 3.0));
  int count = 0;
  for (int dv = -3; dv <= 3; ++dv)
    for (int du = -3; du <= 3; ++du) {
      const int u = m.u + du * spacing, v = m.v + dv * spacing;
      const float zn = depthAt(depth, u, v);
      if (zn <= 0 || double(std::abs(zn - z)) > 2 * config.normal_radius) continue;
      neighbours.col(count++) = camera.unproject(Eigen::Vector2d(u, v), zn).cast<float>();
    }
  if (!pcaNormal(neighbours, count, m.p, out.n)) return false;
  out.p = m.p;
  out.color_class = color.empty() ? std::uint8_t(0) : colorClassAround(color, m.u, m.v);
  return true;
}

// Split between the threads, joined in order.
template <class PointOf>
std::vector<ScenePoint> PpfLocalizer::Impl::pointsOfVoxels(const std::vector<VoxelMean>& means,
                                                           std::size_t every, const PointOf& pointOf) const {
  std::vector<std::vector<ScenePoint>> parts{std::size_t(threadCount())};
  const int shares =
      inShares((means.size() + every - 1) / every, 256, [&](int w, std::size_t first, std::size_t last) {
        Eigen::Matrix3Xf neighbours(3, 49);
        // Filled locally: the threads' vectors side by side would share a cache line.
        std::vector<ScenePoint> points;
        for (std::size_t k = first * every; k < last * every; k += every)
          if (ScenePoint point; pointOf(means[k], neighbours, point)) points.push_back(point);
        parts[std::size_t(w)] = std::move(points);
      });
  return joined(parts, shares);
}

std::optional<Eigen::Vector4f> PpfLocalizer::Impl::supportPlaneOf(const cv::Mat& depth, double step) const {
  if (!config.remove_support_plane) return std::nullopt;
  std::vector<VoxelMean> means = sceneVoxels(depth, step);
  return removeSupportPlane(means, [&](const VoxelMean& m, Eigen::Matrix3Xf& neighbours, ScenePoint& out) {
    return voxelPoint(depth, cv::Mat(), m, neighbours, out);
  });
}

void PpfLocalizer::Impl::preprocess(const cv::Mat& depth, const cv::Mat& color, double step) {
  scene.clear();
  support_plane.reset();
  scene_has_color = !color.empty();
  std::vector<VoxelMean> means = sceneVoxels(depth, step);
  if (means.empty()) return;
  const auto pointOf = [&](const VoxelMean& m, Eigen::Matrix3Xf& neighbours, ScenePoint& out) {
    return voxelPoint(depth, color, m, neighbours, out);
  };
  // The support plane is found on a sample of the voxels and removed before the normals of the
  // rest are estimated: on a table top it is most of the view.
  support_plane = config.remove_support_plane ? removeSupportPlane(means, pointOf) : std::nullopt;
  scene = pointsOfVoxels(means, 1, pointOf);
}

// RANSAC on the points (with normals) of an even sample of at most kPlaneSample voxels: the plane
// with most inliers of parallel normal. If it holds plane_min_fraction of the sample, every voxel
// on it or behind it (seen from the camera) is dropped.
std::optional<Eigen::Vector4f> PpfLocalizer::Impl::removeSupportPlane(
    std::vector<VoxelMean>& means,
    const std::function<bool(const VoxelMean&, Eigen::Matrix3Xf&, ScenePoint&)>& pointOf) const {
  constexpr std::size_t kPlaneSample = 4000;
  const std::size_t every = std::max<std::size_t>(1, (means.size() + kPlaneSample - 1) / kPlaneSample);
  const std::vector<ScenePoint> sample = pointsOfVoxels(means, every, pointOf);
  const std::size_t n = sample.size();
  if (n < 50) return std::nullopt;
  std::mt19937 rng(7);
  std::uniform_int_distribution<std::size_t> pick(0, n - 1);
  const float threshold = float(config.plane_distance);
  std::size_t best_count = 0;
  Eigen::Vector3f best_normal = Eigen::Vector3f::Zero();
  float best_offset = 0;
  for (int it = 0; it < config.plane_iterations; ++it) {
    const Eigen::Vector3f &a = sample[pick(rng)].p, &b = sample[pick(rng)].p, &c = sample[pick(rng)].p;
    Eigen::Vector3f normal = (b - a).cross(c - a);
    if (normal.norm() < 1e-9f) continue;
    normal.normalize();
    const float offset = normal.dot(a);
    std::size_t count = 0;
    for (const auto& s : sample)
      count += std::abs(normal.dot(s.p) - offset) < threshold && std::abs(normal.dot(s.n)) > 0.9f;
    if (count > best_count) best_count = count, best_normal = normal, best_offset = offset;
  }
  if (double(best_count) < config.plane_min_fraction * double(n)) return std::nullopt;
  // The best hypothesis rests on three points: refit it to its inliers (least squares, twice).
  for (int refit = 0; refit < 2; ++refit) {
    Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
    Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
    std::size_t count = 0;
    for (const auto& s : sample)
      if (std::abs(best_normal.dot(s.p) - best_offset) < threshold && std::abs(best_normal.dot(s.n)) > 0.9f)
        centroid += s.p.cast<double>(), scatter += s.p.cast<double>() * s.p.cast<double>().transpose(),
            ++count;
    if (count < 3) break;
    centroid /= double(count);
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(scatter / double(count) -
                                                             centroid * centroid.transpose());
    Eigen::Vector3f normal = eig.eigenvectors().col(0).cast<float>();
    if (normal.dot(best_normal) < 0) normal = -normal;
    best_normal = normal, best_offset = normal.dot(centroid.cast<float>());
  }
  // Orient the plane towards the camera (the origin): drop the plane and everything behind it.
  if (best_offset > 0) best_normal = -best_normal, best_offset = -best_offset;
  std::erase_if(means, [&](const VoxelMean& m) { return best_normal.dot(m.p) - best_offset < threshold; });
  return Eigen::Vector4f(best_normal.x(), best_normal.y(), best_normal.z(), best_offset);
}

// The scene cloud at an object's own step (voxel means of the finer base cloud).
std::vector<ScenePoint> PpfLocalizer::Impl::resample(double step) const {
  std::vector<Eigen::Vector3i> cells;
  cells.reserve(scene.size());
  const float inv = float(1.0 / step);
  for (const auto& point : scene) cells.push_back(cellOf(point.p, inv));
  const std::vector<std::uint64_t> keyed = voxelOrder(cells);
  const auto index = [&](std::size_t i) { return std::size_t(keyed[i] & 0xFFFFFFFFu); };
  std::vector<ScenePoint> out;
  for (std::size_t i = 0; i < keyed.size();) {
    std::size_t j = i;
    Eigen::Vector3f p = Eigen::Vector3f::Zero(), n = Eigen::Vector3f::Zero();
    while (j < keyed.size() && cells[index(j)] == cells[index(i)])
      p += scene[index(j)].p, n += scene[index(j)].n, ++j;
    if (n.norm() > 1e-3f)
      out.push_back({p / float(j - i), n.normalized(), scene[index((i + j) / 2)].color_class});
    i = j;
  }
  return out;
}

}  // namespace poseservo
