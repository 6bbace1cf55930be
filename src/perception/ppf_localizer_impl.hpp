#pragma once
// Internal to the PPF localizer's files (ppf_model.cpp, ppf_voting.cpp, ppf_verification.cpp,
// ppf_localizer.cpp): the scene-side types and the localizer's workspace (Impl).
#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <functional>
#include <numbers>
#include <optional>
#include <vector>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>

#include "poseservo/core/error.hpp"
#include "poseservo/core/fork_join.hpp"
#include "poseservo/perception/ppf_localizer.hpp"
#include "poseservo/perception/tracker.hpp"

namespace poseservo {
namespace ppf_detail {

inline constexpr float kPi = std::numbers::pi_v<float>;
using Clock = std::chrono::steady_clock;
inline double msSince(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

struct ScenePoint {
  Eigen::Vector3f p, n;
  std::uint8_t color_class = 0;  ///< colorClass of the image around the point (0 without colour)
};

struct Hypothesis {
  SE3d X_CO;
  float votes;
  std::uint32_t reference = 0;  // index of the scene point that voted for it
};

// A planar patch: points of similar normal and offset; centroid, unit normal, in-plane principal axes.
struct PlanarPatch {
  Eigen::Vector3d centroid, normal, axis1, axis2;
  double extent1 = 0, extent2 = 0;  // standard deviations along the axes
  int count = 0;
  // Convex outline, counter-clockwise about the normal, in (axis1, axis2) coordinates about the
  // centroid, with the corners that turn by less than 20 degrees dropped: a rectangle's outline
  // is its four corners, whatever the noise along its sides.
  std::vector<Eigen::Vector2d> outline;
};

// Greedy grouping of points (positions, unit normals) into planar patches of at least `min_count`.
template <class Points>
std::vector<PlanarPatch> planarPatches(const Points& points, double offset_tolerance, double max_extent,
                                       int min_count, std::size_t max_patches) {
  const float cos_limit = std::cos(0.17f);  // 10 degrees
  std::vector<char> used(points.size(), 0);
  std::vector<PlanarPatch> patches;
  // A seed's members lie within max_extent of it: only its slab of the points is scanned.
  SlabRange slabs;
  slabs.build(points, [](const auto& point) -> const Eigen::Vector3f& { return point.p; });
  for (std::size_t seed = 0; seed < points.size(); ++seed) {
    if (used[seed]) continue;
    const Eigen::Vector3f n0 = points[seed].n, p0 = points[seed].p;
    std::vector<std::size_t> members;
    const auto [first, last] = slabs.range(p0.x(), float(max_extent));
    for (std::size_t j = std::max(seed, first); j < last; ++j)
      if (!used[j] && points[j].n.dot(n0) > cos_limit &&
          double(std::abs(n0.dot(points[j].p - p0))) < offset_tolerance &&
          double((points[j].p - p0).norm()) < max_extent)
        members.push_back(j);
    if (int(members.size()) < min_count) continue;
    PlanarPatch patch;
    Eigen::Vector3d c = Eigen::Vector3d::Zero(), n = Eigen::Vector3d::Zero();
    for (std::size_t j : members)
      c += points[j].p.template cast<double>(), n += points[j].n.template cast<double>(), used[j] = 1;
    c /= double(members.size());
    n.normalize();
    Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
    for (std::size_t j : members) {
      Eigen::Vector3d d = points[j].p.template cast<double>() - c;
      d -= n * n.dot(d);
      cov += d * d.transpose();
    }
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov / double(members.size()));
    patch.centroid = c, patch.normal = n;
    patch.axis1 = eig.eigenvectors().col(2);
    patch.axis2 = n.cross(patch.axis1).normalized();
    patch.extent1 = std::sqrt(std::max(0.0, eig.eigenvalues()(2)));
    patch.extent2 = std::sqrt(std::max(0.0, eig.eigenvalues()(1)));
    patch.count = int(members.size());
    std::vector<Eigen::Vector2d> in_plane;
    for (std::size_t j : members) {
      const Eigen::Vector3d d = points[j].p.template cast<double>() - c;
      in_plane.emplace_back(d.dot(patch.axis1), d.dot(patch.axis2));
    }
    patch.outline = simplifiedHull(std::move(in_plane), 0.35);
    patches.push_back(patch);
  }
  std::sort(patches.begin(), patches.end(), [](const auto& a, const auto& b) { return a.count > b.count; });
  if (patches.size() > max_patches) patches.resize(max_patches);
  return patches;
}

struct Candidate {
  SE3d X_CO;
  double votes = 0;
  PoseVerification check;
  bool partial_face = false;  // laid along a partly hidden face's outline (addPartialFaceCandidates)
};

// Smallest-eigenvalue direction of the neighbourhood's covariance, facing the camera.
inline bool pcaNormal(const Eigen::Matrix3Xf& neighbours, int count, const Eigen::Vector3f& p,
                      Eigen::Vector3f& normal) {
  if (count < 5) return false;
  const Eigen::Vector3f mean = neighbours.leftCols(count).rowwise().mean();
  const Eigen::Matrix3Xf centred = neighbours.leftCols(count).colwise() - mean;
  const Eigen::Matrix3f cov = centred * centred.transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3f> eig;
  eig.computeDirect(cov);
  normal = eig.eigenvectors().col(0);
  // A line-like neighbourhood (two small eigenvalues) has no reliable normal.
  if (!(eig.eigenvalues()(1) > 4 * eig.eigenvalues()(0)) || !normal.allFinite()) return false;
  if (normal.dot(p) > 0) normal = -normal;
  return true;
}

// sigma(w0 + w1 depth + w2 edge + w3 visible + w4 colour + w5 visible colour): PoseVerification.confidence.
inline double scoreProbability(const std::vector<double>& w, const PoseVerification& v) {
  const double z = w[0] + w[1] * v.depth_agreement + w[2] * v.edge_agreement + w[3] * v.visible_fraction +
                   w[4] * v.color_agreement + w[5] * v.visible_fraction * v.color_agreement;
  return 1.0 / (1.0 + std::exp(-z));
}

}  // namespace ppf_detail

using ppf_detail::Candidate;
using ppf_detail::Hypothesis;
using ppf_detail::PlanarPatch;
using ppf_detail::ScenePoint;

struct PpfLocalizer::Impl {
  struct Object {
    int obj_id;
    std::shared_ptr<const PpfModel> model;
    std::shared_ptr<const ViewModel> view_model;
    std::vector<Eigen::Matrix3f> model_frames;  // alignToX of each model normal
    int tracker_index = -1;
    std::vector<PlanarPatch> faces;  // the model's large flat faces (for views that show one plane)
    // The colour classes its surface can show (the gate applies to textured models only).
    std::array<bool, ppf_detail::kColorClasses> plausible_colors{};
  };

