#pragma once
/// Mesh-only RGB-D localizer: point pair features (Drost et al. 2010) with the improvements of
/// Vidal et al. 2018 (normal-aware model subsampling, neighbour-bin voting over the rotation
/// angle, one vote per quantised pair, pose clustering in SE(3)), support-plane removal,
/// point-to-plane ICP by projective association, and a verification score from depth agreement,
/// free-space violations and silhouette edges at the visible points of the object's view model.
///
/// Model/Data split: `PpfModel` is immutable (built once per mesh, cached on disk, shared between
/// threads); a `PpfLocalizer` owns its workspaces and is one thread's localizer.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "poseservo/core/camera.hpp"
#include "poseservo/core/se3.hpp"
#include "poseservo/geometry/mesh.hpp"
#include "poseservo/perception/localizer.hpp"
#include "poseservo/perception/rgbd_frame.hpp"
#include "poseservo/perception/tracker.hpp"
#include "poseservo/perception/view_model.hpp"

namespace poseservo {

class ConfigMap;

/// Offline model settings; readConfig keys = field names. Defaults: Drost's (tau_d = 0.05, 30 angle bins).
struct PpfModelConfig {
  double sampling_step = 0.05;  ///< of the object diameter: voxel size of the model points and distance bin
  int angle_bins = 30;          ///< bins over 2 pi for the rotation angle alpha; feature angles use half
  double normal_cluster_angle = 0.5;  ///< rad; points of one voxel whose normals differ more are kept apart
  int surface_samples = 40000;        ///< dense random surface samples before subsampling
  int max_bucket =
      64;  ///< entries kept per feature key (evenly spread): common features (coplanar pairs) vote little
  int color_points = 3000;  ///< surface points with their texture colour, for verification
  /// m: side of the surface patch a colour point's colour averages (the texture pyramid level whose
  /// texels match it), about a camera pixel's footprint on the object (1.3 mm at 0.8 m, fx 600);
  /// 0 reads the full-resolution texture. Fine print sampled texel by texel does not correlate with
  /// pixels that average it.
  double color_footprint = 0.0015;
  double symmetry_tolerance = 0.02;  ///< of the diameter: a rotation maps the surface onto itself within this
  /// Of the diameter: a half-turn about a principal axis that maps the surface onto itself within
  /// this, all but flip_misses of it, is a near-symmetry (a box's or a can's flip that the shape
  /// barely tells apart); the localizer tries each on its colour-checked candidates.
  double flip_tolerance = 0.05;
  double flip_misses = 0.2;  ///< fraction of the surface a near-symmetry may leave unmatched
  int seed = 1;
};
void readConfig(ConfigMap& map, PpfModelConfig& config);

/// Points with normals of one object and the hash table of their point pair features.
class PpfModel {
 public:
  /// Throws InvalidArgument for a mesh that fails validation or has no area. `cancelled` (may be
  /// empty) is polled every 64 model points of the pair table (milliseconds apart); true throws
  /// Cancelled.
  static PpfModel build(const TriangleMesh& mesh, const PpfModelConfig& config = {},
                        const ViewModel::CancelCheck& cancelled = {});
  /// Reads `cache_path` if it holds this mesh's model for this config, intact; otherwise builds
  /// and writes it (`rebuilt`, if given, is empty after a cache hit and says why otherwise). A
  /// cancelled build writes no cache.
  static PpfModel loadOrBuild(const TriangleMesh& mesh, const PpfModelConfig& config,
                              const std::string& cache_path, std::string* rebuilt = nullptr,
                              const ViewModel::CancelCheck& cancelled = {});
  static std::uint64_t cacheKey(const TriangleMesh& mesh, const PpfModelConfig& config);
  void write(const std::string& path) const;
  /// nullopt with `why` when missing, of another version or key, truncated or corrupt.
  static std::optional<PpfModel> read(const std::string& path, std::uint64_t key, std::string* why);

