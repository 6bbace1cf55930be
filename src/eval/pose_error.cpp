#include "poseservo/eval/pose_error.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "poseservo/core/error.hpp"

namespace poseservo::eval {

namespace {
void requireFinite(const SE3d& X_est, const SE3d& X_gt, const Eigen::Matrix3Xd& points) {
  X_est.requireFinite("pose error: estimated X_CO");
  X_gt.requireFinite("pose error: ground-truth X_CO");
  require(points.cols() > 0, "pose error: the model has no points");
}
}  // namespace

double mssd(const SE3d& X_est, const SE3d& X_gt, const Eigen::Matrix3Xd& points,
            const std::vector<SE3d>& symmetries) {
  requireFinite(X_est, X_gt, points);
  const Eigen::Matrix3Xd p_est = (X_est.rotationMatrix() * points).colwise() + X_est.translation();
  double best = std::numeric_limits<double>::infinity();
  const std::vector<SE3d> identity{SE3d()};
  for (const SE3d& S : symmetries.empty() ? identity : symmetries) {
    const SE3d X = X_gt * S;
    const Eigen::Matrix3Xd p_gt = (X.rotationMatrix() * points).colwise() + X.translation();
    best = std::min(best, (p_est - p_gt).colwise().norm().maxCoeff());
  }
  return best;
}

double mspd(const SE3d& X_est, const SE3d& X_gt, const Eigen::Matrix3Xd& points,
            const std::vector<SE3d>& symmetries, const Eigen::Matrix3d& K) {
  requireFinite(X_est, X_gt, points);
  auto project = [&](const SE3d& X) {
    const Eigen::Matrix3Xd p = K * ((X.rotationMatrix() * points).colwise() + X.translation());
    return Eigen::Matrix2Xd(p.topRows<2>().array().rowwise() / p.row(2).array());
  };
  const Eigen::Matrix2Xd uv_est = project(X_est);
  double best = std::numeric_limits<double>::infinity();
  const std::vector<SE3d> identity{SE3d()};
  for (const SE3d& S : symmetries.empty() ? identity : symmetries)
    best = std::min(best, (uv_est - project(X_gt * S)).colwise().norm().maxCoeff());
  return best;
}

double add(const SE3d& X_est, const SE3d& X_gt, const Eigen::Matrix3Xd& points) {
  requireFinite(X_est, X_gt, points);
  const SE3d X = X_gt.inverse() * X_est;  // distances are the same in the ground-truth object frame
  return ((X.rotationMatrix() * points).colwise() + X.translation() - points).colwise().norm().mean();
}

NearestNeighbors::NearestNeighbors(const Eigen::Matrix3Xd& points) : points_(points) {
  require(points.cols() > 0, "NearestNeighbors: no points");
  origin_ = points.rowwise().minCoeff();
  const Eigen::Vector3d extent = (points.rowwise().maxCoeff() - origin_).cwiseMax(1e-9);
  // About two points per cell.
  cell_ = std::max(1e-9, std::cbrt(extent.prod() / std::max<double>(1.0, double(points.cols()) / 2.0)));
  dims_ = ((extent / cell_).array().floor() + 1).cast<int>().cwiseMin(1024).matrix();
  cell_ = std::max(cell_, (extent.array() / dims_.cast<double>().array()).maxCoeff() * (1.0 + 1e-12));
  const int cells = dims_.prod();
  std::vector<int> cell_of(static_cast<std::size_t>(points.cols()));
  std::vector<int> count(static_cast<std::size_t>(cells) + 1, 0);
  for (Eigen::Index i = 0; i < points.cols(); ++i) {
    const Eigen::Vector3i c = ((points.col(i) - origin_) / cell_)
                                  .array()
                                  .floor()
                                  .cast<int>()
                                  .matrix()
                                  .cwiseMax(0)
                                  .cwiseMin(dims_ - Eigen::Vector3i::Ones());
    cell_of[std::size_t(i)] = cellIndex(c);
    ++count[std::size_t(cell_of[std::size_t(i)]) + 1];
  }
  for (int c = 0; c < cells; ++c) count[std::size_t(c) + 1] += count[std::size_t(c)];
  cell_start_ = count;
  order_.resize(static_cast<std::size_t>(points.cols()));
  for (Eigen::Index i = 0; i < points.cols(); ++i)
    order_[std::size_t(count[std::size_t(cell_of[std::size_t(i)])]++)] = int(i);
}

double NearestNeighbors::distance(const Eigen::Vector3d& q) const {
  const Eigen::Vector3i c = ((q - origin_) / cell_)
                                .array()
                                .floor()
                                .cast<int>()
                                .matrix()
                                .cwiseMax(0)
                                .cwiseMin(dims_ - Eigen::Vector3i::Ones());
  double best2 = std::numeric_limits<double>::infinity();
  const int max_r = dims_.maxCoeff();
  for (int r = 0; r <= max_r; ++r) {
    // Cells at Chebyshev distance r from c.
    for (int z = std::max(0, c.z() - r); z <= std::min(dims_.z() - 1, c.z() + r); ++z)
      for (int y = std::max(0, c.y() - r); y <= std::min(dims_.y() - 1, c.y() + r); ++y)
        for (int x = std::max(0, c.x() - r); x <= std::min(dims_.x() - 1, c.x() + r); ++x) {
          if (std::max({std::abs(x - c.x()), std::abs(y - c.y()), std::abs(z - c.z())}) != r) continue;
          const int cell = cellIndex({x, y, z});
          for (int k = cell_start_[std::size_t(cell)]; k < cell_start_[std::size_t(cell) + 1]; ++k)
            best2 = std::min(best2, (points_.col(order_[std::size_t(k)]) - q).squaredNorm());
        }
    // Points in farther cells are at least r cells away from q's projection onto the grid.
    const double reach = r * cell_;
    if (best2 <= reach * reach) break;
  }
  return std::sqrt(best2);
}

double adds(const SE3d& X_est, const SE3d& X_gt, const Eigen::Matrix3Xd& points,
            const NearestNeighbors& gt_index) {
  requireFinite(X_est, X_gt, points);
  const SE3d X = X_gt.inverse() * X_est;
  double sum = 0.0;
  for (Eigen::Index i = 0; i < points.cols(); ++i)
    sum += gt_index.distance(X * Eigen::Vector3d(points.col(i)));
  return sum / double(points.cols());
}

double rotationError(const SE3d& X_est, const SE3d& X_gt) {
  return (X_est.rotation().inverse() * X_gt.rotation()).log().norm();
}

double translationError(const SE3d& X_est, const SE3d& X_gt) {
  return (X_est.translation() - X_gt.translation()).norm();
}

std::vector<double> vsd(const cv::Mat& depth_est, const cv::Mat& depth_gt, const cv::Mat& depth_test,
                        const Eigen::Matrix3d& K, double delta, const std::vector<double>& taus) {
  require(depth_est.type() == CV_32F && depth_gt.type() == CV_32F && depth_test.type() == CV_32F,
          "vsd: depth images must be CV_32F (metres)");
  require(depth_est.size() == depth_gt.size() && depth_gt.size() == depth_test.size(),
          "vsd: depth images differ in size (", depth_est.cols, "x", depth_est.rows, ", ", depth_gt.cols, "x",
          depth_gt.rows, ", ", depth_test.cols, "x", depth_test.rows, ")");
  const double fx = K(0, 0), fy = K(1, 1), cx = K(0, 2), cy = K(1, 2);
  std::vector<double> dists;  // |dist_gt - dist_est| over the intersection of the visible masks
  long union_count = 0, inter_count = 0;
  for (int y = 0; y < depth_test.rows; ++y) {
    const float* de = depth_est.ptr<float>(y);
    const float* dg = depth_gt.ptr<float>(y);
    const float* dt = depth_test.ptr<float>(y);
    const double yn = (y - cy) / fy;
    for (int x = 0; x < depth_test.cols; ++x) {
      if (!(de[x] > 0.f) && !(dg[x] > 0.f)) continue;
      // BOP compares distances along the ray (depth x |ray|), as the toolkit does.
      const double xn = (x - cx) / fx, ray = std::sqrt(xn * xn + yn * yn + 1.0);
      const double e = double(de[x]) * ray, g = double(dg[x]) * ray, t = double(dt[x]) * ray;
      // BOP-19 visibility: the model surface is visible where it is not behind the test surface
      // by more than delta, or where the test has no reading.
      const bool visib_gt = g > 0.0 && (g - t <= delta || t == 0.0);
      bool visib_est = e > 0.0 && (e - t <= delta || t == 0.0);
      visib_est = visib_est || (visib_gt && e > 0.0);
      if (visib_gt || visib_est) ++union_count;
      if (visib_gt && visib_est) {
        ++inter_count;
        dists.push_back(std::abs(g - e));
      }
    }
  }
  std::vector<double> errors;
  for (double tau : taus) {
    if (union_count == 0) {
      errors.push_back(1.0);
      continue;
    }
    long costs = 0;
    for (double d : dists) costs += d >= tau;
    errors.push_back(double(costs + (union_count - inter_count)) / double(union_count));
  }
  return errors;
}

}  // namespace poseservo::eval
