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
#include "plot.hpp"
#include "poseservo/core/atomic_file.hpp"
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

// Three panels (VSD, MSSD, MSPD): recall against threshold, one line per named score set.
void plotCurves(const std::string& path, const std::vector<std::pair<std::string, eval::ArScores>>& lines) {
  std::vector<apps::PlotPanel> panels(3);
  const char* titles[] = {"VSD", "MSSD", "MSPD"};
  for (int k = 0; k < 3; ++k) {
    apps::PlotPanel& panel = panels[std::size_t(k)];
    panel.title = titles[k], panel.x_label = "threshold", panel.y_label = "recall", panel.y_min = 0,
    panel.y_max = 1;
    for (std::size_t i = 0; i < lines.size(); ++i) {
      const eval::ArScores& s = lines[i].second;
      const eval::RecallCurve& c = k == 0 ? s.vsd : k == 1 ? s.mssd : s.mspd;
      panel.series.push_back({lines[i].first, c.thresholds, c.recall, i == 0 ? 3 : 1});
    }
  }
  apps::plotPanels(path, panels, 480, 320);
}

}  // namespace

int main(int argc, char** argv) {
  try {
    std::string dataset, json_path, plot_path;
    std::vector<std::string> result_files;
    eval::Bop19Config config;
    bool quiet = false, no_vsd = false, no_add = false;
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
        .flag("--no-add", no_add,
              "skip ADD / ADD-S (not part of BOP-19; the costliest metric on dense meshes)")
        .text("--targets", config.targets_path, "targets file (<dataset>/test_targets_bop19.json)", "FILE")
        .number("--vsd-delta", config.vsd_delta, "VSD misalignment tolerance delta, m (0.015; ITODD: 0.005)")
        .numbers("--vsd-taus", config.vsd_taus, "VSD taus, fractions of the diameter (0.05,0.10,...,0.50)")
        .numbers("--vsd-thresholds", config.vsd_thresholds, "VSD correctness thresholds (0.05,...,0.50)")
        .numbers("--mssd-thresholds", config.mssd_thresholds, "MSSD thresholds, fractions of the diameter")
        .numbers("--mspd-thresholds", config.mspd_thresholds,
                 "MSPD thresholds, px at 640 px width (5,...,50)")
        .number("--max-sym-disc-step", config.max_symmetry_step,
                "continuous symmetries: largest step, fraction of the diameter (0.01)")
        .number("--visib-gt-min", config.visib_gt_min,
                "< 0 (BOP-19): the inst_count most visible instances are targets; >= 0: those this visible")
        .flag("--quiet", quiet, "no progress");
    if (!options.parse(argc, argv)) return 0;
    if (no_vsd) config.vsd = false;
    if (no_add) config.add = false;
    // Outputs that cannot be written fail now, not after the scoring.
    for (const std::string& out : {json_path, plot_path})
      if (!out.empty()) requireWritableParent(out);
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
      writeFileAtomically(json_path, json.dump(1) + "\n");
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