  const PpfModelConfig& config() const { return config_; }
  std::uint64_t key() const { return key_; }
  double diameter() const { return diameter_; }
  double distanceStep() const { return diameter_ * config_.sampling_step; }
  const Eigen::Matrix3Xf& points() const { return points_; }
  const Eigen::Matrix3Xf& normals() const { return normals_; }
  int featureBinCount() const { return int(table_offsets_.size()) - 1; }
  /// A surface point with its colour (RGB in [0, 1]: texture, vertex colour or material).
  struct ColorPoint {
    Eigen::Vector3f p, n, rgb;
  };
  const std::vector<ColorPoint>& colorPoints() const { return color_points_; }
  /// Whether the colours vary enough to tell poses apart (else colour is not used).
  bool textured() const { return textured_; }
  /// Rotations that map the mesh's shape onto itself (about principal axes through the centroid,
  /// continuous ones in 10 degree steps, closed under composition); the identity first. The
  /// localizer tries each on a geometric match and keeps the one whose colours agree best.
  const std::vector<SE3d>& shapeSymmetries() const { return symmetries_; }
  /// Half-turns about principal axes through the centroid that are not shape symmetries but map
  /// the shape onto itself within flip_tolerance (PpfModelConfig); at most three.
  const std::vector<SE3d>& nearFlips() const { return flips_; }
  std::size_t pairCount() const { return table_.size(); }

  /// Quantised key of the feature of (p1, n1) -> (p2, n2); -1 when the pair is too far apart or degenerate.
  /// Inline: the vote evaluates it for every scene pair.
  int featureKey(const Eigen::Vector3f& p1, const Eigen::Vector3f& n1, const Eigen::Vector3f& p2,
                 const Eigen::Vector3f& n2) const {
    const Eigen::Vector3f d = p2 - p1;
    const float dist = d.norm();
    const int dist_bin = int(dist / float(distanceStep()));
    if (dist < 1e-6f || dist_bin >= distance_bins_) return -1;
    const Eigen::Vector3f u = d / dist;
    const int a = angle_bins_;
    return ((dist_bin * a + angleBin(n1.dot(u))) * a + angleBin(n2.dot(u))) * a + angleBin(n1.dot(n2));
  }
  /// The model pairs with feature key `key`: entries (first point index, alpha of the pair).
  struct Entry {
    std::uint16_t point;
    std::uint16_t alpha;  ///< ppf_detail::angleTurns of the second point's angle about the first's frame
  };
  const Entry* entriesBegin(int key) const { return table_.data() + table_offsets_[std::size_t(key)]; }
  const Entry* entriesEnd(int key) const { return table_.data() + table_offsets_[std::size_t(key) + 1]; }
  /// Hints to the cache that key's offset into the table, then its entries, will be read soon (no
  /// effect on results; prefetchEntries reads the offset, so prefetchOffset some time before).
  void prefetchOffset(int key) const { __builtin_prefetch(table_offsets_.data() + key); }
  void prefetchEntries(int key) const {
    __builtin_prefetch(table_.data() + table_offsets_[std::size_t(key)]);
  }

