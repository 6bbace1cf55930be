// The PPF localizer's verification of a pose against a frame: depth agreement of the visible
// surface, silhouette agreement just outside the contour, colour correlation; and the choice
// among a symmetric shape's poses by colour.
#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "poseservo/perception/ppf_localizer.hpp"
#include "ppf_localizer_impl.hpp"

namespace poseservo {

namespace ppf_detail {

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
    if (u < -0.5 || v < -0.5) continue;
    const int iu = int(u + 0.5), iv = int(v + 0.5);  // pixel i covers [i - 0.5, i + 0.5)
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

}  // namespace ppf_detail

const SparseView& PpfLocalizer::Impl::viewFor(const Object& object, const SE3d& X_CO) const {
  const Eigen::Vector3d camera_O = -(X_CO.rotationMatrix().transpose() * X_CO.translation());
  return object.view_model->views()[object.view_model->closestView(camera_O.normalized())];
}

double PpfLocalizer::Impl::colorAgreement(const Object& object, const SE3d& X_CO, const RgbdFrame& frame,
                                          std::size_t stride) const {
  return ppf_detail::colorAgreement(*object.model, camera, X_CO, frame, config.inlier_distance, stride);
}

// The shape symmetry of X_CO whose colours agree best (a geometric match cannot tell them apart).
SE3d PpfLocalizer::Impl::bestSymmetry(const Object& object, const SE3d& X_CO, const RgbdFrame& frame) const {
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

Candidate PpfLocalizer::Impl::flipped(const Object& object, const Candidate& candidate, const SE3d& flip,
                                      const RgbdFrame& frame) const {
  // The flip's geometry is off by up to flip_tolerance: ICP first, then the colour's choice among
  // the shape symmetries (a can's turn about its axis), which ICP cannot see.
  Candidate turned = candidate;
  turned.X_CO = bestSymmetry(object, icp(object, candidate.X_CO * flip, frame.depth), frame);
  turned.check = check(object, turned.X_CO, frame, true);
  return turned;
}

std::vector<cv::Point2f> PpfLocalizer::Impl::supportedPixels(const Object& object, const SE3d& X_CO,
                                                             const cv::Mat& depth) const {
  std::vector<cv::Point2f> pixels;
  if (!X_CO.allFinite() || X_CO.translation().z() <= 0.05) return pixels;
  forEachProjectedSurfacePoint(viewFor(object, X_CO), X_CO, depth,
                               [&](const Eigen::Vector3d& p_C, const Eigen::Vector2d& pixel, float z) {
                                 if (z > 0 && std::abs(double(z) - p_C.z()) <= config.inlier_distance)
                                   pixels.emplace_back(float(pixel.x()), float(pixel.y()));
                               });
  return pixels;
}

PoseVerification PpfLocalizer::Impl::check(const Object& object, const SE3d& X_CO, const RgbdFrame& frame,
                                           bool with_color,
                                           const std::optional<Eigen::Vector4f>& plane) const {
  const cv::Mat& depth = frame.depth;
  PoseVerification result;
  if (!X_CO.allFinite() || X_CO.translation().z() <= 0.05) return result;
  const SparseView& view = viewFor(object, X_CO);
  const double tau = config.inlier_distance;
  int support = 0, violation = 0, missing = 0;
  const auto total = int(view.surface.size());
  // With the support plane known, a surface point on it says nothing: the measurement there is the
  // table's (a box sunk flush into the table would otherwise be fully supported).
  const bool use_plane = plane && config.support_contact;
  const Eigen::Vector3d plane_normal =
      use_plane ? Eigen::Vector3d(plane->head<3>().cast<double>()) : Eigen::Vector3d::Zero();
  const double plane_offset = use_plane ? double((*plane)[3]) : 0.0, band = config.plane_distance;
  const auto height = [&](const Eigen::Vector3d& p) { return plane_normal.dot(p) - plane_offset; };
  forEachProjectedSurfacePoint(view, X_CO, depth,
                               [&](const Eigen::Vector3d& p_C, const Eigen::Vector2d&, float z) {
                                 if (z <= 0)
                                   ++missing;
                                 else if (double(z) < p_C.z() - tau)
                                   return;  // occluded
                                 else if (double(z) <= p_C.z() + tau) {
                                   if (use_plane && std::abs(height(p_C)) < band)
                                     return;  // the table, not the object
                                   ++support;
                                 } else
                                   ++violation;  // the sensor sees through where the object would be
                               });
  // Silhouette: just outside the projected contour the surface must not continue at the object's depth.
  int edge_good = 0, edge_bad = 0;
  for (const auto& c : view.contour) {
    const Eigen::Vector3d p_C = X_CO * c.p_O.cast<double>();
    const Eigen::Vector3d q_C = p_C + 0.005 * (X_CO.rotationMatrix() * c.normal_O.cast<double>());
    Eigen::Vector2d pixel, outward;
    if (!projectAhead(p_C, pixel) || !projectAhead(q_C, outward)) continue;
    Eigen::Vector2d direction = outward - pixel;
    if (direction.norm() < 1e-9) continue;
    direction.normalize();
    const Eigen::Vector2d out = pixel + 4.0 * direction;
    if (!inImage(out) || !inImage(pixel)) continue;
    const float z = depthAt(depth, pixelIndex(out.x()), pixelIndex(out.y()));
    if (z > 0 && double(z) < p_C.z() - tau) continue;  // an occluder: says nothing
    // Where the object meets its support (within 2 bands of it), the support continues outside.
    if (z > 0 && use_plane && height(p_C) < 2 * band &&
        std::abs(height(camera.unproject(out, double(z)))) < band)
      continue;  // the table it stands on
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
  result.confidence = ppf_detail::scoreProbability(config.score_weights, result);
  return result;
}

}  // namespace poseservo
