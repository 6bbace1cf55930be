// The PPF localizer proper: SE(3) clustering, ICP, the candidates' verification order, the
// tracker's refinement; the public class. The scene cloud is in ppf_scene.cpp.
#include "poseservo/perception/ppf_localizer.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include "poseservo/core/config.hpp"
#include "poseservo/core/error.hpp"
#include "poseservo/core/log.hpp"
#include "ppf_localizer_impl.hpp"

namespace poseservo {

using ppf_detail::Clock;
using ppf_detail::msSince;
using ppf_detail::pcaNormal;
using ppf_detail::planarPatches;

namespace {

/// The range of every numeric field (a 1e-9 m sampling step would run for ever, a min_score of 5
/// silently find nothing): checked where a YAML file is read, naming its line, and again by the
/// constructor for configs built in code. Config is PpfLocalizerConfig, const or not.
template <class Config, class Visit>
void visitRangedFields(Config& c, Visit&& visit) {
  visit("max_depth", c.max_depth, Range::positive(100));
  visit("reference_stride", c.reference_stride, Range::closed(1, 1000));
  visit("plane_distance", c.plane_distance, Range::positive(1));
  visit("plane_min_fraction", c.plane_min_fraction, Range::unit());
  visit("plane_iterations", c.plane_iterations, Range::closed(0, 1e6));
  visit("normal_radius", c.normal_radius, Range::positive(1));
  visit("peak_fraction", c.peak_fraction, Range::positive(1));
  visit("peaks_per_reference", c.peaks_per_reference, Range::closed(1, 1000));
  visit("cluster_translation", c.cluster_translation, Range::positive(10));
  visit("cluster_rotation", c.cluster_rotation, Range::positive(3.2));
  visit("verified_clusters", c.verified_clusters, Range::closed(1, 1e5));
  visit("color_candidates", c.color_candidates, Range::closed(1, 1e5));
  visit("screened_clusters", c.screened_clusters, Range::closed(0, 1e5));
  visit("screened_verified", c.screened_verified, Range::closed(0, 1e5));
  visit("orientations_per_placement", c.orientations_per_placement, Range::closed(1, 1000));
  visit("partial_face_orientations_per_placement", c.partial_face_orientations_per_placement,
        Range::closed(1, 1000));
  visit("partial_face_patches", c.partial_face_patches, Range::closed(0, 1000));
  visit("icp_iterations", c.icp_iterations, Range::closed(0, 1000));
  visit("icp_distance", c.icp_distance, Range::positive(1));
  visit("inlier_distance", c.inlier_distance, Range::positive(1));
  visit("min_score", c.min_score, Range::unit());
  visit("min_visible_fraction", c.min_visible_fraction, Range::unit());
  visit("max_instances", c.max_instances, Range::closed(1, 1000));
  visit("nms_distance", c.nms_distance, Range::closed(0, 100));
  visit("max_shared_support", c.max_shared_support, Range::unit());
  visit("flip_candidates", c.flip_candidates, Range::closed(0, 1000));
  visit("flip_margin", c.flip_margin, Range::unit());
  visit("time_budget_ms", c.time_budget_ms, Range::closed(0, 1e7));
  visit("threads", c.threads, Range::closed(1, 64));
  visit("color_gate_fraction", c.color_gate_fraction, Range::unit());
}

/// 0 (the model's own step) or a step of at least 1 mm: finer would take for ever.
bool validSamplingStep(double step) { return step == 0 || (step >= 0.001 && step <= 0.5); }
constexpr const char* kSamplingStepRange = "0 (the model's step) or in [0.001, 0.5] m";

/// The score's logistic model: a bias, one weight per verification term and one for the
/// visible x colour product, all finite.
bool validScoreWeights(const std::vector<double>& w) {
  return w.size() == 6 && std::all_of(w.begin(), w.end(), [](double x) { return std::isfinite(x); });
}
constexpr const char* kScoreWeights =
    "6 finite numbers (bias, depth, edge, visible, colour, visible x colour)";

}  // namespace

void readConfig(ConfigMap& map, PpfLocalizerConfig& c) {
  visitRangedFields(c,
                    [&](const char* key, auto& value, const Range& range) { map.field(key, value, range); });
  map.field("scene_sampling_step", c.scene_sampling_step);
  if (!validSamplingStep(c.scene_sampling_step))
    map.fail("scene_sampling_step",
             detail::concat("expected ", kSamplingStepRange, ", got ", c.scene_sampling_step));
  map.field("score_weights", c.score_weights);
  if (!validScoreWeights(c.score_weights))
    map.fail("score_weights",
             detail::concat("expected ", kScoreWeights, ", got ", c.score_weights.size(), " values"));
  map.field("remove_support_plane", c.remove_support_plane)
      .field("support_contact", c.support_contact)
      .field("color_gate", c.color_gate)
      .field("vote_once_per_bin", c.vote_once_per_bin)
      .field("partial_face_candidates", c.partial_face_candidates)
      .field("tracker_refinement", c.tracker_refinement)
      .field("tracker", c.tracker);
}

const PpfLocalizer::Impl::Object& PpfLocalizer::Impl::object(int obj_id) const {
  for (const auto& o : objects)
    if (o.obj_id == obj_id) return o;
  throw InvalidArgument(detail::concat("PpfLocalizer: object ", obj_id, " was not added"));
}

// Greedy clustering in SE(3), heaviest first; each cluster's pose is its vote-weighted mean.
// Symmetric poses of a symmetric shape are one placement: map each hypothesis to the variant whose
// rotation is closest to the identity, so that their votes meet in one cluster.
void PpfLocalizer::Impl::canonicalize(std::vector<Hypothesis>& hypotheses,
                                      const std::vector<SE3d>& symmetries) {
  if (symmetries.size() < 2) return;
  for (auto& h : hypotheses) {
    const Eigen::Matrix3d& R = h.X_CO.rotationMatrix();
    std::size_t best = 0;
    double best_trace = -4;
    for (std::size_t k = 0; k < symmetries.size(); ++k) {
      const Eigen::Matrix3d& S = symmetries[k].rotationMatrix();
      // trace(R S), by its nine products rather than the whole product
      const double trace = R.row(0).dot(S.col(0)) + R.row(1).dot(S.col(1)) + R.row(2).dot(S.col(2));
      if (trace > best_trace) best_trace = trace, best = k;
    }
    if (best) h.X_CO = h.X_CO * symmetries[best];
  }
}

std::vector<Candidate> PpfLocalizer::Impl::cluster(std::vector<Hypothesis>& hypotheses,
                                                   double diameter) const {
  std::sort(hypotheses.begin(), hypotheses.end(),
            [](const auto& a, const auto& b) { return a.votes > b.votes; });
  struct Cluster {
    SE3d seed;
    Eigen::Vector4d seed_q;  // the seed's quaternion coefficients (each member is compared with it)
    Eigen::Vector3d t_sum = Eigen::Vector3d::Zero();
    Eigen::Vector4d q_sum = Eigen::Vector4d::Zero();
    double votes = 0;
  };
  std::vector<Cluster> clusters;
  const double max_t2 = std::pow(config.cluster_translation * diameter, 2);
  const double min_trace = 1 + 2 * std::cos(config.cluster_rotation);
  for (const auto& h : hypotheses) {
    Cluster* home = nullptr;
    for (auto& c : clusters) {
      if ((c.seed.translation() - h.X_CO.translation()).squaredNorm() > max_t2) continue;
      if ((c.seed.rotationMatrix().transpose() * h.X_CO.rotationMatrix()).trace() < min_trace) continue;
      home = &c;
      break;
    }
    Eigen::Quaterniond q = h.X_CO.quaternion();
    if (!home) home = &clusters.emplace_back(Cluster{h.X_CO, q.coeffs()});
    if (q.coeffs().dot(home->seed_q) < 0) q.coeffs() = -q.coeffs();
    home->t_sum += h.votes * h.X_CO.translation();
    home->q_sum += h.votes * q.coeffs();
    home->votes += double(h.votes);
  }
  std::vector<Candidate> candidates;
  for (const auto& c : clusters) {
    Eigen::Quaterniond q;
    q.coeffs() = c.q_sum / c.q_sum.norm();  // normalised: a proper rotation, not an average of matrices
    candidates.push_back({SE3d::fromQuaternion(q, c.t_sum / c.votes), c.votes, {}});
  }
  std::sort(candidates.begin(), candidates.end(),
            [](const auto& a, const auto& b) { return a.votes > b.votes; });
  return candidates;
}

// Point-to-plane ICP against the depth image, associating each visible model point with the
// measurement at its pixel (projective association; the window shrinks to a third), the measured
// point taken on the model point's ray.
// With s = z / p_C.z the measured point is q_C = s p_C, in the object frame q_O = R^T (q_C - t) =
// s p_O + (s - 1) R^T t; the residual is n_O . (p_O - q_O) and its Jacobian in the body twist
// [n_O; q_O x n_O] (tracker_detail::pointToPlaneResidual's, without the frame changes).
SE3d PpfLocalizer::Impl::icp(const Object& object, SE3d X_CO, const cv::Mat& depth) const {
  for (int it = 0; it < config.icp_iterations; ++it) {
    const double window = config.icp_distance *
                          (1.0 - (2.0 / 3.0) * double(it) / double(std::max(1, config.icp_iterations - 1)));
    const SparseView& view = viewFor(object, X_CO);
    const Eigen::Matrix3d R = X_CO.rotationMatrix();
    const Eigen::Vector3d t = X_CO.translation(), c_O = R.transpose() * t;
    Eigen::Matrix<double, 6, 6> H = Eigen::Matrix<double, 6, 6>::Zero();  // lower triangle only
    Eigen::Matrix<double, 6, 1> g = Eigen::Matrix<double, 6, 1>::Zero();
    int used = 0;
    for (const auto& s : view.surface) {
      const Eigen::Vector3d p_O = s.p_O.cast<double>(), p_C = R * p_O + t;
      Eigen::Vector2d pixel;
      if (!projectAhead(p_C, pixel) || !inImage(pixel)) continue;
      const float z = depthAt(depth, pixelIndex(pixel.x()), pixelIndex(pixel.y()));
      if (z <= 0 || std::abs(double(z) - p_C.z()) > window) continue;
      const double scale = double(z) / p_C.z();
      const Eigen::Vector3d q_O = scale * p_O + (scale - 1.0) * c_O, n_O = s.normal_O.cast<double>();
      Eigen::Matrix<double, 6, 1> J;
      J << n_O, q_O.cross(n_O);
      for (int col = 0; col < 6; ++col)
        for (int row = col; row < 6; ++row) H(row, col) += J[row] * J[col];
      g += J * n_O.dot(p_O - q_O);
      ++used;
    }
    if (used < 12) break;
    H.diagonal().array() += 1e-6 * double(used);
    const Eigen::Matrix<double, 6, 1> step =
        -Eigen::LDLT<Eigen::Matrix<double, 6, 6>, Eigen::Lower>(H).solve(g);
    if (!step.allFinite()) break;
    X_CO = X_CO * SE3d::exp(step);
    if (step.norm() < 1e-5) break;
  }
  return X_CO;
}

// The object's hints as a filter on scene points: near a hinted pose's centre or in a hinted box.
std::vector<ScenePoint> PpfLocalizer::Impl::withinHints(const Object& object,
                                                        const std::vector<ScenePoint>& cloud,
                                                        const std::vector<LocalizerHint>& hints) const {
  std::vector<ScenePoint> kept;
  const double radius = config.roi_radius * object.model->diameter();
  for (const auto& p : cloud) {
    const Eigen::Vector3d q = p.p.cast<double>();
    Eigen::Vector2d pixel;
    const bool projected = camera.tryProject(q, pixel, 0.05);
    for (const auto& h : hints) {
      if (h.obj_id != object.obj_id) continue;
      if (h.X_CO && h.X_CO->allFinite() && (q - h.X_CO->translation()).norm() < radius) {
        kept.push_back(p);
        break;
      }
      if (h.box && projected) {
        const auto& b = *h.box;
        const double margin = 0.1 * std::max(b[2], b[3]);
        if (pixel.x() >= b[0] - margin && pixel.x() <= b[0] + b[2] + margin && pixel.y() >= b[1] - margin &&
            pixel.y() <= b[1] + b[3] + margin) {
          kept.push_back(p);
          break;
        }
      }
    }
  }
  return kept;
}

// The finest sampling step the objects need (or the configured one).
double PpfLocalizer::Impl::sceneStep() const {
  double step = config.scene_sampling_step;
  if (step <= 0) {
    step = 1e9;
    for (const auto& o : objects) step = std::min(step, o.model->distanceStep());
  }
  return step;
}

// The object's cloud (restricted to its hints) and its vote.
PpfLocalizer::Impl::Voted PpfLocalizer::Impl::voteFor(const Object& object, double step,
                                                      const std::vector<LocalizerHint>& hints) {
  const double object_step =
      std::max(step, config.scene_sampling_step > 0 ? 0.0 : object.model->distanceStep());
  const bool hinted = std::any_of(hints.begin(), hints.end(), [&](const LocalizerHint& h) {
    return h.obj_id == object.obj_id && ((h.X_CO && h.X_CO->allFinite()) || h.box);
  });
  Voted voted;
  voted.cloud = colorGated(object, object_step > step * 1.2 ? resample(object_step) : scene);
  if (hinted) voted.cloud = withinHints(object, voted.cloud, hints);
  timing.voting_points += int(voted.cloud.size());
  voted.hypotheses = vote(object, voted.cloud);
  return voted;
}

// Clusters the vote, then adds the planar-face and hinted candidates.
std::vector<Candidate> PpfLocalizer::Impl::candidatesFrom(const Object& object, Voted& voted,
                                                          const std::vector<LocalizerHint>& hints, int share,
                                                          const RgbdFrame& frame) const {
  canonicalize(voted.hypotheses, object.model->shapeSymmetries());
  auto candidates = cluster(voted.hypotheses, object.model->diameter());
  // Each instance looked for gets its own share of clusters and colour checks.
  const std::size_t verified = std::size_t(std::max(1, config.verified_clusters * share)),
                    screened = std::size_t(std::max(0, config.screened_clusters * share)),
                    screened_verified = std::size_t(std::max(0, config.screened_verified * share));
  const bool screening = screened > verified && screened_verified > 0;
  if (screening && candidates.size() > verified) {
    // The rest, up to rank `screened`, best fitting first (ties by votes).
    if (candidates.size() > screened) candidates.resize(screened);
    const auto rest = candidates.begin() + std::ptrdiff_t(verified);
    for (auto c = rest; c != candidates.end(); ++c) c->check = check(object, c->X_CO, frame, false);
    std::stable_sort(rest, candidates.end(),
                     [](const Candidate& a, const Candidate& b) { return a.check.score > b.check.score; });
  }
  const std::size_t kept = verified + (screening ? screened_verified : 0);
  if (candidates.size() > kept) candidates.resize(kept);
  addFaceCandidates(object, voted.cloud, candidates);
  // A hinted pose is a candidate too (verified like the clusters).
  for (const auto& h : hints)
    if (h.obj_id == object.obj_id && h.X_CO && h.X_CO->allFinite() && h.X_CO->translation().z() > 0.05)
      candidates.insert(candidates.begin(), Candidate{*h.X_CO, 0.0, {}});
  return candidates;
}

// Geometry first (ICP, depth and silhouette) for every candidate, then colour and the choice among
// shape symmetries for the best few; best first.
std::vector<Candidate> PpfLocalizer::Impl::verifyCandidates(const Object& object,
                                                            std::vector<Candidate> candidates,
                                                            const RgbdFrame& frame, Clock::time_point start,
                                                            int share) {
  const auto t0 = Clock::now();
  auto by_score = [](const auto& a, const auto& b) { return a.check.score > b.check.score; };
  // Candidates are independent: both steps are spread over the voting threads.
  const auto each = [&](std::vector<Candidate>& list, auto&& body) {
    forEachIndex(int(list.size()), [&](int i) { body(list[std::size_t(i)]); });
  };
  const auto over_budget = [&] {
    return config.time_budget_ms > 0 && msSince(start) > config.time_budget_ms;
  };
  each(candidates, [&](Candidate& c) {
    if (over_budget()) {
      c.check = {};
      return;
    }
    c.X_CO = icp(object, c.X_CO, frame.depth);
    c.check = check(object, c.X_CO, frame, false);
  });
  std::sort(candidates.begin(), candidates.end(), by_score);
  // A few orientations per placement: more would crowd out other instances and look-alikes;
  // fewer would lose the orientation only colour can tell.
  // The partial-face candidates get slots (and orientations per placement) of their own: many of
  // them fit the geometry of a face well, and they would crowd the clusters out of the colour
  // check.
  std::vector<Candidate> distinct;
  const double nms = config.nms_distance * object.model->diameter();
  const int cluster_slots = std::max(1, config.color_candidates * share), face_slots = 4 * share;
  int clusters_taken = 0, faces_taken = 0;
  for (const auto& c : candidates) {
    if (clusters_taken >= cluster_slots && faces_taken >= face_slots) break;
    int& taken = c.partial_face ? faces_taken : clusters_taken;
    const int slots = c.partial_face ? face_slots : cluster_slots;
    if (taken >= slots) continue;
    const auto same_place = std::count_if(distinct.begin(), distinct.end(), [&](const Candidate& d) {
      return d.partial_face == c.partial_face && (d.X_CO.translation() - c.X_CO.translation()).norm() < nms;
    });
    const int per_place =
        c.partial_face ? config.partial_face_orientations_per_placement : config.orientations_per_placement;
    if (same_place < per_place) distinct.push_back(c), ++taken;
  }
  each(distinct, [&](Candidate& c) {
    c.X_CO = bestSymmetry(object, c.X_CO, frame);
    c.check = check(object, c.X_CO, frame, true);
  });
  // The final order is the detection score's (the product above only ranks the geometric checks).
  const auto by_confidence = [](const auto& a, const auto& b) {
    return a.check.confidence > b.check.confidence;
  };
  std::sort(distinct.begin(), distinct.end(), by_confidence);
  if (!over_budget()) {
    applyNearFlips(object, distinct, frame);
    std::sort(distinct.begin(), distinct.end(), by_confidence);
  }
  // The partial-face candidates are a fallback: they place a box that no cluster can, but where a
  // cluster is confident, theirs is the less precise placement within the face.
  if (std::any_of(distinct.begin(), distinct.end(), [&](const Candidate& c) {
        return !c.partial_face && c.check.confidence >= config.min_score;
      }))
    std::stable_partition(distinct.begin(), distinct.end(),
                          [](const Candidate& c) { return !c.partial_face; });
  timing.verify_ms += msSince(t0);
  return distinct;
}

void PpfLocalizer::Impl::applyNearFlips(const Object& object, std::vector<Candidate>& list,
                                        const RgbdFrame& frame) const {
  const auto& flips = object.model->nearFlips();
  if (flips.empty() || !object.model->textured() || frame.color.empty()) return;
  const std::size_t heads = std::min(list.size(), std::size_t(config.flip_candidates));
  std::vector<Candidate> turned(heads * flips.size());
  forEachIndex(int(turned.size()), [&](int i) {
    const auto k = std::size_t(i);
    turned[k] = flipped(object, list[k / flips.size()], flips[k % flips.size()], frame);
  });
  // A turn must be clearly more confident: where colour barely tells the two apart (a can's plain
  // lid against its plain bottom), the candidate's own orientation came from the vote.
  for (std::size_t k = 0; k < turned.size(); ++k) {
    Candidate& head = list[k / flips.size()];
    if (turned[k].check.confidence > head.check.confidence + config.flip_margin) head = turned[k];
  }
}

std::vector<Detection> PpfLocalizer::Impl::detect(const RgbdFrame& frame,
                                                  const std::vector<LocalizerHint>& hints,
                                                  const std::vector<int>* only) {
  const auto start = Clock::now();
  timing = {};
  last_candidates.clear();
  checkFrame(frame, camera, false, true, "PpfLocalizer: frame");
  std::vector<Detection> detections;
  if (objects.empty()) return detections;
  const double step = sceneStep();
  preprocess(frame.depth, frame.color, step);
  timing.scene_points = int(scene.size());
  timing.reference_points = int((scene.size() + std::size_t(std::max(1, config.reference_stride)) - 1) /
                                std::size_t(std::max(1, config.reference_stride)));
  timing.preprocess_ms = msSince(start);
  if (scene.size() < 10) return (timing.total_ms = msSince(start)), detections;
  const int share = std::clamp(config.max_instances, 1, 4);
  std::vector<std::size_t> chosen;
  for (std::size_t i = 0; i < objects.size(); ++i)
    if (!only || std::find(only->begin(), only->end(), objects[i].obj_id) != only->end()) chosen.push_back(i);
  // Each object's vote spreads its reference points over the threads, but the clustering that
  // follows is serial per object: all objects are voted one after the other, then clustered side
  // by side (each thread taking the next object left), then verified one after the other. Under a
  // time budget they go one by one, so that it cuts the verification of the last objects only.
  std::vector<std::pair<std::size_t, std::vector<Candidate>>> per_object;
  const std::size_t group = config.time_budget_ms > 0 ? 1 : std::max<std::size_t>(1, chosen.size());
  for (std::size_t first = 0; first < chosen.size(); first += group) {
    const std::size_t count = std::min(group, chosen.size() - first);
    auto t0 = Clock::now();
    std::vector<Voted> voted;
    for (std::size_t k = 0; k < count; ++k) voted.push_back(voteFor(objects[chosen[first + k]], step, hints));
    timing.vote_ms += msSince(t0);
    t0 = Clock::now();
    std::vector<std::vector<Candidate>> candidates(count);
    forEachIndex(int(count), [&](int i) {
      const auto k = std::size_t(i);
      candidates[k] = candidatesFrom(objects[chosen[first + k]], voted[k], hints, share, frame);
    });
    timing.cluster_ms += msSince(t0);
    for (std::size_t k = 0; k < count; ++k) {
      const Object& object = objects[chosen[first + k]];
      std::vector<Candidate> verified =
          verifyCandidates(object, std::move(candidates[k]), frame, start, share);
      for (const auto& c : verified)
        last_candidates.push_back({object.obj_id, c.X_CO, c.check, c.partial_face});
      per_object.push_back({chosen[first + k], std::move(verified)});
    }
  }
  const auto t0 = Clock::now();
  auto taken = interpretScene(per_object, frame.depth);
  // The detections are refined side by side, each thread with its own tracker (initialised
  // afresh for each detection, so that which thread takes which changes nothing).
  if (config.tracker_refinement)
    forEachIndexOnThread(int(taken.size()), [&](int i, int w) {
      auto& [index, candidate] = taken[std::size_t(i)];
      refineWithTracker(objects[index], frame, candidate, trackers[std::size_t(w)]);
    });
  for (const auto& [index, a] : taken)
    detections.push_back({objects[index].obj_id, a.X_CO, a.check.confidence});
  timing.refine_ms += msSince(t0);
  timing.total_ms = msSince(start);
  return detections;
}

// A few tracker iterations on the same frame; kept only if the verification does not get worse.
void PpfLocalizer::Impl::refineWithTracker(const Object& object, const RgbdFrame& frame, Candidate& candidate,
                                           Tracker& tracker) const {
  const bool color = !frame.color.empty();
  if (!color && !config.tracker.depth.enabled) return;
  for (int i = 0; i < tracker.objectCount(); ++i) tracker.setActive(i, i == object.tracker_index);
  try {
    tracker.initialize(object.tracker_index, candidate.X_CO, frame);
    tracker.track(frame);
    const SE3d refined = tracker.poses()[std::size_t(object.tracker_index)].X_CO;
    const PoseVerification again = check(object, refined, frame);
    if (again.score >= candidate.check.score - 0.02) candidate.X_CO = refined, candidate.check = again;
  } catch (const InvalidArgument&) {
    // A frame without colour for a tracker that needs it: keep the ICP pose.
  }
}

namespace {
void validate(const PpfLocalizerConfig& c) {
  visitRangedFields(c, [](const char* key, const auto& value, const Range& range) {
    require(std::isfinite(double(value)) && range.contains(double(value)), "PpfLocalizerConfig.", key,
            " must be ", range.describe(), ", got ", value);
  });
  require(validSamplingStep(c.scene_sampling_step), "PpfLocalizerConfig.scene_sampling_step must be ",
          kSamplingStepRange, ", got ", c.scene_sampling_step);
  require(validScoreWeights(c.score_weights), "PpfLocalizerConfig.score_weights must be ", kScoreWeights,
          ", got ", c.score_weights.size(), " values");
  require(std::isfinite(c.roi_radius) && Range::positive(100).contains(c.roi_radius),
          "PpfLocalizerConfig.roi_radius must be in (0, 100], got ", c.roi_radius);
}
}  // namespace

PpfLocalizer::PpfLocalizer(const PinholeCamerad& camera, const PpfLocalizerConfig& config)
    : impl_((validate(config), std::make_unique<Impl>(camera, config))) {}
PpfLocalizer::~PpfLocalizer() = default;
PpfLocalizer::PpfLocalizer(PpfLocalizer&&) noexcept = default;
PpfLocalizer& PpfLocalizer::operator=(PpfLocalizer&&) noexcept = default;

void PpfLocalizer::addObject(int obj_id, std::shared_ptr<const PpfModel> model,
                             std::shared_ptr<const ViewModel> view_model) {
  require(model && view_model, "PpfLocalizer::addObject: object ", obj_id,
          " needs a PPF model and a view model");
  require(!view_model->views().empty(), "PpfLocalizer::addObject: the view model of object ", obj_id,
          " is empty");
  for (const auto& o : impl_->objects)
    require(o.obj_id != obj_id, "PpfLocalizer::addObject: object ", obj_id, " added twice");
  Impl::Object object{obj_id, std::move(model), view_model, {}, -1, {}};
  for (Eigen::Index i = 0; i < object.model->normals().cols(); ++i)
    object.model_frames.push_back(ppf_detail::alignToX(object.model->normals().col(i)));
  struct Point {
    Eigen::Vector3f p, n;
  };
  std::vector<Point> points;
  for (Eigen::Index i = 0; i < object.model->points().cols(); ++i)
    points.push_back({object.model->points().col(i), object.model->normals().col(i)});
  object.faces = planarPatches(points, 0.5 * object.model->distanceStep(), object.model->diameter(), 12, 8);
  object.plausible_colors =
      ppf_detail::plausibleColorClasses(object.model->colorPoints(), impl_->config.color_gate_fraction);
  for (Tracker& tracker : impl_->trackers)
    object.tracker_index = tracker.addObject(std::to_string(obj_id), view_model);
  impl_->objects.push_back(std::move(object));
}

int PpfLocalizer::objectCount() const { return int(impl_->objects.size()); }

std::vector<Detection> PpfLocalizer::detect(const RgbdFrame& frame) { return impl_->detect(frame); }
std::vector<Detection> PpfLocalizer::detect(const RgbdFrame& frame, const std::vector<LocalizerHint>& hints) {
  return impl_->detect(frame, hints);
}
std::vector<Detection> PpfLocalizer::detectOnly(const RgbdFrame& frame, const std::vector<int>& obj_ids,
                                                const std::vector<LocalizerHint>& hints) {
  for (int id : obj_ids) impl_->object(id);  // throws for an object never added
  return impl_->detect(frame, hints, &obj_ids);
}

std::vector<Detection> PpfLocalizer::localize(const LocalizerInput& input) {
  require(input.frame != nullptr, "PpfLocalizer::localize: no frame");
  return impl_->detect(*input.frame);
}

PoseVerification PpfLocalizer::verify(int obj_id, const SE3d& X_CO, const RgbdFrame& frame) const {
  checkFrame(frame, impl_->camera, false, true, "PpfLocalizer::verify: frame");
  const Impl::Object& object = impl_->object(obj_id);
  return impl_->check(object, X_CO, frame, true, impl_->supportPlaneOf(frame.depth, impl_->sceneStep()));
}

const PpfTiming& PpfLocalizer::timing() const { return impl_->timing; }
const std::vector<PpfCandidate>& PpfLocalizer::lastCandidates() const { return impl_->last_candidates; }
const PpfLocalizerConfig& PpfLocalizer::config() const { return impl_->config; }

}  // namespace poseservo