 private:
  PpfModelConfig config_;
  std::uint64_t key_ = 0;
  double diameter_ = 0;
  Eigen::Matrix3Xf points_, normals_;
  std::vector<std::uint32_t> table_offsets_;
  std::vector<Entry> table_;
  std::vector<ColorPoint> color_points_;
  bool textured_ = false;
  std::vector<SE3d> symmetries_, flips_;
  static constexpr int kCosTable = 4096;
  std::vector<std::uint8_t> cos_bins_;  // feature angle bin of a cosine, by table lookup
  int angleBin(float cosine) const {
    return int(cos_bins_[std::size_t((std::clamp(cosine, -1.f, 1.f) + 1.f) * (0.5f * kCosTable) + 0.5f)]);
  }
  int angle_bins_ = 1, distance_bins_ = 1;
  void prepareQuantizer();
  void buildPairTable(const std::vector<Eigen::Vector3f>& points, const std::vector<Eigen::Vector3f>& normals,
                      const ViewModel::CancelCheck& cancelled);
};

namespace ppf_detail {
/// Rotation R with R n = +x (a fixed choice for n = -x), as used for both model and scene points.
Eigen::Matrix3f alignToX(const Eigen::Vector3f& n);
/// atan2(y, x) in [-pi, pi] by a polynomial in the ratio of the smaller to the larger magnitude
/// (Abramowitz & Stegun 4.4.49: |error| <= 2e-8 rad before float rounding); 0 for (0, 0).
/// Inline and branch-light: the vote takes one per scene pair.
inline float fastAtan2(float y, float x) {
  const float ax = std::abs(x), ay = std::abs(y), high = std::max(ax, ay);
  if (!(high > 0)) return 0.f;
  const float a = std::min(ax, ay) / high, s = a * a;
  float r = -0.0161657367f + s * 0.0028662257f;
  r = 0.0429096138f + s * r, r = -0.0752896400f + s * r, r = 0.1065626393f + s * r;
  r = -0.1420889944f + s * r, r = 0.1999355085f + s * r, r = -0.3333314528f + s * r;
  r = a + a * s * r;
  if (ay > ax) r = 1.57079632679f - r;
  if (x < 0) r = 3.14159265359f - r;
  return y < 0 ? -r : r;
}
/// Angle of R (p2 - p1) about x, measured from +y towards +z, with R = alignToX(n1).
inline float pairAngle(const Eigen::Vector3f& p1, const Eigen::Matrix3f& R1, const Eigen::Vector3f& p2) {
  const Eigen::Vector3f d = p2 - p1;
  return fastAtan2(R1.row(2).dot(d), R1.row(1).dot(d));
}
/// An angle in rad as a fraction of a turn in 1/65536 (rounded, modulo one turn): the difference of
/// two is their angle difference modulo 2 pi in 16-bit integer arithmetic, as the vote needs it.
inline std::uint16_t angleTurns(float alpha) {
  const float turns = alpha * float(65536.0 / (2 * 3.14159265358979323846));
  return std::uint16_t(int(turns + (turns >= 0 ? 0.5f : -0.5f)) & 0xFFFF);
}
/// Bin in [0, bins) of the angle difference `turns` (1/65536 of a turn), as floor(difference x bins / 2 pi).
inline int turnBin(std::uint16_t turns, int bins) {
  return int((std::uint32_t(turns) * std::uint32_t(bins)) >> 16);
}
/// X_CO that maps model reference point m (frame R_m) to scene point s (frame R_s) after turning by alpha.
SE3d poseFromVote(const Eigen::Vector3f& m, const Eigen::Matrix3f& R_m, const Eigen::Vector3f& s,
                  const Eigen::Matrix3f& R_s, float alpha);
/// Rotations about the principal axes through the centroid (10 degree steps) under which every
/// point has another within `tolerance`, closed under composition (at most 144); identity first.
std::vector<SE3d> shapeSymmetries(const std::vector<Eigen::Vector3f>& points, float tolerance);
/// The half-turns about the principal axes through the centroid, not in `symmetries`, under which
/// all but miss_fraction of the points have another within `tolerance`.
std::vector<SE3d> nearFlips(const std::vector<Eigen::Vector3f>& points, float tolerance, double miss_fraction,
                            const std::vector<SE3d>& symmetries);
/// Pearson correlation of the model's colour points (facing the camera; with depth, only where the
/// measurement is within inlier_distance of the model) with the image's colours: invariant to the
/// gain and offset of the lighting. 1 for an untextured model or no colour image, 0 with < 20 points.
double colorAgreement(const PpfModel& model, const PinholeCamerad& camera, const SE3d& X_CO,
                      const RgbdFrame& frame, double inlier_distance, std::size_t stride = 1);

/// Colour classes of the vote's colour gate, from RGB in [0, 1]: 0 = unknown (value < 0.1, too dark
/// for a hue: a shadow or a black part, any object may be there), 1 = grey (saturation < 0.2),
/// 2 + 3 sector + band = chromatic (16 hue sectors of 22.5 degrees from red, saturation bands
/// [0.2, 0.45), [0.45, 0.7), [0.7, 1]). Shading scales a surface's value, not its hue or saturation,
/// so a class belongs to the surface rather than to its lighting.
inline constexpr int kHueSectors = 16, kSaturationBands = 3;
inline constexpr int kColorClasses = 2 + kHueSectors * kSaturationBands;
int colorClass(float r, float g, float b);
/// The classes an object's surface can show: those whose neighbourhood (one hue sector and one
/// saturation band either side; for grey, grey and the palest band of every hue) holds at least
/// `min_fraction` of the colour points. Unknown is always plausible.
std::array<bool, kColorClasses> plausibleColorClasses(const std::vector<PpfModel::ColorPoint>& points,
                                                      double min_fraction);

/// Counter-clockwise convex hull of 2-D points (Andrew's monotone chain), then the corners that
/// turn by less than `min_turn` rad dropped one by one, the shallowest first: the outline of a
/// noisy sampling of a rectangle becomes its four corners. Fewer than three points are returned
/// as they are.
std::vector<Eigen::Vector2d> simplifiedHull(std::vector<Eigen::Vector2d> points, double min_turn);
/// The turn (rad, positive to the left) of a closed polygon at its corner i.
double outlineTurn(const std::vector<Eigen::Vector2d>& polygon, std::size_t i);
/// Whether a simplified outline is a rectangle's: at most eight corners, at least three of them
/// turning by more than 60 degrees (a disc's turns by ~20 degrees at each).
bool rectangularOutline(const std::vector<Eigen::Vector2d>& outline);

/// Whether the rectangle centred at `centre` with half-lengths `half_u` along the unit vector `u`
/// and `half_v` across it holds every point of `polygon` (2-D), to within `tolerance`: a face
/// laid onto a partly hidden patch must hold all of the patch that is seen.
bool rectangleHolds(const Eigen::Vector2d& centre, const Eigen::Vector2d& u, double half_u, double half_v,
                    const std::vector<Eigen::Vector2d>& polygon, double tolerance);

/// Sorts values of the form (key << 32) | index, given in increasing index order, by key, then
/// index, where every key is below 2^key_bits (<= 32): a stable least-significant-digit radix sort
/// of the key's bits only, 11 bits a pass, so O(n) per pass where std::sort is O(n log n).
/// `scratch` is its second buffer (resized as needed).
void radixSortByKey(std::vector<std::uint64_t>& keyed, int key_bits, std::vector<std::uint64_t>& scratch);

/// The partners of a reference point within distance d of it, as a range of a point list: every
/// point outside [first, last) has |x - x_ref| > d. Built from the prefix maxima and suffix minima
/// of x, so it holds for any order; the localizer's clouds are in voxel order, x first, and the
/// range is then a slab about 2 d wide of the scene rather than all of it.
class SlabRange {
 public:
  /// position_of(point) is the point's position (an Eigen 3-vector).
  template <class Points, class PositionOf>
  void build(const Points& points, PositionOf&& position_of) {
    prefix_max_.assign(points.size(), 0.f), suffix_min_.assign(points.size(), 0.f);
    float high = -std::numeric_limits<float>::infinity(), low = std::numeric_limits<float>::infinity();
    for (std::size_t i = 0; i < points.size(); ++i)
      prefix_max_[i] = high = std::max(high, position_of(points[i]).x());
    for (std::size_t i = points.size(); i-- > 0;)
      suffix_min_[i] = low = std::min(low, position_of(points[i]).x());
  }
  /// [first, last) for a reference point at x and distance d (a little wider: no rounding can drop a
  /// partner that the caller's own distance test would keep).
  std::pair<std::size_t, std::size_t> range(float x, float d) const {
    const float margin = d * (1.0f + 1e-5f) + 1e-7f;
    const auto first = std::lower_bound(prefix_max_.begin(), prefix_max_.end(), x - margin);
    const auto last = std::upper_bound(suffix_min_.begin(), suffix_min_.end(), x + margin);
    return {std::size_t(first - prefix_max_.begin()), std::size_t(last - suffix_min_.begin())};
  }

