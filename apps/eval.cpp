// poseservo-eval: BOP-19 scores (AR, AR_VSD, AR_MSSD, AR_MSPD) of one or more results CSVs.
//
//   poseservo-eval --dataset DIR --results a.csv[,b.csv...] [--split test] [--threads N]
//                  [--json scores.json] [--plot curves.png] [--no-vsd] [--quiet]
// Prints a table (overall and per object), writes the scores as JSON and the recall-vs-threshold
// curves of each metric as a PNG.
#include <cstdio>
#include <exception>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "command_line.hpp"
#include "poseservo/core/error.hpp"
#include "poseservo/dataset/bop.hpp"
#include "poseservo/eval/bop_evaluation.hpp"

namespace {

using namespace poseservo;
using apps::OptionTable;

nlohmann::json toJson(const eval::ArScores& s) {
  auto curve = [](const eval::RecallCurve& c) {
    return nlohmann::json{{"thresholds", c.thresholds}, {"recall", c.recall}};
  };
  return {
      {"auc_add", s.auc_add}, {"auc_adds", s.auc_adds}, {"auc_add_s", s.auc_add_s}, {"ar", s.ar},
      {"ar_vsd", s.ar_vsd},   {"ar_mssd", s.ar_mssd},   {"ar_mspd", s.ar_mspd},     {"targets", s.targets},
      {"vsd", curve(s.vsd)},  {"mssd", curve(s.mssd)},  {"mspd", curve(s.mspd)}};
}

// Three panels (VSD, MSSD, MSPD): recall against threshold, one polyline per named score set.
void plotCurves(const std::string& path, const std::vector<std::pair<std::string, eval::ArScores>>& lines) {
  const int w = 360, h = 300, pad = 40;
  cv::Mat image(h, 3 * w, CV_8UC3, cv::Scalar::all(255));
  const cv::Scalar colors[] = {{0, 0, 0},      {200, 80, 30},  {30, 150, 30}, {30, 30, 200},
                               {150, 30, 150}, {30, 150, 200}, {120, 120, 0}, {90, 90, 90}};
  const char* titles[] = {"VSD", "MSSD", "MSPD"};
  for (int panel = 0; panel < 3; ++panel) {
    const int x0 = panel * w + pad, y0 = h - pad, pw = w - 2 * pad, ph = h - 2 * pad;
    cv::rectangle(image, cv::Rect(x0, y0 - ph, pw, ph), cv::Scalar::all(0));
    cv::putText(image, titles[panel], cv::Point(x0 + pw / 2 - 20, 25), cv::FONT_HERSHEY_SIMPLEX, 0.6,
                cv::Scalar::all(0));
    for (std::size_t k = 0; k < lines.size(); ++k) {
      const auto& s = lines[k].second;
      const eval::RecallCurve& c = panel == 0 ? s.vsd : panel == 1 ? s.mssd : s.mspd;
      const cv::Scalar color = colors[k % 8];
      if (panel == 0)
        cv::putText(image, lines[k].first, cv::Point(x0 + 5, y0 - ph + 16 + 15 * int(k)),
                    cv::FONT_HERSHEY_SIMPLEX, 0.42, color);
      if (c.thresholds.empty()) continue;
      const double lo = c.thresholds.front(), hi = c.thresholds.back();
      std::vector<cv::Point> line;
      for (std::size_t t = 0; t < c.thresholds.size(); ++t)
        line.emplace_back(x0 + int(pw * (c.thresholds[t] - lo) / std::max(1e-12, hi - lo)),
                          y0 - int(ph * c.recall[t]));
      cv::polylines(image, line, false, color, k == 0 ? 3 : 1, cv::LINE_AA);
    }
    // Axis ends: the threshold range of the first curve, recall 0 and 1.
    const auto& first = lines.empty() ? eval::RecallCurve{}
                                      : (panel == 0   ? lines[0].second.vsd
                                         : panel == 1 ? lines[0].second.mssd
                                                      : lines[0].second.mspd);
    if (!first.thresholds.empty()) {
      char lo[16], hi[16];
      std::snprintf(lo, sizeof lo, "%g", first.thresholds.front());
      std::snprintf(hi, sizeof hi, "%g", first.thresholds.back());
      cv::putText(image, lo, cv::Point(x0 - 10, y0 + 15), cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar::all(0));
      cv::putText(image, hi, cv::Point(x0 + pw - 15, y0 + 15), cv::FONT_HERSHEY_SIMPLEX, 0.4,
                  cv::Scalar::all(0));
    }
    cv::putText(image, "0", cv::Point(x0 - 12, y0 + 4), cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar::all(0));
    cv::putText(image, "1", cv::Point(x0 - 12, y0 - ph + 4), cv::FONT_HERSHEY_SIMPLEX, 0.4,
                cv::Scalar::all(0));
    cv::putText(image, "threshold", cv::Point(x0 + pw / 2 - 35, h - 10), cv::FONT_HERSHEY_SIMPLEX, 0.45,
                cv::Scalar::all(0));
    cv::putText(image, "recall", cv::Point(x0 - 38, y0 - ph / 2 + 4), cv::FONT_HERSHEY_SIMPLEX, 0.4,
                cv::Scalar::all(0));
  }
  if (!cv::imwrite(path, image)) throw InputError({path, -1, {}}, "cannot write the plot");
}

}  // namespace