  // One voting thread's workspace: the accumulator, the peaks of one reference point, and the
  // hypotheses of its share of the reference points.
  struct VoteWorkspace {
    ppf_detail::AlphaVotes votes;
    // vote_once_per_bin: per feature key, the scene angle bins the current reference point has
    // voted with (bit b = bin b), and the keys to clear before the next one.
    std::vector<std::uint64_t> voted_bins;
    std::vector<int> voted_keys;
    std::vector<std::pair<int, std::uint32_t>> keyed;  // the current reference's partners: (key, index)
    std::int64_t votes_cast = 0;                       // for its share of the reference points
    std::vector<std::pair<float, std::uint32_t>> peaks;
    std::vector<Hypothesis> hypotheses;
  };

  PinholeCamerad camera;
  PpfLocalizerConfig config;
  std::vector<Object> objects;
  std::vector<Tracker> trackers;  // one per thread, each with every object: the refinement
  PpfTiming timing;
  // The last preprocessed frame's support plane (n, d), if it had one, for the verification:
  // where an object meets it the plane continues past the contour, and points on it are the table's.
  std::optional<Eigen::Vector4f> support_plane;
  std::vector<PpfCandidate> last_candidates;
  std::vector<ScenePoint> scene;
  bool scene_has_color = false;  // the frame had a colour image: the points carry colour classes
  std::vector<VoteWorkspace> vote_workspaces;  // one per voting thread
  std::unique_ptr<ForkJoinPool> vote_pool;     // config.threads > 1