 private:
  std::vector<float> prefix_max_, suffix_min_;
};

/// The vote accumulator of one reference point: a count per (model point, alpha bin). Each row has
/// alpha_bins + 2 slots: the bins in slots 1..bins, slot 0 a copy of the last bin and slot bins + 1
/// of the first (made by peaks()), so that a bin's neighbours are the slots either side; the rows lie
/// end to end in blocks of kBlock slots after one guard slot. Counts saturate at kMaxVotes, so that
/// twice a count plus its neighbours fits 16 bits and the read-out vectorises.
class AlphaVotes {
 public:
  static constexpr std::size_t kBlock = 64;
  static constexpr std::int16_t kMaxVotes = 8191;
  /// Sizes for `model_points` rows of `alpha_bins` (kept when unchanged) and clears.
  void prepare(std::size_t model_points, int alpha_bins);
  void clear();
  void add(std::size_t point, int bin) {
    std::int16_t& votes = slots_[1 + point * row_slots_ + std::size_t(bin) + 1];
    votes = std::int16_t(votes + (votes < kMaxVotes));
  }
  /// add() without the saturation, for a caller that has shown no count can reach kMaxVotes.
  void addBelowMax(std::size_t point, int bin) { ++slots_[1 + point * row_slots_ + std::size_t(bin) + 1]; }
  /// addBelowMax for each entry of [entry, end) in the bin of its turn alpha_s - alpha (the vote's
  /// innermost loop). With PpfModelConfig's default of 30 bins the row arithmetic is shifts and
  /// adds with constants, not multiplications.
  void addEntriesBelowMax(const PpfModel::Entry* entry, const PpfModel::Entry* end, std::uint16_t alpha_s) {
    if (alpha_bins_ == 30)
      addEntriesBelowMaxWith<30>(entry, end, alpha_s);
    else
      addEntriesBelowMaxWith<0>(entry, end, alpha_s);
  }
  std::int16_t count(std::size_t point, int bin) const {
    return slots_[1 + point * row_slots_ + std::size_t(bin) + 1];
  }
  /// Vidal's neighbour voting at read-out: every bin with votes whose count plus half of each
  /// neighbour's (the bins wrap round) is >= fraction x the best such value, as (value,
  /// point x alpha_bins + bin), best first, ties by lower index.
  void peaks(float fraction, std::vector<std::pair<float, std::uint32_t>>& out);

