// Region and depth modalities of the tracker: correspondence lines along the projected contour
// (colour histograms), point-to-plane pairs against the measured depth, their Gauss-Newton terms,
// and the supports the quality score is made of.
#include <algorithm>
#include <array>
#include <cmath>

#include "poseservo/core/camera.hpp"
#include "poseservo/core/error.hpp"
#include "tracker_impl.hpp"

namespace poseservo {

// Region correspondence lines at `scale` for the current pose; returns the number of contour
// points that were inside the image and unoccluded.
int Tracker::Impl::makeLines(const ObjectState& o, const SparseView& view, const RgbdFrame& frame, int scale,
                             double sigma) {
  const int usable = placeLines(o, view, frame, scale);
  const auto& r = config.region;
  const int D = r.distribution_length;
  // At coarse scales every `skip`-th pixel of a segment stands for its neighbours; its
  // posterior counts `skip` times.
  const int skip = std::max(1, (scale + r.max_pixels_per_segment - 1) / r.max_pixels_per_segment);
  lines.clear();
  for (const LineStart& start : line_starts) {
    segmentPosteriors(o, start, frame, scale, skip);
    // Distribution of the contour location over D candidates (products: 8 factors >= 0.07 each),
    // factor by factor over all candidates at once (the same products in the same order as
    // candidate by candidate; this order vectorises).
    double* dist = distribution.data();
    const double* seg = segments.data();
    std::fill(distribution.begin(), distribution.end(), 1.0);
    for (int j = 0; j < r.function_length; ++j) {
      const double hf = step_f[std::size_t(j)];
      for (int d = 0; d < D; ++d) dist[d] *= hf * seg[d + j] + (1.0 - hf) * (1.0 - seg[d + j]);
    }
    double total = 0.0;
    for (int d = 0; d < D; ++d) total += dist[d];
    if (!(total > 0.0)) continue;
    double mean = 0.0, second = 0.0;
    for (int d = 0; d < D; ++d) {
      const double x = d - 0.5 * (D - 1), p = dist[d] / total;
      mean += p * x, second += p * x * x;
    }
    const double variance = std::max(0.0, second - mean * mean) + 1.0 / 12.0;
    lines.push_back(
        {start.point, start.c, start.n, mean * scale, 1.0 / (sigma * sigma + variance * scale * scale)});
  }
  return usable;
}

// Every contour point whose line at `scale` lies in the image, is unoccluded and has enough
// object and background on either side (into `line_starts`); returns the number of points that
// were inside the image and unoccluded.
int Tracker::Impl::placeLines(const ObjectState& o, const SparseView& view, const RgbdFrame& frame,
                              int scale) {
  const auto& r = config.region;
  const int M = r.function_length + r.distribution_length - 1;
  const double half_length = 0.5 * M * scale;
  const Eigen::Matrix3d R = o.X_CO.rotationMatrix();
  const Eigen::Vector3d& t = o.X_CO.translation();
  int usable = 0;
  line_starts.clear();
  for (int k = 0; k < int(view.contour.size()); ++k) {
    const ContourPoint& cp = view.contour[std::size_t(k)];
    const Eigen::Vector3d p_C = R * cp.p_O.cast<double>() + t;
    if (p_C.z() < 0.01) continue;
    Eigen::Matrix<double, 2, 3> J;
    const Eigen::Vector2d c = camera.project(p_C, &J);
    Eigen::Vector2d n = J * (R * cp.normal_O.cast<double>());
    const double n_norm = n.norm();
    if (!(n_norm > 1e-9)) continue;
    n /= n_norm;
    const Eigen::Vector2d a = c - (half_length + 1) * n, b = c + (half_length + 1) * n;
    if (!camera.isInImage(a) || !camera.isInImage(b)) continue;
    if (!frame.depth.empty()) {
      const float d = depthInside(frame.depth, c, n);
      if (d > 0.f && double(d) < p_C.z() - r.occlusion_offset) continue;
    }
    ++usable;
    const double px_per_m = camera.fx() / p_C.z();
    const double need = r.min_continuous_distance * scale;
    if (double(cp.foreground_distance) * px_per_m < need || double(cp.background_distance) * px_per_m < need)
      continue;
    // Pixel centres along the line, in float: (x, y) + s (nx, ny) rounded, s = t0, t0 + 1, ...
    const float t0 = float(-half_length + 0.5);
    LineStart start;
    start.point = k, start.c = c, start.n = n;
    start.x0 = float(c.x()) + 0.5f + t0 * float(n.x()), start.y0 = float(c.y()) + 0.5f + t0 * float(n.y());
    start.nx = float(n.x()), start.ny = float(n.y());
    line_starts.push_back(start);
  }
  return usable;
}

// Segment posteriors of a line (into `segments`): product of pixel posteriors over each segment of
// `scale` pixels, every `skip`-th pixel read.
void Tracker::Impl::segmentPosteriors(const ObjectState& o, const LineStart& start, const RgbdFrame& frame,
                                      int scale, int skip) {
  const int M = config.region.function_length + config.region.distribution_length - 1;
  const uchar* image = frame.color.data;
  const std::size_t step = frame.color.step[0];
  const float* posterior = o.posterior.data();
  for (int m = 0; m < M; ++m) {
    float pf = 1.f, pb = 1.f;
    for (int i = 0; i < scale; i += skip) {
      const float sample = float(m * scale + i);
      const int u = int(start.x0 + sample * start.nx), v = int(start.y0 + sample * start.ny);
      const uchar* bgr = image + std::size_t(v) * step + 3 * std::size_t(u);
      const float p =
          posterior[((bgr[2] >> bin_shift) * bins + (bgr[1] >> bin_shift)) * bins + (bgr[0] >> bin_shift)];
      pf *= p, pb *= 1.f - p;
    }
    const float pf_read = pf, pb_read = pb;
    for (int repeat = 1; repeat < skip; ++repeat) pf *= pf_read, pb *= pb_read;
    segments[std::size_t(m)] = double(pf / (pf + pb));
  }
}

void Tracker::Impl::addLineTerms(const ObjectState& o, const SparseView& view, Matrix6& H, Vector6& g) const {
  const Eigen::Matrix3d R = o.X_CO.rotationMatrix();
  const Eigen::Vector3d& t = o.X_CO.translation();
  for (const Line& line : lines) {
    const Eigen::Vector3d p_O = view.contour[std::size_t(line.point)].p_O.cast<double>();
    if ((R * p_O + t).z() < 0.01) continue;
    Vector6 J;
    const double e =
        tracker_detail::contourDisplacement(camera, o.X_CO, p_O, line.center, line.normal, &J) - line.mean;
    H.noalias() += line.weight * J * J.transpose();
    g.noalias() -= line.weight * e * J;
  }
}

// Depth correspondences for the current pose; returns the number of front-facing points inside
// the image with unoccluded measurements.
int Tracker::Impl::makePairs(const ObjectState& o, const SparseView& view, const RgbdFrame& frame,
                             double radius, double sigma) {
  const int usable = sizeSearchWindows(o, view, frame, radius);
  const cv::Mat& depth = frame.depth;
  pairs.clear();
  for (const SearchWindow& win : windows) {
    const auto [best_u, best_v] = tracker_detail::nearestDepthPixel(
        depth, ray_x_.data(), ray_y_.data(), win.u0, win.v0, win.offsets.data(), 2 * win.steps + 1,
        win.p_C.cast<float>(), radius);
    if (best_u < 0) continue;
    const double d = double(depth.ptr<float>(best_v)[best_u]);
    const Eigen::Vector3d best_q = camera.hasDistortion()
                                       ? camera.unproject(Eigen::Vector2d(best_u, best_v), d)
                                       : Eigen::Vector3d((best_u - camera.cx()) / camera.fx() * d,
                                                         (best_v - camera.cy()) / camera.fy() * d, d);
    pairs.push_back({win.point, best_q, 1.0 / (sigma * sigma * win.p_C.z() * win.p_C.z())});
  }
  return usable;
}

// The search window of every front-facing point inside the image with an unoccluded measurement
// (into `windows`); returns their number.
int Tracker::Impl::sizeSearchWindows(const ObjectState& o, const SparseView& view, const RgbdFrame& frame,
                                     double radius) {
  const auto& dc = config.depth;
  const Eigen::Matrix3d R = o.X_CO.rotationMatrix();
  const Eigen::Vector3d& t = o.X_CO.translation();
  const double fx = camera.fx();
  const cv::Mat& depth = frame.depth;
  windows.clear();
  for (int k = 0; k < int(view.surface.size()); ++k) {
    const SurfacePoint& sp = view.surface[std::size_t(k)];
    const Eigen::Vector3d p_C = R * sp.p_O.cast<double>() + t;
    if (p_C.z() < 0.01 || (R * sp.normal_O.cast<double>()).dot(p_C) > 0.0) continue;
    const Eigen::Vector2d px = camera.project(p_C);
    const int u0 = int(px.x() + 0.5), v0 = int(px.y() + 0.5);
    if (px.x() < -0.5 || px.y() < -0.5 || u0 >= depth.cols || v0 >= depth.rows) continue;
    const float d0 = depth.ptr<float>(v0)[u0];
    if (validDepth(d0) && double(d0) < p_C.z() - dc.occlusion_offset) continue;
    const double r_px = radius * fx / p_C.z();
    const double stride_px =
        std::max({1.0, dc.stride * fx / p_C.z(), 2.0 * r_px / std::max(1, dc.max_search_samples - 1)});
    SearchWindow win;
    win.point = k, win.u0 = u0, win.v0 = v0;
    win.steps = std::min(int(r_px / stride_px), SearchWindow::kMaxSteps);
    for (int i = -win.steps; i <= win.steps; ++i)
      win.offsets[std::size_t(i + win.steps)] = i < 0 ? -int(-i * stride_px + 0.5) : int(i * stride_px + 0.5);
    win.p_C = p_C;
    windows.push_back(win);
  }
  return int(windows.size());
}

namespace tracker_detail {

// Visits rows and columns from the centre outward and skips one whose bound (the header's) is
// above the best distance so far: ~4x fewer reads at the first iteration's 11 x 11 grid.
std::pair<int, int> nearestDepthPixel(const cv::Mat& depth, const float* ray_x, const float* ray_y, int u0,
                                      int v0, const int* offsets, int count, const Eigen::Vector3f& p_C,
                                      double radius) {
  require(count >= 1 && count <= kMaxWindowSamples, "nearestDepthPixel: count ", count, " is outside [1, ",
          kMaxWindowSamples, "]");
  require(depth.type() == CV_32FC1, "nearestDepthPixel: the depth image must be CV_32FC1");
  const int centre = count / 2;
  // Visit k of [0, count): centre, centre - 1, centre + 1, centre - 2, ...
  const auto outward = [centre](int visit) { return centre + ((visit & 1) ? -(visit + 1) / 2 : visit / 2); };
  // A pixel is skipped only when its bound exceeds the best by more than float rounding explains.
  constexpr float kMargin = 0.999f;
  std::array<float, kMaxWindowSamples> column_bound;
  for (int i = 0; i < count; ++i) {
    const int u = u0 + offsets[i];
    if (u < 0 || u >= depth.cols) continue;  // never read
    const float e = ray_x[u] * p_C.z() - p_C.x();
    column_bound[std::size_t(i)] = kMargin * e * e / (1.f + ray_x[u] * ray_x[u]);
  }
  float best = float(radius * radius);
  int best_i = -1, best_j = -1;
  for (int row_visit = 0; row_visit < count; ++row_visit) {
    const int j = outward(row_visit);
    const int v = v0 + offsets[j];
    if (v < 0 || v >= depth.rows) continue;
    const float ry = ray_y[v], e_row = ry * p_C.z() - p_C.y();
    if (kMargin * e_row * e_row / (1.f + ry * ry) > best) continue;
    const float* row = depth.ptr<float>(v);
    for (int column_visit = 0; column_visit < count; ++column_visit) {
      const int i = outward(column_visit);
      const int u = u0 + offsets[i];
      if (u < 0 || u >= depth.cols || column_bound[std::size_t(i)] > best) continue;
      const float d = row[u];
      if (!validDepth(d)) continue;
      const float ex = ray_x[u] * d - p_C.x(), ey = ry * d - p_C.y(), ez = d - p_C.z();
      const float dist2 = ex * ex + ey * ey + ez * ez;
      const bool earlier = j < best_j || (j == best_j && i < best_i);
      if (dist2 < best || (dist2 == best && best_j >= 0 && earlier)) best = dist2, best_i = i, best_j = j;
    }
  }
  if (best_j < 0) return {-1, -1};
  return {u0 + offsets[best_i], v0 + offsets[best_j]};
}

}  // namespace tracker_detail

void Tracker::Impl::addDepthTerms(const ObjectState& o, const SparseView& view, Matrix6& H,
                                  Vector6& g) const {
  for (const DepthPair& pair : pairs) {
    const SurfacePoint& sp = view.surface[std::size_t(pair.point)];
    Vector6 J;
    const double e = tracker_detail::pointToPlaneResidual(o.X_CO, sp.p_O.cast<double>(),
                                                          sp.normal_O.cast<double>(), pair.q_C, &J);
    H.noalias() += pair.weight * J * J.transpose();
    g.noalias() -= pair.weight * e * J;
  }
}

// At the final pose: collects the colours inside and outside the contour (for learnHistograms)
// and measures region support, the fraction of usable lines whose inside is mostly foreground
// and outside mostly background. Returns {support, usable lines, lines in all}.
std::array<double, 3> Tracker::Impl::regionPass(const ObjectState& o, const SparseView& view,
                                                const RgbdFrame& frame, bool collect_colours) {
  const auto& r = config.region;
  const Eigen::Matrix3d R = o.X_CO.rotationMatrix();
  const Eigen::Vector3d& t = o.X_CO.translation();
  const std::size_t n_bins = std::size_t(bins) * bins * bins;
  if (collect_colours) new_f.assign(n_bins, 0.f), new_b.assign(n_bins, 0.f);
  int usable = 0, agree = 0;
  for (const ContourPoint& cp : view.contour) {
    const Eigen::Vector3d p_C = R * cp.p_O.cast<double>() + t;
    if (p_C.z() < 0.01) continue;
    Eigen::Matrix<double, 2, 3> J;
    const Eigen::Vector2d c = camera.project(p_C, &J);
    Eigen::Vector2d n = J * (R * cp.normal_O.cast<double>());
    if (!(n.norm() > 1e-9)) continue;
    n.normalize();
    const double px_per_m = camera.fx() / p_C.z();
    const int inside = int(std::min(r.histogram_line_length, double(cp.foreground_distance) * px_per_m));
    const int outside = int(std::min(r.histogram_line_length, double(cp.background_distance) * px_per_m));
    if (inside < 2 || outside < 2) continue;
    if (!camera.isInImage(c - double(inside) * n) || !camera.isInImage(c + double(outside) * n)) continue;
    if (!frame.depth.empty()) {
      const float d = depthInside(frame.depth, c, n);
      if (d > 0.f && double(d) < p_C.z() - r.occlusion_offset) continue;
    }
    ++usable;
    double sum_in = 0, sum_out = 0;
    for (int s = 1; s <= inside; ++s) {
      const cv::Vec3b& bgr =
          frame.color.ptr<cv::Vec3b>(int(c.y() - s * n.y() + 0.5))[int(c.x() - s * n.x() + 0.5)];
      const int b = bin(bgr);
      if (o.has_histograms) sum_in += double(o.posterior[std::size_t(b)]);
      if (collect_colours) new_f[std::size_t(b)] += 1.f;
    }
    for (int s = 1; s <= outside; ++s) {
      const cv::Vec3b& bgr =
          frame.color.ptr<cv::Vec3b>(int(c.y() + s * n.y() + 0.5))[int(c.x() + s * n.x() + 0.5)];
      const int b = bin(bgr);
      if (o.has_histograms) sum_out += double(o.posterior[std::size_t(b)]);
      if (collect_colours) new_b[std::size_t(b)] += 1.f;
    }
    if (sum_in / inside > 0.5 && sum_out / outside < 0.5) ++agree;
  }
  return {usable > 0 ? double(agree) / usable : 0.0, double(usable), double(view.contour.size())};
}

// Blends the histograms regionPass() collected into the object's (all of them at rate 1).
void Tracker::Impl::learnHistograms(ObjectState& o, double rate) {
  const std::size_t n_bins = new_f.size();
  float total_f = 0, total_b = 0;
  for (std::size_t i = 0; i < n_bins; ++i) total_f += new_f[i], total_b += new_b[i];
  if (!(total_f > 0 && total_b > 0)) return;
  const float a = o.has_histograms ? float(rate) : 1.f;
  o.hist_f.resize(n_bins, 0.f), o.hist_b.resize(n_bins, 0.f), o.posterior.resize(n_bins);
  for (std::size_t i = 0; i < n_bins; ++i) {
    o.hist_f[i] = (1 - a) * o.hist_f[i] + a * new_f[i] / total_f;
    o.hist_b[i] = (1 - a) * o.hist_b[i] + a * new_b[i] / total_b;
    // Unseen colours are undecided; the clamp keeps one pixel from vetoing a segment.
    const float pf = o.hist_f[i] + 1e-6f, pb = o.hist_b[i] + 1e-6f;
    o.posterior[i] = std::clamp(pf / (pf + pb), 0.01f, 0.99f);
  }
  o.has_histograms = true;
}

// Depth support at the final pose: of the front-facing points with an unoccluded measurement,
// the fraction whose measured depth is within the inlier distance. Returns {support, usable, front}.
std::array<double, 3> Tracker::Impl::depthPass(const ObjectState& o, const SparseView& view,
                                               const RgbdFrame& frame, double inlier_distance) const {
  const Eigen::Matrix3d R = o.X_CO.rotationMatrix();
  const Eigen::Vector3d& t = o.X_CO.translation();
  int front = 0, usable = 0, agree = 0;
  for (const SurfacePoint& sp : view.surface) {
    const Eigen::Vector3d p_C = R * sp.p_O.cast<double>() + t;
    if (p_C.z() < 0.01 || (R * sp.normal_O.cast<double>()).dot(p_C) > 0.0) continue;
    ++front;
    const Eigen::Vector2d px = camera.project(p_C);
    const int u = int(px.x() + 0.5), v = int(px.y() + 0.5);
    if (px.x() < -0.5 || px.y() < -0.5 || u >= frame.depth.cols || v >= frame.depth.rows) continue;
    const float d = frame.depth.ptr<float>(v)[u];
    if (!validDepth(d) || double(d) < p_C.z() - config.depth.occlusion_offset) continue;
    ++usable;
    if (std::abs(double(d) - p_C.z()) < inlier_distance) ++agree;
  }
  return {usable > 0 ? double(agree) / usable : 0.0, double(usable), double(std::max(front, 1))};
}

}  // namespace poseservo