  Impl(const PinholeCamerad& cam, const PpfLocalizerConfig& c)
      : camera(cam), config(c), vote_workspaces(std::size_t(std::max(1, c.threads))) {
    for (int w = 0; w < std::max(1, c.threads); ++w) trackers.emplace_back(cam, c.tracker);
    // No spinning after a loop: the localizer's thread shares the cores with the tracker's.
    if (c.threads > 1) vote_pool = std::make_unique<ForkJoinPool>(c.threads, std::chrono::microseconds(0));
  }

  const Object& object(int obj_id) const;

  static float depthAt(const cv::Mat& depth, int u, int v);
  /// The index of the pixel covering image coordinate x >= -0.5 (isInImage's range): pixel i covers
  /// [i - 0.5, i + 0.5). A truncation, not std::lround (a libm call per point).
  static int pixelIndex(double x) { return int(x + 0.5); }
  /// camera.tryProject(p_C, pixel, 0.05) and camera.isInImage(pixel), with the same arithmetic,
  /// inline: the verification and ICP take them once per model point, and the camera's are calls.
  bool projectAhead(const Eigen::Vector3d& p_C, Eigen::Vector2d& pixel) const {
    if (!(p_C.z() > 0.05)) return false;
    if (camera.hasDistortion()) return camera.tryProject(p_C, pixel, 0.05);
    pixel = {camera.fx() * (p_C.x() / p_C.z()) + camera.cx(),
             camera.fy() * (p_C.y() / p_C.z()) + camera.cy()};
    return true;
  }
  bool inImage(const Eigen::Vector2d& pixel) const {
    return pixel.x() >= -0.5 && pixel.y() >= -0.5 && pixel.x() < double(camera.width()) - 0.5 &&
           pixel.y() < double(camera.height()) - 0.5;
  }
  /// f(p_C, pixel, z) for each surface point of `view` at X_CO that projects in front of the
  /// camera into the image, z the depth measured at its pixel (<= 0: none): the one loop behind
  /// check()'s depth counts and supportedPixels().
  template <class F>
  void forEachProjectedSurfacePoint(const SparseView& view, const SE3d& X_CO, const cv::Mat& depth,
                                    F&& f) const {
    for (const auto& s : view.surface) {
      const Eigen::Vector3d p_C = X_CO * s.p_O.cast<double>();
      Eigen::Vector2d pixel;
      if (!projectAhead(p_C, pixel) || !inImage(pixel)) continue;
      f(p_C, pixel, depthAt(depth, pixelIndex(pixel.x()), pixelIndex(pixel.y())));
    }
  }

  void preprocess(const cv::Mat& depth, const cv::Mat& color, double step);

  // A scene voxel before its normal: the mean of its pixels' points and its middle pixel.
  struct VoxelMean {
    Eigen::Vector3f p, centre;
    int u, v;
  };
  std::vector<VoxelMean> voxelMeans(const cv::Mat& depth, double step, int stride) const;
  // Scene voxels at `step` with the pixel stride that puts samples about half a voxel apart at the
  // median depth; empty without valid depth.
  std::vector<VoxelMean> sceneVoxels(const cv::Mat& depth, double step) const;
  // A voxel's point with the normal of a 7 x 7 pixel neighbourhood of its middle pixel spanning
  // normal_radius, and the colour class there; false where the normal is undefined.
  bool voxelPoint(const cv::Mat& depth, const cv::Mat& color, const VoxelMean& m,
                  Eigen::Matrix3Xf& neighbours, ScenePoint& out) const;
  // The points (pointOf: with normals) of the voxels means[0], means[every], means[2 every], ...
  template <class PointOf>
  std::vector<ScenePoint> pointsOfVoxels(const std::vector<VoxelMean>& means, std::size_t every,
                                         const PointOf& pointOf) const;
  // Removes the support plane's voxels and those behind it; returns the plane (n, d) with n.p = d
  // and n towards the camera, or nothing when no plane holds plane_min_fraction of the voxels.
  std::optional<Eigen::Vector4f> removeSupportPlane(
      std::vector<VoxelMean>& means,
      const std::function<bool(const VoxelMean&, Eigen::Matrix3Xf&, ScenePoint&)>& pointOf) const;

