#pragma once
/// The BOP-19 evaluation protocol: errors of every estimate against every ground-truth instance
/// of its object in its image, greedy matching in decreasing score per threshold, recall pooled
/// over the targets of test_targets_bop19.json, AR_VSD, AR_MSSD, AR_MSPD and AR, overall, per
/// object and per scene (bop_toolkit's eval_bop19_pose.py; facts in ../shared/reference).
#include <functional>
#include <map>
#include <string>
#include <vector>

#include "poseservo/core/camera.hpp"
#include "poseservo/dataset/bop.hpp"

namespace poseservo::eval {

/// Protocol parameters; the defaults are BOP-19's. Lengths in metres.
struct Bop19Config {
  std::string split = "test";
  std::string targets_path{};             ///< empty: <root>/test_targets_bop19.json
  double vsd_delta = 0.015;               ///< m: 15 mm for every BOP dataset but ITODD (5 mm)
  std::vector<double> vsd_taus{};         ///< fractions of the diameter; empty: 0.05, 0.10, ..., 0.50
  std::vector<double> vsd_thresholds{};   ///< VSD error thresholds; empty: 0.05, ..., 0.50
  std::vector<double> mssd_thresholds{};  ///< fractions of the diameter; empty: 0.05, ..., 0.50
  std::vector<double> mspd_thresholds{};  ///< pixels at 640 px image width; empty: 5, 10, ..., 50
  double max_symmetry_step = 0.01;        ///< the toolkit's max_sym_disc_step: the largest distance a
                                          ///< surface point moves between two discretised symmetries,
                                          ///< as a fraction of the diameter
  /// Which ground-truth instances are targets (the toolkit's `visib_gt_min`). < 0, BOP-19: per
  /// image and object, the `inst_count` most visible instances of the targets file; >= 0: every
  /// instance of a target object with visib_fract >= this. Either way the count of targets is
  /// the count of valid instances, and an estimate matched to another instance is no hit.
  double visib_gt_min = -1.0;
  bool vsd = true, mssd = true, mspd = true;  ///< which errors to compute
  bool add = true;                            ///< ADD / ADD-S areas under the curve
  double add_max_error = 0.1;                 ///< m, end of the ADD(-S) accuracy curve
  int threads = 2;                            ///< images are scored in parallel
};

/// The camera the VSD depth maps are rendered with: K with its principal point moved by -0.5 px.
/// The official toolkit renders with OpenGL, which samples pixel (i, j) at u = i + 0.5, v = j + 0.5
/// of the projection u = fx X / Z + cx; this project's renderer samples it at u = i, v = j (pixel
/// (0, 0) is the centre of the top-left pixel, docs/ARCHITECTURE.md). Rendering with cx - 0.5,
/// cy - 0.5 samples the toolkit's points, so VSD matches it (a silhouette edge can move by one
/// pixel otherwise: ~1e-3 of AR_VSD). Depth along the optical axis does not depend on K; VSD
/// still turns it into distances along the rays with the true K.
PinholeCamera<double> vsdRenderCamera(const Eigen::Matrix3d& K, int width, int height);

/// Recall at each threshold of one error type (VSD: averaged over its taus).
struct RecallCurve {
  std::vector<double> thresholds;
  std::vector<double> recall;
};

/// Scores of a set of targets.
struct ArScores {
  double ar = 0.0, ar_vsd = 0.0, ar_mssd = 0.0, ar_mspd = 0.0;
  int targets = 0;
  RecallCurve vsd, mssd, mspd;
  /// Tracking metrics: area under the ADD, ADD-S and ADD(-S) (ADD-S for objects with symmetries)
  /// accuracy curves up to 10 cm, over the targets' best-scored estimates (a missing one scores 0).
  double auc_add = 0.0, auc_adds = 0.0, auc_add_s = 0.0;
};

struct Bop19Scores {
  ArScores overall;
  std::map<int, ArScores> per_object;  ///< by obj_id
  std::map<int, ArScores> per_scene;   ///< by scene_id
  int estimates_used = 0;              ///< after keeping the top inst_count per (image, object)
  int estimates_ignored = 0;           ///< for images or objects that are not targets
  double seconds = 0.0;
};

/// One estimate's errors against each ground-truth instance of its object in its image, for
/// each (tau, threshold) combination flattened as errors[gt][k] (the caller's convention).
struct EstimateErrors {
  double score = 0.0;
  std::vector<std::vector<double>> errors;  ///< [gt instance][parameter set]
};

/// Greedy BOP matching for one (image, object) and one parameter set `k` with threshold `th`:
/// estimates in decreasing score, each to the still unmatched valid ground truth (a target
/// visible enough) with the lowest error strictly below th; invalid ones are never candidates, as
/// in bop_toolkit's pose_matching. Returns the number of matches.
int matchGreedy(const std::vector<EstimateErrors>& estimates, const std::vector<bool>& gt_valid,
                std::size_t k, double threshold);

/// Progress: (images scored, images in all); called from worker threads.
using EvalProgress = std::function<void(int, int)>;

/// Scores `results` on the dataset at `root` (models/, test_targets_bop19.json, <split>/<scene>/).
/// Throws InputError for missing or malformed dataset files, results naming unknown scenes,
/// images or objects, non-orthonormal rotations, or different times within one image.
/// Estimates for existing images and objects that are not targets are counted and left out.
Bop19Scores evaluateBop19(const std::string& root, const std::vector<bop::Result>& results,
                          const Bop19Config& config = {}, const EvalProgress& progress = {});

/// Area under the accuracy-threshold curve of ADD(-S) errors up to `max_error` (0.1 m usually),
/// normalised to [0, 1]: mean of max(0, 1 - e / max_error).
double areaUnderCurve(const std::vector<double>& errors, double max_error = 0.1);

/// ROC AUC of a score: the probability that a random positive scores above a random negative
/// (ties count half), by sorting and rank counting. NaN when either side is empty.
double rocAuc(std::vector<double> positives, std::vector<double> negatives);

}  // namespace poseservo::eval