int main(int argc, char** argv) {
  try {
    std::string dataset, json_path, plot_path;
    std::vector<std::string> result_files;
    eval::Bop19Config config;
    bool quiet = false, no_vsd = false;
    OptionTable options(
        "usage: poseservo-eval --dataset DIR --results a.csv[,b.csv] [options]\n"
        "Scores pose estimates by the BOP-19 protocol (AR, AR_VSD, AR_MSSD, AR_MSPD, ADD(-S)).");
    options.text("--dataset", dataset, "BOP dataset root", "DIR")
        .list("--results", result_files, "results CSV files (BOP format), compared side by side")
        .text("--split", config.split, "split folder (test)")
        .number("--threads", config.threads, "threads scoring images")
        .text("--json", json_path, "write the scores as JSON", "FILE")
        .text("--plot", plot_path, "write the recall curves as PNG", "FILE")
        .flag("--no-vsd", no_vsd, "skip VSD (no rendering)")
        .flag("--quiet", quiet, "no progress");
    if (!options.parse(argc, argv)) return 0;
    if (no_vsd) config.vsd = false;
    if (dataset.empty() || result_files.empty())
      throw InvalidArgument("--dataset DIR and --results FILE are required");
    std::vector<eval::Bop19Scores> all;
    std::vector<std::string> names;
    nlohmann::json json = nlohmann::json::object();
    for (const auto& file : result_files) {
      const std::vector<bop::Result> results = bop::readResults(file);
      const auto progress = [quiet](int done, int total) {
        if (quiet || (done % 10 != 0 && done != total)) return;
        std::fprintf(stderr, "\r  scoring %d/%d images", done, total);
        if (done == total) std::fputc('\n', stderr);
      };
      all.push_back(eval::evaluateBop19(dataset, results, config, progress));
      names.push_back(std::filesystem::path(file).stem().string());
      nlohmann::json entry = toJson(all.back().overall);
      for (const auto& [obj, s] : all.back().per_object) entry["per_object"][std::to_string(obj)] = toJson(s);
      for (const auto& [scene, s] : all.back().per_scene)
        entry["per_scene"][std::to_string(scene)] = toJson(s);
      entry["estimates_used"] = all.back().estimates_used;
      entry["estimates_ignored"] = all.back().estimates_ignored;
      entry["seconds"] = all.back().seconds;
      json[names.back()] = entry;
    }
    std::printf("%-24s %7s %7s %7s %7s %8s %8s %8s\n", "results", "AR", "AR_VSD", "AR_MSSD", "AR_MSPD",
                "ADD(-S)", "targets", "time_s");
    for (std::size_t k = 0; k < all.size(); ++k) {
      const auto& s = all[k].overall;
      std::printf("%-24s %7.4f %7.4f %7.4f %7.4f %8.4f %8d %8.1f\n", names[k].c_str(), s.ar, s.ar_vsd,
                  s.ar_mssd, s.ar_mspd, s.auc_add_s, s.targets, all[k].seconds);
      for (const auto& [obj, o] : all[k].per_object)
        std::printf("  obj %-18d %7.4f %7.4f %7.4f %7.4f %8.4f %8d\n", obj, o.ar, o.ar_vsd, o.ar_mssd,
                    o.ar_mspd, o.auc_add_s, o.targets);
    }
    if (!json_path.empty()) {
      std::ofstream(json_path) << json.dump(1) << '\n';
      std::printf("scores: %s\n", json_path.c_str());
    }
    if (!plot_path.empty()) {
      // One results file: its overall curve and one per object; several: one overall curve each.
      std::vector<std::pair<std::string, eval::ArScores>> lines;
      for (std::size_t k = 0; k < all.size(); ++k) lines.emplace_back(names[k], all[k].overall);
      if (all.size() == 1)
        for (const auto& [obj, o] : all[0].per_object) lines.emplace_back("obj " + std::to_string(obj), o);
      plotCurves(plot_path, lines);
      std::printf("curves: %s\n", plot_path.c_str());
    }
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "poseservo-eval: %s\n", e.what());
    return 1;
  }
}