 private:
  // Bins > 0: alpha_bins_ == Bins, known at compile time; 0: the general case.
  template <int Bins>
  void addEntriesBelowMaxWith(const PpfModel::Entry* entry, const PpfModel::Entry* end,
                              std::uint16_t alpha_s) {
    const std::size_t row = Bins > 0 ? std::size_t(Bins) + 2 : row_slots_;
    const int bins = Bins > 0 ? Bins : alpha_bins_;
    std::int16_t* const first_bin = slots_.data() + 2;
    for (; entry != end; ++entry)
      ++first_bin[std::size_t(entry->point) * row +
                  std::size_t(turnBin(std::uint16_t(alpha_s - entry->alpha), bins))];
  }

  std::size_t model_points_ = 0, row_slots_ = 2;
  int alpha_bins_ = 0;
  std::vector<std::int16_t> slots_, real_slot_, block_best_;  // real_slot_: -1 for a bin, 0 for padding
};
}  // namespace ppf_detail

/// Online settings; readConfig keys = field names.
struct PpfLocalizerConfig {
  double max_depth = 3.0;            ///< m; farther measurements are ignored
  int reference_stride = 5;          ///< every n-th scene point is a reference point (Drost: 1/5)
  double scene_sampling_step = 0;    ///< m; 0 = the smallest model distance step
  bool remove_support_plane = true;  ///< RANSAC plane covering >= plane_min_fraction of the points
  /// The support plane in the verification (with remove_support_plane): the silhouette check says
  /// nothing at contour points within 2 plane_distance of the plane whose outside pixel is on it
  /// (an object standing on a table meets it there), and a surface point on the plane is no
  /// support (the measurement there is the table's: a box sunk flush into it is not found).
  bool support_contact = true;
  double plane_distance = 0.008;  ///< m, inlier distance of the support plane
  double plane_min_fraction = 0.2;
  int plane_iterations = 150;
  double normal_radius = 0.012;  ///< m, neighbourhood of the scene normals
  double peak_fraction = 0.75;   ///< per reference point, alpha peaks >= this x the best are kept ...
  int peaks_per_reference = 3;   ///< ... at most this many
  /// Hinterstoisser et al. (2016): a reference point's scene pairs that share a feature key and a
  /// scene angle bin vote once (they would cast the same votes): flat and densely sampled regions
  /// stop outvoting the rest, and the vote does less work. Applies with angle_bins <= 64.
  bool vote_once_per_bin = true;
  double cluster_translation = 0.1;  ///< of the diameter
  double cluster_rotation = 0.35;    ///< rad
  /// A scene patch smaller than a model face (the face partly hidden) is laid along its outline's
  /// longest sides as well (a box two thirds under another object, its largest face up).
  bool partial_face_candidates = true;
  /// Of the partial-face candidates given the colour check, at most this many within nms_distance
  /// of each other: a small face fits many places on a larger plane (a lid, another box's face)
  /// as well as its own, and only colour tells them apart, so the checks go to several places.
  int partial_face_orientations_per_placement = 1;
  /// The partial-face candidates come from the largest this many scene patches that can be one of
  /// the object's faces partly hidden (fewer: less time, fewer boxes found under others;
  /// docs/LOCALIZER.md).
  int partial_face_patches = 8;
  int verified_clusters = 24;  ///< heaviest clusters per object refined by ICP and checked geometrically
  /// The clusters after those, up to this rank by votes, are checked geometrically as they are
  /// (no ICP: depth, silhouette, visibility), and the screened_verified that fit best are refined
  /// and checked too: a partly hidden object's cluster can rank low by votes but fit well.
  int screened_clusters = 160;
  int screened_verified = 12;
  int color_candidates = 12;           ///< of those, the best checked for colour and shape symmetries
  int orientations_per_placement = 4;  ///< of those, at most this many within nms_distance of each other
  int icp_iterations = 8;
  double icp_distance = 0.02;     ///< m, initial association window of ICP (shrinks to a third)
  double inlier_distance = 0.01;  ///< m, |measured - model depth| of a supporting point
  /// The detection score is the probability that a pose is right (ADD-S < 0.1 diameter): a
  /// logistic model of the verification's terms, sigma(w0 + w1 depth_agreement + w2 edge_agreement
  /// + w3 visible_fraction + w4 color_agreement + w5 visible_fraction color_agreement). The
  /// product term (w5 < 0) lets colour count for more when little of the object is in view: an
  /// occluded object has little geometry left to be judged by. Defaults fitted on every
  /// colour-checked candidate (lastCandidates) of the tuning scenes of docs/LOCALIZER.md (ten YCB
  /// objects, three procedural ones, frames without them).
  std::vector<double> score_weights{-28.393, 9.109, 4.033, 14.412, 20.316, -14.250};
  double min_score = 0.6;  ///< detections less likely to be right are dropped (chosen on the tuning scenes)
  double min_visible_fraction = 0.1;
  int max_instances = 1;      ///< per object and frame
  double nms_distance = 0.5;  ///< of the diameter: same-object detections closer are duplicates
  /// One surface, one object: the detections are taken most confident first over all objects, and
  /// one whose supported surface points (view points where the depth agrees) lie more than this
  /// fraction on the image region of a more confident detection of another object (disks about its
  /// supported points, 1.5 x their median spacing) is explaining the same surface and is dropped;
  /// that object's next candidate can then take its place. 1: off (every object judged alone).
  double max_shared_support = 0.5;
  /// Near flips (PpfModel::nearFlips): this many of each object's most confident colour-checked
  /// candidates are also tried turned by each flip (ICP, the colour's choice among shape
  /// symmetries, verification), and each is replaced by a turn more confident by flip_margin. 0: off.
  int flip_candidates = 2;
  double flip_margin = 0.05;
  bool tracker_refinement = true;  ///< finish the accepted poses with region + depth tracking
  double roi_radius = 1.0;         ///< of the diameter, around a hinted pose (detect with hints)
  double time_budget_ms = 0;       ///< > 0: stop verifying further clusters after this (best so far kept)
  /// Voting threads, the caller's included: each votes for its share of the reference points
  /// (same detections for any count). 1 in a loop that shares the cores with a tracker.
  int threads = 1;
  /// Colour gate: a textured object votes only with the scene points whose colour its surface can
  /// show (hue and saturation classes of the model's colour points, one class either side; too
  /// dark for a hue counts as any colour). Points of other objects then neither vote nor pair.
  bool color_gate = true;
  double color_gate_fraction = 0.05;  ///< of the model's colour points: a class needs this many nearby
  TrackerConfig tracker{};
};
void readConfig(ConfigMap& map, PpfLocalizerConfig& config);

/// Wall time of the last call in ms.
struct PpfTiming {
  double preprocess_ms = 0, vote_ms = 0, cluster_ms = 0, verify_ms = 0, refine_ms = 0, total_ms = 0;
  int scene_points = 0, reference_points = 0;
  int voting_points = 0;   ///< scene points voted on (after the colour gate), summed over the objects
  std::int64_t votes = 0;  ///< (model point, alpha) votes cast, summed over the objects
};

/// Verification of one pose against a frame (what the score is made of).
struct PoseVerification {
  /// depth_agreement x sqrt(edge_agreement) x min(1, visible / 0.3) x min(1, max(0, color_agreement) / 0.75):
  /// ranks one object's candidates
  double score = 0;
  /// The probability that the pose is right, from PpfLocalizerConfig.score_weights (0 below
  /// min_visible_fraction): a detection's score
  double confidence = 0;
  double depth_agreement = 0;   ///< supporting / (supporting + free-space violations + missing)
  double edge_agreement = 0;    ///< contour points whose outside pixel is not on the object surface
  double visible_fraction = 0;  ///< of the view's surface points: in the image and not occluded
  double color_agreement = 1;  ///< correlation of model and image colours at supported points (1: untextured)
};

/// A colour-checked candidate of the last detect call: what the score ranks and thresholds.
struct PpfCandidate {
  int obj_id = 0;
  SE3d X_CO;  ///< after ICP, the choice among shape symmetries and near flips (before the tracker refinement)
  PoseVerification check;
  /// Laid along a partly hidden face (PpfLocalizerConfig.partial_face_candidates).
  bool partial_face = false;
};

class PpfLocalizer {
 public:
  explicit PpfLocalizer(const PinholeCamerad& camera, const PpfLocalizerConfig& config = {});
  ~PpfLocalizer();
  PpfLocalizer(PpfLocalizer&&) noexcept;
  PpfLocalizer& operator=(PpfLocalizer&&) noexcept;

