#pragma once
// The apps' plots: one line-plot helper (series against x, linear or log x, automatic or fixed y
// range, one or more panels side by side) and the camera-view overlay of panda_servo.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "poseservo/core/camera.hpp"
#include "poseservo/core/error.hpp"
#include "poseservo/core/se3.hpp"
#include "poseservo/perception/view_model.hpp"

namespace poseservo::apps {

struct PlotSeries {
  std::string name;
  std::vector<double> x, y;
  int width = 1;
  bool markers = false;
};

struct PlotPanel {
  std::string title, x_label, y_label;
  std::vector<PlotSeries> series;
  bool log_x = false;
  double y_min = NAN, y_max = NAN;  ///< NaN: from the data (y_min: min(0, data))
  std::vector<double> x_ticks;      ///< empty: five evenly spaced
  std::string x_tick_unit;          ///< appended to each x tick label (" s")
};

inline const cv::Scalar& plotColor(std::size_t i) {
  static const cv::Scalar colors[] = {{200, 80, 30}, {30, 150, 30}, {30, 30, 200}, {150, 30, 150},
                                      {0, 140, 200}, {120, 120, 0}, {0, 0, 0},     {90, 90, 90}};
  return colors[i % 8];
}

/// Draws one panel into `image` at `area` (legend on the right of the panel).
inline void drawPanel(cv::Mat& image, const cv::Rect& area, const PlotPanel& p) {
  const int left = area.x + 60, top = area.y + 35, pw = area.width - 60 - 140, ph = area.height - 35 - 45;
  double xlo = INFINITY, xhi = -INFINITY, ylo = 0, yhi = 1e-9;
  for (const auto& s : p.series) {
    for (double x : s.x)
      if (std::isfinite(x) && (!p.log_x || x > 0)) xlo = std::min(xlo, x), xhi = std::max(xhi, x);
    for (double y : s.y)
      if (std::isfinite(y)) ylo = std::min(ylo, y), yhi = std::max(yhi, y);
  }
  if (!std::isfinite(xlo)) xlo = 0, xhi = 1;
  if (std::isfinite(p.y_min)) ylo = p.y_min;
  if (std::isfinite(p.y_max)) yhi = p.y_max;
  const auto fx = [&](double x) { return p.log_x ? std::log(x) : x; };
  const double a = fx(xlo), b = std::max(fx(xhi), a + 1e-9);
  const auto X = [&](double x) { return left + int(pw * (fx(x) - a) / (b - a)); };
  const auto Y = [&](double y) { return top + ph - int(ph * (std::clamp(y, ylo, yhi) - ylo) / (yhi - ylo)); };
  const cv::Scalar black = cv::Scalar::all(0);
  cv::rectangle(image, cv::Rect(left, top, pw, ph), black);
  char label[64];
  for (int k = 0; k <= 4; ++k) {
    const double y = ylo + (yhi - ylo) * k / 4.0;
    std::snprintf(label, sizeof label, "%.3g", y);
    cv::putText(image, label, {area.x + 5, Y(y) + 4}, cv::FONT_HERSHEY_SIMPLEX, 0.4, black);
    cv::line(image, {left, Y(y)}, {left + pw, Y(y)}, cv::Scalar::all(225));
  }
  std::vector<double> ticks = p.x_ticks;
  if (ticks.empty())
    for (int k = 0; k <= 4; ++k)
      ticks.push_back(p.log_x ? std::exp(a + (b - a) * k / 4.0) : xlo + (xhi - xlo) * k / 4.0);
  for (double x : ticks) {
    std::snprintf(label, sizeof label, "%.3g%s", x, p.x_tick_unit.c_str());
    cv::putText(image, label, {X(x) - 12, top + ph + 18}, cv::FONT_HERSHEY_SIMPLEX, 0.4, black);
  }
  cv::putText(image, p.title + (p.y_label.empty() ? "" : " (" + p.y_label + ")"), {left, area.y + 22},
              cv::FONT_HERSHEY_SIMPLEX, 0.5, black);
  if (!p.x_label.empty())
    cv::putText(image, p.x_label, {left + pw / 2 - 40, area.y + area.height - 8}, cv::FONT_HERSHEY_SIMPLEX,
                0.45, black);
  for (std::size_t s = 0; s < p.series.size(); ++s) {
    const PlotSeries& series = p.series[s];
    std::vector<cv::Point> line;
    for (std::size_t i = 0; i < series.x.size() && i < series.y.size(); ++i)
      if (std::isfinite(series.x[i]) && std::isfinite(series.y[i]) && (!p.log_x || series.x[i] > 0))
        line.emplace_back(X(series.x[i]), Y(series.y[i]));
    cv::polylines(image, line, false, plotColor(s), series.width, cv::LINE_AA);
    if (series.markers)
      for (const auto& point : line) cv::circle(image, point, 3, plotColor(s), cv::FILLED, cv::LINE_AA);
    cv::putText(image, series.name, {left + pw + 10, top + 15 + 18 * int(s)}, cv::FONT_HERSHEY_SIMPLEX, 0.42,
                plotColor(s));
  }
}

/// Panels side by side, each `width` x `height` px, written as a PNG; throws InputError naming
/// the path when it cannot be written.
inline void plotPanels(const std::string& path, const std::vector<PlotPanel>& panels, int width = 720,
                       int height = 360) {
  cv::Mat image(height, width * int(std::max<std::size_t>(1, panels.size())), CV_8UC3, cv::Scalar::all(255));
  for (std::size_t i = 0; i < panels.size(); ++i)
    drawPanel(image, cv::Rect(int(i) * width, 0, width, height), panels[i]);
  if (!cv::imwrite(path, image)) throw InputError({path, -1, {}}, "cannot write the plot");
}

/// Several series against one time axis (s).
inline void plotTimeSeries(const std::string& path, const std::string& title, const std::string& unit,
                           const std::vector<double>& t,
                           const std::vector<std::pair<std::string, std::vector<double>>>& series) {
  PlotPanel panel;
  panel.title = title, panel.y_label = unit, panel.x_tick_unit = " s";
  for (const auto& [name, y] : series) panel.series.push_back({name, t, y});
  plotPanels(path, {panel});
}

/// The camera image with the object's contour where it should be seen (blue, at X_CO_desired)
/// and where it is estimated (green).
inline cv::Mat drawContours(const cv::Mat& color, const PinholeCamerad& camera,
                            const std::shared_ptr<const ViewModel>& model, const SE3d& X_CO_desired,
                            const std::vector<SE3d>& estimates) {
  cv::Mat overlay = color.clone();
  if (!model) return overlay;
  auto draw = [&](const SE3d& X_CO, const cv::Scalar& bgr) {
    const Eigen::Vector3d d = -(X_CO.rotationMatrix().transpose() * X_CO.translation());
    for (const auto& cp : model->views()[model->closestView(d)].contour) {
      Eigen::Vector2d px;
      if (camera.tryProject(X_CO * cp.p_O.cast<double>(), px, 0.01))
        cv::circle(overlay, {int(px.x()), int(px.y())}, 1, bgr, cv::FILLED);
    }
  };
  draw(X_CO_desired, {255, 60, 0});
  for (const SE3d& X_CO : estimates) draw(X_CO, {0, 220, 0});
  return overlay;
}

}  // namespace poseservo::apps