  // The scene cloud at an object's own step (voxel means of the finer base cloud).
  std::vector<ScenePoint> resample(double step) const;

  // Votes of every reference point for (model point, alpha); returns the best poses.
  std::vector<Hypothesis> vote(const Object& object, const std::vector<ScenePoint>& cloud);
  bool addPartialFaceCandidates(const Object& object, const PlanarPatch& patch,
                                std::vector<Candidate>& candidates) const;
  static Candidate faceOnto(const PlanarPatch& face, const Eigen::Vector3d& axis1_C,
                            const Eigen::Vector3d& normal_C, const Eigen::Vector3d& centroid_C);
  // The votes of the reference points r = first, first + step, ... into `w`.
  void voteReferences(const Object& object, const std::vector<ScenePoint>& cloud,
                      const ppf_detail::SlabRange& slabs, std::size_t first, std::size_t step,
                      VoteWorkspace& w) const;

  // Greedy clustering in SE(3), heaviest first; each cluster's pose is its vote-weighted mean.
  // Symmetric poses of a symmetric shape are one placement: map each hypothesis to the variant whose
  // rotation is closest to the identity, so that their votes meet in one cluster.
  static void canonicalize(std::vector<Hypothesis>& hypotheses, const std::vector<SE3d>& symmetries);

  std::vector<Candidate> cluster(std::vector<Hypothesis>& hypotheses, double diameter) const;

  const SparseView& viewFor(const Object& object, const SE3d& X_CO) const;

  // Point-to-plane ICP against the measured depth, associating each visible model point with the
  // measurement at its pixel (projective association); the window shrinks to a third.
  SE3d icp(const Object& object, SE3d X_CO, const cv::Mat& depth) const;

  double colorAgreement(const Object& object, const SE3d& X_CO, const RgbdFrame& frame,
                        std::size_t stride = 1) const;

  // The shape symmetry of X_CO whose colours agree best (a geometric match cannot tell them apart).
  SE3d bestSymmetry(const Object& object, const SE3d& X_CO, const RgbdFrame& frame) const;
  // The candidate turned by `flip` (one of the model's near flips), refined and verified.
  Candidate flipped(const Object& object, const Candidate& candidate, const SE3d& flip,
                    const RgbdFrame& frame) const;
  // The first config.flip_candidates of the colour-checked list (best first) each replaced by its
  // most confident near flip where that is more confident than itself.
  void applyNearFlips(const Object& object, std::vector<Candidate>& list, const RgbdFrame& frame) const;
  // part(w, first, last) on contiguous shares of [0, count), one per voting thread (w = 0 is the
  // caller; one share when there are no threads or count < min_count). Returns the number of shares.
  template <class Part>
  int inShares(std::size_t count, std::size_t min_count, Part&& part) const {
    const int threads = vote_pool && count >= min_count ? vote_pool->threads() : 1;
    if (threads == 1) {
      part(0, std::size_t(0), count);
      return 1;
    }
    const auto share = [&](int w) { return std::size_t(w) * count / std::size_t(threads); };
    vote_pool->run(threads, [&](int w) { part(w, share(w), share(w + 1)); });
    return threads;
  }
  // The elements of `parts`' first `shares` vectors, in order.
  template <class T>
  static std::vector<T> joined(std::vector<std::vector<T>>& parts, int shares) {
    std::vector<T> all = std::move(parts[0]);
    for (int w = 1; w < shares; ++w)
      all.insert(all.end(), parts[std::size_t(w)].begin(), parts[std::size_t(w)].end());
    return all;
  }
  int threadCount() const { return vote_pool ? vote_pool->threads() : 1; }