  /// Adds an object to look for. `view_model` gives the visible points for verification and refinement.
  void addObject(int obj_id, std::shared_ptr<const PpfModel> model,
                 std::shared_ptr<const ViewModel> view_model);
  int objectCount() const;

  /// Every object found in the frame, best first per object. Needs depth; colour (optional) is
  /// used by the tracker refinement. Throws InvalidArgument for an empty or mis-sized depth image.
  std::vector<Detection> detect(const RgbdFrame& frame);
  /// With hints: an object with hints votes only on the scene points near a hinted pose (within
  /// roi_radius diameters of its centre) or inside a hinted box, and each hinted pose is also
  /// refined and verified as a candidate. Objects without hints are looked for everywhere.
  std::vector<Detection> detect(const RgbdFrame& frame, const std::vector<LocalizerHint>& hints);
  /// Looks for the objects `obj_ids` only (the BOP-19 protocol gives each image's target objects;
  /// none: nothing is looked for), with hints as above. Throws InvalidArgument for an id never added.
  std::vector<Detection> detectOnly(const RgbdFrame& frame, const std::vector<int>& obj_ids,
                                    const std::vector<LocalizerHint>& hints = {});
  /// The OLT interface (LocalizerLike): detect() on the input frame.
  std::vector<Detection> localize(const LocalizerInput& input);

  /// Scores a pose of object `obj_id` (added before) against the frame as detect scores its
  /// candidates (it finds the frame's support plane again).
  PoseVerification verify(int obj_id, const SE3d& X_CO, const RgbdFrame& frame) const;
  const PpfTiming& timing() const;
  /// Every colour-checked candidate of the last detect call, per object in the order they are
  /// taken: by confidence, and the partial-face ones after the others when one of those clears
  /// min_score (the first of each object that clears min_score is its detection, unless a more
  /// confident detection of another object explains its surface: max_shared_support). Data for
  /// fitting score_weights.
  const std::vector<PpfCandidate>& lastCandidates() const;
  const PpfLocalizerConfig& config() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace poseservo
