#pragma once
/// Pose error functions of the BOP protocol and of tracking benchmarks: MSSD, MSPD, VSD, ADD,
/// ADD-S, rotation and translation errors. Poses are X_CO (object in camera) in metres; model
/// points are the object's vertices in O. Symmetries are the X_OO' of bop::symmetryTransformations.
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "poseservo/core/se3.hpp"

namespace poseservo::eval {

/// Maximum symmetry-aware surface distance (m): min over S of max over points of
/// |X_est p - X_gt S p|.
double mssd(const SE3d& X_CO_est, const SE3d& X_CO_gt, const Eigen::Matrix3Xd& points,
            const std::vector<SE3d>& symmetries);

/// Maximum symmetry-aware projection distance (pixels, not rescaled): min over S of max over
/// points of |pi(X_est p) - pi(X_gt S p)| with the pinhole K.
double mspd(const SE3d& X_CO_est, const SE3d& X_CO_gt, const Eigen::Matrix3Xd& points,
            const std::vector<SE3d>& symmetries, const Eigen::Matrix3d& K);

/// ADD: mean distance between corresponding model points (m).
double add(const SE3d& X_CO_est, const SE3d& X_CO_gt, const Eigen::Matrix3Xd& points);

/// Nearest-neighbour queries on a fixed point set (uniform grid); exact.
class NearestNeighbors {
 public:
  explicit NearestNeighbors(const Eigen::Matrix3Xd& points);
  /// Distance from `query` to the nearest stored point.
  double distance(const Eigen::Vector3d& query) const;

 private:
  Eigen::Matrix3Xd points_;
  Eigen::Vector3d origin_;
  double cell_ = 1.0;
  Eigen::Vector3i dims_;
  std::vector<int> cell_start_, order_;
  int cellIndex(const Eigen::Vector3i& c) const { return (c.z() * dims_.y() + c.y()) * dims_.x() + c.x(); }
};

/// ADD-S: mean distance from each estimated model point to the closest ground-truth model point (m).
/// `gt_index` must be built on the same `points`.
double adds(const SE3d& X_CO_est, const SE3d& X_CO_gt, const Eigen::Matrix3Xd& points,
            const NearestNeighbors& gt_index);

/// Angle of R_est^T R_gt (rad) and |t_est - t_gt| (m).
double rotationError(const SE3d& X_CO_est, const SE3d& X_CO_gt);
double translationError(const SE3d& X_CO_est, const SE3d& X_CO_gt);

/// Visible Surface Discrepancy (BOP-19 visibility rule, step cost) for each tau, from the model's
/// depth rendered at the estimated and the ground-truth pose and the test depth (all CV_32F,
/// metres, 0 = none, the same size). delta and the taus in metres (the BOP taus are fractions of
/// the diameter times the diameter).
std::vector<double> vsd(const cv::Mat& depth_est, const cv::Mat& depth_gt, const cv::Mat& depth_test,
                        const Eigen::Matrix3d& K, double delta, const std::vector<double>& taus);

}  // namespace poseservo::eval