  // body(i) for i in [0, count), spread over the voting threads where there are any: each thread
  // takes the next index left (the items differ in cost: a fixed split leaves a thread waiting).
  template <class Body>
  void forEachIndex(int count, Body&& body) const {
    forEachIndexOnThread(count, [&](int i, int) { body(i); });
  }
  // body(i, w): the same, w the thread's index in [0, threadCount()) (for its own workspace).
  template <class Body>
  void forEachIndexOnThread(int count, Body&& body) const {
    if (!vote_pool || count < 2) {
      for (int i = 0; i < count; ++i) body(i, 0);
      return;
    }
    std::atomic<int> next{0};
    vote_pool->run(threadCount(), [&](int w) {
      for (int i; (i = next++) < count;) body(i, w);
    });
  }

  // The verification terms of X_CO against the frame whose support plane (if any) is `plane`.
  PoseVerification check(const Object& object, const SE3d& X_CO, const RgbdFrame& frame, bool with_color,
                         const std::optional<Eigen::Vector4f>& plane) const;
  // The detect call's check: against the preprocessed frame's support plane.
  PoseVerification check(const Object& object, const SE3d& X_CO, const RgbdFrame& frame,
                         bool with_color = true) const {
    return check(object, X_CO, frame, with_color, support_plane);
  }
  // The support plane of a depth image (as preprocess finds it), for verify.
  std::optional<Eigen::Vector4f> supportPlaneOf(const cv::Mat& depth, double step) const;

  // The object's hints as a filter on scene points: near a hinted pose's centre or in a hinted box.
  std::vector<ScenePoint> withinHints(const Object& object, const std::vector<ScenePoint>& cloud,
                                      const std::vector<LocalizerHint>& hints) const;

  // The points whose colour the object can show (all of them when the gate does not apply).
  std::vector<ScenePoint> colorGated(const Object& object, std::vector<ScenePoint> cloud) const;

  double sceneStep() const;
  // One object's scene cloud (at its step, colour-gated, within its hints) and the vote on it.
  struct Voted {
    std::vector<ScenePoint> cloud;
    std::vector<Hypothesis> hypotheses;
  };
  Voted voteFor(const Object& object, double step, const std::vector<LocalizerHint>& hints);
  // The vote's clusters, the planar-face and the hinted candidates (const: objects in parallel).
  std::vector<Candidate> candidatesFrom(const Object& object, Voted& voted,
                                        const std::vector<LocalizerHint>& hints, int share,
                                        const RgbdFrame& frame) const;
  void addFaceCandidates(const Object& object, const std::vector<ScenePoint>& cloud,
                         std::vector<Candidate>& candidates) const;
  std::vector<Candidate> verifyCandidates(const Object& object, std::vector<Candidate> candidates,
                                          const RgbdFrame& frame, ppf_detail::Clock::time_point start,
                                          int share);
  // The image pixels of the view's surface points that the depth supports at X_CO (as check counts them).
  std::vector<cv::Point2f> supportedPixels(const Object& object, const SE3d& X_CO,
                                           const cv::Mat& depth) const;
  // The detections (object index, pose) from each object's verified candidates, best first.
  std::vector<std::pair<std::size_t, Candidate>> interpretScene(
      const std::vector<std::pair<std::size_t, std::vector<Candidate>>>& per_object,
      const cv::Mat& depth) const;
  // `only`: the objects to look for (null: every one added).
  std::vector<Detection> detect(const RgbdFrame& frame, const std::vector<LocalizerHint>& hints = {},
                                const std::vector<int>* only = nullptr);

  // A few tracker iterations on the same frame; kept only if the verification does not get worse.
  void refineWithTracker(const Object& object, const RgbdFrame& frame, Candidate& candidate,
                         Tracker& tracker) const;
};

}  // namespace poseservo
