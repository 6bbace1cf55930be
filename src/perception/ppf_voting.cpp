// The PPF vote: the colour gate's classes, the (model point, alpha) accumulator and its
// read-out, and the voting of the reference points over the localizer's threads.
#include <algorithm>
#include <array>
#include <cmath>

#include "poseservo/perception/ppf_localizer.hpp"
#include "ppf_localizer_impl.hpp"

namespace poseservo {

using ppf_detail::kPi;

namespace ppf_detail {
int colorClass(float r, float g, float b) {
  const float high = std::max({r, g, b}), low = std::min({r, g, b});
  if (!(high >= 0.1f)) return 0;
  const float saturation = (high - low) / high;
  if (saturation < 0.2f) return 1;
  float hue;  // in [0, 6): 0 red, 2 green, 4 blue
  if (high == r)
    hue = (g - b) / (high - low) + (g < b ? 6.f : 0.f);
  else if (high == g)
    hue = (b - r) / (high - low) + 2.f;
  else
    hue = (r - g) / (high - low) + 4.f;
  const int sector = std::clamp(int(hue * float(kHueSectors) / 6.f), 0, kHueSectors - 1);
  const int band = saturation < 0.45f ? 0 : saturation < 0.7f ? 1 : 2;
  return 2 + kSaturationBands * sector + band;
}

std::array<bool, kColorClasses> plausibleColorClasses(const std::vector<PpfModel::ColorPoint>& points,
                                                      double min_fraction) {
  std::array<int, kColorClasses> count{};
  for (const auto& cp : points) ++count[std::size_t(colorClass(cp.rgb.x(), cp.rgb.y(), cp.rgb.z()))];
  const auto at = [&](int sector, int band) {
    return count[std::size_t(2 + kSaturationBands * ((sector + kHueSectors) % kHueSectors) + band)];
  };
  std::array<bool, kColorClasses> plausible{};
  const double needed = min_fraction * double(points.size());
  plausible[0] = true;
  int grey = count[1];
  for (int sector = 0; sector < kHueSectors; ++sector) grey += at(sector, 0);
  plausible[1] = double(grey) >= needed;
  for (int sector = 0; sector < kHueSectors; ++sector)
    for (int band = 0; band < kSaturationBands; ++band) {
      int near = 0;
      for (int ds = -1; ds <= 1; ++ds)
        for (int db = std::max(0, band - 1); db <= std::min(kSaturationBands - 1, band + 1); ++db)
          near += at(sector + ds, db);
      plausible[std::size_t(2 + kSaturationBands * sector + band)] = double(near) >= needed;
    }
  return plausible;
}

void AlphaVotes::prepare(std::size_t model_points, int alpha_bins) {
  if (model_points == model_points_ && alpha_bins == alpha_bins_) return clear();
  model_points_ = model_points, alpha_bins_ = alpha_bins, row_slots_ = std::size_t(alpha_bins) + 2;
  const std::size_t used = model_points * row_slots_, blocks = (used + kBlock - 1) / kBlock;
  slots_.assign(blocks * kBlock + 2, 0);
  real_slot_.assign(blocks * kBlock, 0);
  for (std::size_t i = 0; i < used; ++i) {
    const std::size_t b = i % row_slots_;
    real_slot_[i] = b >= 1 && b <= std::size_t(alpha_bins) ? std::int16_t(-1) : std::int16_t(0);
  }
  block_best_.assign(blocks, 0);
}

void AlphaVotes::clear() { std::fill(slots_.begin(), slots_.end(), std::int16_t(0)); }

// Twice (count + half of each neighbour) in 16-bit integers, 64 slots at a time (vectorised); then
// only the blocks that can hold a peak are read slot by slot. Padding slots are masked out.
void AlphaVotes::peaks(float fraction, std::vector<std::pair<float, std::uint32_t>>& out) {
  out.clear();
  std::int16_t* slots = slots_.data() + 1;
  const std::size_t bins = std::size_t(alpha_bins_);
  for (std::size_t m = 0; m < model_points_; ++m) {
    std::int16_t* row = slots + m * row_slots_;
    row[0] = row[bins], row[bins + 1] = row[1];
  }
  std::int16_t best = 0;
  for (std::size_t block = 0; block < block_best_.size(); ++block) {
    const std::int16_t* a = slots + block * kBlock;
    const std::int16_t* real = real_slot_.data() + block * kBlock;
    std::int16_t block_best = 0;
    for (std::size_t i = 0; i < kBlock; ++i) {
      const auto twice = std::int16_t(2 * a[i] + a[i - 1] + a[i + 1]);
      block_best = std::max(block_best, std::int16_t(twice & real[i] & -std::int16_t(a[i] != 0)));
    }
    block_best_[block] = block_best;
    best = std::max(best, block_best);
  }
  if (best == 0) return;
  const float threshold = fraction * (0.5f * float(best));
  for (std::size_t block = 0; block < block_best_.size(); ++block) {
    if (0.5f * float(block_best_[block]) < threshold) continue;
    for (std::size_t i = block * kBlock; i < (block + 1) * kBlock; ++i) {
      if (slots[i] == 0 || !real_slot_[i]) continue;
      const float v = 0.5f * float(2 * slots[i] + slots[i - 1] + slots[i + 1]);
      if (v >= threshold) out.push_back({v, std::uint32_t(i / row_slots_ * bins + i % row_slots_ - 1)});
    }
  }
  std::sort(out.begin(), out.end(), [](const auto& x, const auto& y) {
    return x.first > y.first || (x.first == y.first && x.second < y.second);
  });
}
}  // namespace ppf_detail

std::vector<ScenePoint> PpfLocalizer::Impl::colorGated(const Object& object,
                                                       std::vector<ScenePoint> cloud) const {
  if (!config.color_gate || !object.model->textured() || !scene_has_color) return cloud;
  std::erase_if(cloud, [&](const ScenePoint& s) { return !object.plausible_colors[s.color_class]; });
  return cloud;
}

// The reference points are dealt out in turn (thread w takes every threads-th, from the w-th: the
// work is spread evenly whatever the scene's density), and the hypotheses joined in reference order:
// the same hypotheses in the same order for any thread count.
std::vector<Hypothesis> PpfLocalizer::Impl::vote(const Object& object, const std::vector<ScenePoint>& cloud) {
  const std::size_t stride = std::size_t(std::max(1, config.reference_stride));
  const std::size_t references = (cloud.size() + stride - 1) / stride;
  const int threads = int(vote_workspaces.size());
  ppf_detail::SlabRange slabs;
  slabs.build(cloud, [](const ScenePoint& s) -> const Eigen::Vector3f& { return s.p; });
  const auto run = [&](int w) {
    VoteWorkspace& workspace = vote_workspaces[std::size_t(w)];
    workspace.hypotheses.clear();
    workspace.votes_cast = 0;
    voteReferences(object, cloud, slabs, std::size_t(w) * stride, std::size_t(threads) * stride, workspace);
  };
  if (vote_pool && references >= std::size_t(threads))
    vote_pool->run(threads, run);
  else
    for (int w = 0; w < threads; ++w) run(w);
  std::vector<Hypothesis> hypotheses;
  for (const VoteWorkspace& w : vote_workspaces) {
    hypotheses.insert(hypotheses.end(), w.hypotheses.begin(), w.hypotheses.end());
    timing.votes += w.votes_cast;
  }
  std::stable_sort(hypotheses.begin(), hypotheses.end(),
                   [](const Hypothesis& a, const Hypothesis& b) { return a.reference < b.reference; });
  return hypotheses;
}

void PpfLocalizer::Impl::voteReferences(const Object& object, const std::vector<ScenePoint>& cloud,
                                        const ppf_detail::SlabRange& slabs, std::size_t first,
                                        std::size_t step, VoteWorkspace& w) const {
  const PpfModel& model = *object.model;
  const int alpha_bins = model.config().angle_bins;
  const float alpha_scale = float(alpha_bins) / (2 * kPi);
  w.votes.prepare(std::size_t(model.points().cols()), alpha_bins);
  const bool once = config.vote_once_per_bin && alpha_bins <= 64;
  // voted_bins is all zero but for the keys in voted_keys (cleared at each reference point, the
  // last call's first): it only grows, and is never refilled.
  if (once && w.voted_bins.size() < std::size_t(model.featureBinCount()))
    w.voted_bins.resize(std::size_t(model.featureBinCount()), 0);
  // Voting once per (key, scene bin), a table entry of model point i votes for bin b from at most
  // the two scene bins whose angles differ from its own by a b-th bin width; a point has at most
  // n - 1 entries. So no count exceeds 2 (n - 1), and below kMaxVotes it needs no saturation.
  const bool below_max = once && 2 * (model.points().cols() - 1) < ppf_detail::AlphaVotes::kMaxVotes;
  const float max_distance = float(model.diameter()),
              max_distance2 = float(model.diameter() * model.diameter());
  for (std::size_t r = first; r < cloud.size(); r += step) {
    const ScenePoint& ref = cloud[r];
    const Eigen::Matrix3f R_s = ppf_detail::alignToX(ref.n);
    w.votes.clear();
    for (const int key : w.voted_keys) w.voted_bins[std::size_t(key)] = 0;
    w.voted_keys.clear();
    // Only the slab of the cloud that can hold the reference's partners (the same pairs, in the same
    // order, as a scan of the whole cloud). First the partners' feature keys (arithmetic only), then
    // their table entries with the keys a few pairs ahead prefetched: the lookups are random reads
    // of megabytes that would otherwise stall one after another.
    const auto [begin, end] = slabs.range(ref.p.x(), max_distance);
    w.keyed.clear();
    for (std::size_t j = begin; j < end; ++j) {
      if (j == r || (cloud[j].p - ref.p).squaredNorm() > max_distance2) continue;
      const int key = model.featureKey(ref.p, ref.n, cloud[j].p, cloud[j].n);
      if (key >= 0) w.keyed.push_back({key, std::uint32_t(j)});
    }
    constexpr std::size_t kAhead = 8;  // pairs: the entries' distance; the offsets' is twice that
    for (std::size_t i = 0; i < w.keyed.size(); ++i) {
      if (i + 2 * kAhead < w.keyed.size()) model.prefetchOffset(w.keyed[i + 2 * kAhead].first);
      if (i + kAhead < w.keyed.size()) {
        const int ahead = w.keyed[i + kAhead].first;
        model.prefetchEntries(ahead);
        if (once) __builtin_prefetch(w.voted_bins.data() + ahead);
      }
      const int key = w.keyed[i].first;
      const auto *entry = model.entriesBegin(key), *entries_end = model.entriesEnd(key);
      if (entry == entries_end) continue;  // no model pair: nothing to vote or to remember
      const std::uint16_t alpha_s =
          ppf_detail::angleTurns(ppf_detail::pairAngle(ref.p, R_s, cloud[w.keyed[i].second].p));
      if (once) {
        std::uint64_t& voted = w.voted_bins[std::size_t(key)];
        const std::uint64_t bit = std::uint64_t(1) << ppf_detail::turnBin(alpha_s, alpha_bins);
        if (voted & bit) continue;
        if (!voted) w.voted_keys.push_back(key);
        voted |= bit;
      }
      w.votes_cast += entries_end - entry;
      if (below_max)
        w.votes.addEntriesBelowMax(entry, entries_end, alpha_s);
      else
        for (; entry != entries_end; ++entry)
          w.votes.add(entry->point, ppf_detail::turnBin(std::uint16_t(alpha_s - entry->alpha), alpha_bins));
    }
    w.votes.peaks(float(config.peak_fraction), w.peaks);
    for (std::size_t k = 0; k < w.peaks.size() && int(k) < config.peaks_per_reference; ++k) {
      const std::size_t m = w.peaks[k].second / std::size_t(alpha_bins);
      const int bin = int(w.peaks[k].second % std::uint32_t(alpha_bins));
      const float alpha = (float(bin) + 0.5f) / alpha_scale;
      w.hypotheses.push_back({ppf_detail::poseFromVote(model.points().col(Eigen::Index(m)),
                                                       object.model_frames[m], ref.p, R_s, alpha),
                              w.peaks[k].first, std::uint32_t(r)});
    }
  }
}

}  // namespace poseservo
