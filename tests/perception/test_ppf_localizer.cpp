// Mesh-only PPF localizer: the voting geometry by hand, the model table and its cache, shape
// symmetries, end-to-end detection on rendered frames (found, accurate, absent objects not
// found, two instances), and bad input.
#include "poseservo/perception/ppf_localizer.hpp"
#include "poseservo/perception/rgb_localizer.hpp"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <functional>
#include <random>

#include <gtest/gtest.h>

#include "poseservo/core/error.hpp"
#include "poseservo/geometry/primitives.hpp"
#include "support/box_scene.hpp"

namespace poseservo {
namespace {

using test::BoxScene;
using test::rotationErrorDeg;
using test::translationError;

Eigen::Vector3f randomUnit(std::mt19937& rng) {
  std::normal_distribution<float> g;
  return Eigen::Vector3f(g(rng), g(rng), g(rng)).normalized();
}

TEST(PpfGeometry, AlignToXTurnsEveryNormalOntoX) {
  std::mt19937 rng(3);
  std::vector<Eigen::Vector3f> normals{Eigen::Vector3f::UnitX(), -Eigen::Vector3f::UnitX(),
                                       Eigen::Vector3f::UnitY()};
  for (int i = 0; i < 50; ++i) normals.push_back(randomUnit(rng));
  for (const auto& n : normals) {
    const Eigen::Matrix3f R = ppf_detail::alignToX(n);
    EXPECT_LT((R * n - Eigen::Vector3f::UnitX()).norm(), 1e-5f) << n.transpose();
    EXPECT_LT((R.transpose() * R - Eigen::Matrix3f::Identity()).norm(), 1e-5f);
    EXPECT_NEAR(R.determinant(), 1.f, 1e-5f);
  }
}

TEST(PpfGeometry, AVoteOfTheTrueAngleGivesTheTruePose) {
  // A model pair moved by X_CO: the pose from the reference point and the angle difference is X_CO.
  std::mt19937 rng(5);
  for (int trial = 0; trial < 20; ++trial) {
    const SE3d X_CO = SE3d::exp(
        (Eigen::Matrix<double, 6, 1>() << 0.1, -0.2, 0.6, 2.0 * randomUnit(rng).cast<double>()).finished());
    const Eigen::Vector3f m1(0.01f, 0.02f, -0.03f), m2(-0.04f, 0.05f, 0.02f);
    const Eigen::Vector3f n1 = randomUnit(rng);
    const Eigen::Matrix3f R = X_CO.rotationMatrix().cast<float>();
    const Eigen::Vector3f t = X_CO.translation().cast<float>();
    const Eigen::Vector3f s1 = R * m1 + t, s2 = R * m2 + t, ns1 = R * n1;
    const Eigen::Matrix3f R_m = ppf_detail::alignToX(n1), R_s = ppf_detail::alignToX(ns1);
    const float alpha = ppf_detail::pairAngle(s1, R_s, s2) - ppf_detail::pairAngle(m1, R_m, m2);
    const SE3d found = ppf_detail::poseFromVote(m1, R_m, s1, R_s, alpha);
    EXPECT_LT(rotationErrorDeg(found, X_CO), 1e-3) << trial;
    EXPECT_LT(translationError(found, X_CO), 1e-5) << trial;
  }
}

// The polynomial arctangent against std::atan2 in every quadrant, on the axes, at the diagonals
// and at (0, 0).
TEST(PpfGeometry, TheFastArctangentAgreesWithAtan2) {
  std::mt19937 rng(12);
  std::uniform_real_distribution<float> coordinate(-1.f, 1.f);
  std::vector<std::pair<float, float>> points{{0.f, 1.f},   {1.f, 0.f},  {0.f, -1.f},
                                              {-1.f, 0.f},  {1.f, 1.f},  {-1.f, 1.f},
                                              {-1.f, -1.f}, {1.f, -1.f}, {1e-30f, 1.f}};
  for (int k = 0; k < 100000; ++k) points.emplace_back(coordinate(rng), coordinate(rng));
  float worst = 0;
  for (const auto& [y, x] : points)
    worst = std::max(worst, std::abs(ppf_detail::fastAtan2(y, x) - std::atan2(y, x)));
  EXPECT_LT(worst, 1e-6f);
  EXPECT_EQ(ppf_detail::fastAtan2(0.f, 0.f), 0.f);
  EXPECT_NEAR(ppf_detail::fastAtan2(0.f, -1.f), 3.14159265f, 1e-6f);
}

// Angles as 1/65536 turns by hand; the 16-bit difference of two, binned, is floor of their
// difference modulo 2 pi times bins / 2 pi (away from bin edges, which the rounding may move).
TEST(PpfGeometry, AngleTurnsAndTheirDifferenceBinLikeTheAngleDifference) {
  constexpr float kPi = 3.14159265f;
  EXPECT_EQ(ppf_detail::angleTurns(0.f), 0);
  EXPECT_EQ(ppf_detail::angleTurns(kPi / 2), 16384);
  EXPECT_EQ(ppf_detail::angleTurns(-kPi / 2), 49152);
  EXPECT_EQ(ppf_detail::angleTurns(kPi), 32768);
  EXPECT_EQ(ppf_detail::angleTurns(-kPi), 32768);
  EXPECT_EQ(ppf_detail::turnBin(0, 30), 0);
  EXPECT_EQ(ppf_detail::turnBin(65535, 30), 29);
  EXPECT_EQ(ppf_detail::turnBin(32768, 30), 15);
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> angle(-kPi, kPi);
  int checked = 0;
  for (int trial = 0; trial < 2000; ++trial) {
    const float a = angle(rng), b = angle(rng);
    float difference = a - b;
    if (difference < 0) difference += 2 * kPi;
    const float exact = difference * 30 / (2 * kPi);
    if (std::abs(exact - std::round(exact)) < 1e-3f) continue;  // at a bin edge
    const auto turns = std::uint16_t(ppf_detail::angleTurns(a) - ppf_detail::angleTurns(b));
    EXPECT_EQ(ppf_detail::turnBin(turns, 30), int(exact) % 30) << a << " " << b;
    ++checked;
  }
  EXPECT_GT(checked, 1900);
}

// Colour classes by hand: hue sectors of 22.5 degrees from red, three saturation bands, grey
// below 0.2 saturation, unknown below 0.1 value; shading (a gain) keeps the class.
TEST(PpfGeometry, ColourClassesByHandAndUnderShading) {
  using ppf_detail::colorClass;
  EXPECT_EQ(colorClass(1, 0, 0), 2 + 3 * 0 + 2);        // red, hue 0
  EXPECT_EQ(colorClass(0, 1, 0), 2 + 3 * 5 + 2);        // green, hue 120 deg: sector 5
  EXPECT_EQ(colorClass(0, 0, 1), 2 + 3 * 10 + 2);       // blue, hue 240 deg: sector 10
  EXPECT_EQ(colorClass(1, 0, 1), 2 + 3 * 13 + 2);       // magenta, hue 300 deg: sector 13
  EXPECT_EQ(colorClass(1, 0.7f, 0.7f), 2 + 3 * 0 + 0);  // pale red, saturation 0.3
  EXPECT_EQ(colorClass(1, 0.5f, 0), 2 + 3 * 1 + 2);     // orange, hue 30 deg: sector 1
  EXPECT_EQ(colorClass(0.5f, 0.5f, 0.5f), 1);
  EXPECT_EQ(colorClass(0.9f, 0.8f, 0.8f), 1);  // saturation 0.11
  EXPECT_EQ(colorClass(0.05f, 0, 0), 0);       // too dark for a hue
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(0.2f, 1.f);
  for (int i = 0; i < 200; ++i) {
    const float r = u(rng), g = u(rng), b = u(rng);
    EXPECT_EQ(colorClass(0.6f * r, 0.6f * g, 0.6f * b), colorClass(r, g, b)) << r << " " << g << " " << b;
  }
}

TEST(PpfGeometry, PlausibleColourClassesAreTheModelsAndTheirNeighbours) {
  using ppf_detail::colorClass;
  std::vector<PpfModel::ColorPoint> red(100, {Eigen::Vector3f::Zero(), Eigen::Vector3f::UnitZ(), {1, 0, 0}});
  const auto plausible = ppf_detail::plausibleColorClasses(red, 0.05);
  EXPECT_TRUE(plausible[0]);  // unknown: always
  EXPECT_TRUE(plausible[std::size_t(colorClass(1, 0, 0))]);
  EXPECT_TRUE(plausible[2 + 3 * 1 + 1]);   // next sector, next band
  EXPECT_TRUE(plausible[2 + 3 * 15 + 2]);  // the sector before red, round the circle
  EXPECT_FALSE(plausible[2 + 3 * 2 + 2]);  // two sectors away
  EXPECT_FALSE(plausible[2 + 3 * 0 + 0]);  // two bands paler
  EXPECT_FALSE(plausible[1]);              // grey
  EXPECT_FALSE(plausible[std::size_t(colorClass(0, 1, 0))]);
  // Half red, half green: both; at a fraction above a half, neither.
  std::vector<PpfModel::ColorPoint> two = red;
  for (int i = 0; i < 50; ++i) two[std::size_t(i)].rgb = {0, 1, 0};
  EXPECT_TRUE(ppf_detail::plausibleColorClasses(two, 0.4)[std::size_t(colorClass(0, 1, 0))]);
  EXPECT_TRUE(ppf_detail::plausibleColorClasses(two, 0.4)[std::size_t(colorClass(1, 0, 0))]);
  EXPECT_FALSE(ppf_detail::plausibleColorClasses(two, 0.6)[std::size_t(colorClass(1, 0, 0))]);
  // A pale model can look grey (specular light, a dull camera), a grey one does not look coloured.
  std::vector<PpfModel::ColorPoint> pale(
      10, {Eigen::Vector3f::Zero(), Eigen::Vector3f::UnitZ(), {1, 0.7f, 0.7f}});
  EXPECT_TRUE(ppf_detail::plausibleColorClasses(pale, 0.05)[1]);
  std::vector<PpfModel::ColorPoint> white(10, {Eigen::Vector3f::Zero(), Eigen::Vector3f::UnitZ(), {1, 1, 1}});
  const auto grey = ppf_detail::plausibleColorClasses(white, 0.05);
  EXPECT_TRUE(grey[1]);
  EXPECT_FALSE(grey[2 + 3 * 0 + 0]);
}

// The accumulator's read-out against the plain definition: every bin with votes whose count plus
// half of each neighbour's (wrapping round) is >= fraction x the best, best first, ties by index.
// The outline of a noisy sampling of a rectangle is its four corners (counter-clockwise, turns of
// 90 degrees); a disc's has no such corners; degenerate inputs come back as they are.
TEST(PpfGeometry, TheSimplifiedOutlineOfARectangleIsItsCornersAndADiscIsNotOne) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1, 1);
  std::vector<Eigen::Vector2d> rectangle, disc;
  // A model face's points lie on a voxel grid (5 mm here), jittered by a millimetre.
  for (double x = -0.08; x <= 0.08 + 1e-9; x += 0.005)
    for (double y = -0.03; y <= 0.03 + 1e-9; y += 0.005)
      rectangle.emplace_back(x + 0.001 * u(rng), y + 0.001 * u(rng));
  for (int i = 0; i < 2000; ++i) {
    const double angle = M_PI * u(rng), radius = 0.05 * std::sqrt(0.5 + 0.5 * u(rng));
    disc.emplace_back(radius * std::cos(angle), radius * std::sin(angle));
  }
  const auto outline = ppf_detail::simplifiedHull(rectangle, 0.35);
  ASSERT_EQ(outline.size(), 4u);
  for (std::size_t i = 0; i < 4; ++i) {
    EXPECT_NEAR(std::abs(outline[i].x()), 0.08, 0.004) << i;
    EXPECT_NEAR(std::abs(outline[i].y()), 0.03, 0.004) << i;
    EXPECT_NEAR(ppf_detail::outlineTurn(outline, i), M_PI / 2, 0.1) << i;  // counter-clockwise
  }
  EXPECT_TRUE(ppf_detail::rectangularOutline(outline));
  const auto round = ppf_detail::simplifiedHull(disc, 0.35);
  EXPECT_GT(round.size(), 8u);
  EXPECT_FALSE(ppf_detail::rectangularOutline(round));
  EXPECT_TRUE(ppf_detail::simplifiedHull({}, 0.35).empty());
  EXPECT_EQ(ppf_detail::simplifiedHull({{1, 2}, {3, 4}}, 0.35).size(), 2u);
}

// By hand: a 4 x 2 rectangle turned by 90 degrees (u = y) holds a 1.8 x 3.8 polygon about its
// centre, not once it is moved by 0.3 along x (0.9 + 0.3 > 1), unless the tolerance covers it.
TEST(PpfGeometry, ARectangleHoldsAPolygonWithinItsHalfLengths) {
  const std::vector<Eigen::Vector2d> polygon{{-0.9, -1.9}, {0.9, -1.9}, {0.9, 1.9}, {-0.9, 1.9}};
  const Eigen::Vector2d centre(0, 0), u(0, 1);
  EXPECT_TRUE(ppf_detail::rectangleHolds(centre, u, 2.0, 1.0, polygon, 0.0));
  EXPECT_FALSE(ppf_detail::rectangleHolds(centre, Eigen::Vector2d(1, 0), 2.0, 1.0, polygon, 0.0));
  EXPECT_FALSE(ppf_detail::rectangleHolds(Eigen::Vector2d(0.3, 0), u, 2.0, 1.0, polygon, 0.0));
  EXPECT_TRUE(ppf_detail::rectangleHolds(Eigen::Vector2d(0.3, 0), u, 2.0, 1.0, polygon, 0.25));
  EXPECT_TRUE(ppf_detail::rectangleHolds(centre, u, 2.0, 1.0, {}, 0.0));
}

TEST(PpfGeometry, AlphaVotesPeaksEqualThePlainDefinitionWithWrappingBins) {
  const int bins = 30;
  const std::size_t points = 37;  // rows that do not fill the last 64-slot block
  std::mt19937 rng(11);
  ppf_detail::AlphaVotes votes;
  std::vector<std::pair<float, std::uint32_t>> peaks;
  for (int trial = 0; trial < 20; ++trial) {
    votes.prepare(points, bins);
    std::vector<int> count(points * bins, 0);
    std::uniform_int_distribution<std::size_t> point(0, points - 1);
    std::uniform_int_distribution<int> bin(0, bins - 1), edge(0, 1);
    for (int k = 0; k < 3000; ++k) {
      const std::size_t m = point(rng);
      // A third of the votes on the first or last bin: the wrap-round neighbours matter.
      const int b = k % 3 == 0 ? (edge(rng) ? 0 : bins - 1) : bin(rng);
      votes.add(m, b), ++count[m * bins + std::size_t(b)];
    }
    for (int k = 0; k < 40 + trial; ++k) votes.add(5, 0), ++count[5 * bins];  // one clear peak, at a wrap
    float best = 0;
    const auto value = [&](std::size_t m, int b) {
      return float(count[m * bins + std::size_t(b)]) +
             0.5f * float(count[m * bins + std::size_t((b + 1) % bins)] +
                          count[m * bins + std::size_t((b + bins - 1) % bins)]);
    };
    for (std::size_t m = 0; m < points; ++m)
      for (int b = 0; b < bins; ++b)
        if (count[m * bins + std::size_t(b)]) best = std::max(best, value(m, b));
    std::vector<std::pair<float, std::uint32_t>> expected;
    for (std::size_t m = 0; m < points; ++m)
      for (int b = 0; b < bins; ++b)
        if (count[m * bins + std::size_t(b)] && value(m, b) >= 0.75f * best)
          expected.push_back({value(m, b), std::uint32_t(m * bins + std::size_t(b))});
    std::sort(expected.begin(), expected.end(), [](const auto& x, const auto& y) {
      return x.first > y.first || (x.first == y.first && x.second < y.second);
    });
    votes.peaks(0.75f, peaks);
    ASSERT_EQ(peaks, expected) << trial;
    EXPECT_EQ(peaks.front().second, 5u * bins);
    EXPECT_EQ(votes.count(5, 0), count[5 * bins]);
  }
  // Counts saturate, so twice a count plus its neighbours stays within 16 bits.
  votes.prepare(points, bins);
  for (int k = 0; k < 9000; ++k) votes.add(3, 7);
  EXPECT_EQ(votes.count(3, 7), ppf_detail::AlphaVotes::kMaxVotes);
  votes.peaks(0.75f, peaks);
  ASSERT_EQ(peaks.size(), 1u);
  EXPECT_EQ(peaks[0].first, float(ppf_detail::AlphaVotes::kMaxVotes));
}

// The vote's batched loop casts the same votes as addBelowMax one entry at a time, with the default
// 30 bins (its compile-time path) and with another count (the general one).
TEST(PpfGeometry, EntryVotesCastTheSameCountsAsOneByOne) {
  std::mt19937 rng(5);
  for (const int bins : {30, 24}) {
    const std::size_t points = 53;
    std::uniform_int_distribution<int> point(0, int(points) - 1), turn(0, 65535);
    std::vector<PpfModel::Entry> entries(400);
    for (auto& e : entries) e = {std::uint16_t(point(rng)), std::uint16_t(turn(rng))};
    ppf_detail::AlphaVotes batched, single;
    batched.prepare(points, bins), single.prepare(points, bins);
    for (int pass = 0; pass < 3; ++pass) {
      const auto alpha_s = std::uint16_t(turn(rng));
      batched.addEntriesBelowMax(entries.data(), entries.data() + entries.size(), alpha_s);
      for (const auto& e : entries)
        single.addBelowMax(e.point, ppf_detail::turnBin(std::uint16_t(alpha_s - e.alpha), bins));
    }
    int total = 0;
    for (std::size_t m = 0; m < points; ++m)
      for (int b = 0; b < bins; ++b) {
        ASSERT_EQ(batched.count(m, b), single.count(m, b)) << bins << " " << m << " " << b;
        total += batched.count(m, b);
      }
    EXPECT_EQ(total, 3 * 400) << bins;
  }
}

// The radix sort orders (key << 32 | index) values as std::sort does, for any key width up to 32
// bits, with many equal keys; and it refuses wider keys.
TEST(PpfGeometry, TheRadixSortOrdersKeysThenIndicesLikeStdSort) {
  std::mt19937 rng(3);
  std::vector<std::uint64_t> scratch;
  for (const int bits : {0, 1, 7, 11, 12, 22, 25, 32}) {
    const std::uint64_t keys = bits == 32 ? 0x100000000ull : (std::uint64_t(1) << bits);
    std::uniform_int_distribution<std::uint64_t> key(0, std::min<std::uint64_t>(keys - 1, 40 + bits));
    std::uniform_int_distribution<std::uint64_t> wide(0, keys - 1);
    std::vector<std::uint64_t> keyed(5000);
    for (std::size_t i = 0; i < keyed.size(); ++i) keyed[i] = ((i % 2 ? key(rng) : wide(rng)) << 32) | i;
    std::vector<std::uint64_t> expected = keyed;
    std::sort(expected.begin(), expected.end());
    ppf_detail::radixSortByKey(keyed, bits, scratch);
    EXPECT_EQ(keyed, expected) << bits << " key bits";
  }
  std::vector<std::uint64_t> keyed{1, 2};
  EXPECT_THROW(ppf_detail::radixSortByKey(keyed, 33, scratch), InvalidArgument);
}

// The slab holds every partner within d of the reference in any order of the points; in voxel
// order (x first, as the localizer's clouds) it is only the points within about d in x.
TEST(PpfGeometry, TheSlabRangeHoldsEveryPartnerAndInVoxelOrderLittleMore) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> coordinate(-0.4f, 0.4f);
  std::vector<Eigen::Vector3f> points(3000);
  for (auto& p : points) p = {coordinate(rng), coordinate(rng), 0.5f + coordinate(rng)};
  const float step = 0.01f, d = 0.12f;
  std::vector<Eigen::Vector3f> voxel_order = points;
  std::sort(voxel_order.begin(), voxel_order.end(), [&](const auto& a, const auto& b) {
    const auto cell = [&](const Eigen::Vector3f& p) { return (p / step).array().floor().cast<int>().eval(); };
    const auto ca = cell(a), cb = cell(b);
    return std::lexicographical_compare(ca.data(), ca.data() + 3, cb.data(), cb.data() + 3);
  });
  for (const auto* list : {&points, &voxel_order}) {
    ppf_detail::SlabRange slabs;
    slabs.build(*list, [](const Eigen::Vector3f& p) -> const Eigen::Vector3f& { return p; });
    std::size_t inside = 0;
    for (std::size_t r = 0; r < list->size(); r += 37) {
      const Eigen::Vector3f& ref = (*list)[r];
      const auto [first, last] = slabs.range(ref.x(), d);
      ASSERT_LE(first, last);
      for (std::size_t j = 0; j < list->size(); ++j)
        if (j < first || j >= last) {
          ASSERT_GT(std::abs((*list)[j].x() - ref.x()), d) << r << " " << j;
        }
      inside += last - first;
      // A partner exactly at distance d, at the slab's edge, is kept.
      std::vector<Eigen::Vector3f> with_edge = *list;
      with_edge.push_back(ref + Eigen::Vector3f(d, 0, 0));
      ppf_detail::SlabRange edge;
      edge.build(with_edge, [](const Eigen::Vector3f& p) -> const Eigen::Vector3f& { return p; });
      if (list == &voxel_order) {
        EXPECT_EQ(edge.range(ref.x(), d).second, with_edge.size());
      }
    }
    const double fraction = double(inside) / (double(list->size()) * double((list->size() + 36) / 37));
    if (list == &points)
      EXPECT_GT(fraction, 0.9);  // unsorted: nearly everything
    else
      EXPECT_LT(fraction, 2 * double(d) / 0.8 + 2 * double(step) / 0.8 +
                              0.01);  // a slab of width 2 d of the 0.8 m cube
  }
}

TEST(PpfModel, FeatureKeysAreRigidInvariantAndTheTableHoldsCappedPairs) {
  const TriangleMesh mesh = loadObject("textured_box");
  PpfModelConfig config;
  config.max_bucket = 0;  // no cap: every ordered pair is in the table
  const PpfModel model = PpfModel::build(mesh, config);
  const auto n = std::size_t(model.points().cols());
  ASSERT_GT(n, 100u);
  EXPECT_EQ(model.pairCount(), n * (n - 1));  // the diameter bounds every pair
  EXPECT_NEAR(model.diameter(), meshDiameter(mesh), 1e-9);
  const SE3d X = SE3d::exp((Eigen::Matrix<double, 6, 1>() << 0.3, 0.1, 0.5, 0.4, -1.1, 0.7).finished());
  const Eigen::Matrix3f R = X.rotationMatrix().cast<float>();
  const Eigen::Vector3f t = X.translation().cast<float>();
  int same = 0, pairs = 0;
  for (std::size_t i = 0; i < n; i += 7)
    for (std::size_t j = 0; j < n; j += 11) {
      if (i == j) continue;
      const auto p1 = model.points().col(Eigen::Index(i)), p2 = model.points().col(Eigen::Index(j));
      const auto n1 = model.normals().col(Eigen::Index(i)), n2 = model.normals().col(Eigen::Index(j));
      const int key = model.featureKey(p1, n1, p2, n2);
      same += key == model.featureKey(R * p1 + t, R * n1, R * p2 + t, R * n2);
      ++pairs;
    }
  EXPECT_GT(double(same) / pairs, 0.99);  // only pairs on a bin boundary may move (float rounding)

  config.max_bucket = 16;
  const PpfModel capped = PpfModel::build(mesh, config);
  EXPECT_LT(capped.pairCount(), model.pairCount());
  for (int key = 0; key < capped.featureBinCount(); ++key)
    ASSERT_LE(capped.entriesEnd(key) - capped.entriesBegin(key), 16);
}

TEST(PpfModel, ShapeSymmetriesOfABoxACanAndAnAsymmetricShape) {
  const PpfModel box = PpfModel::build(loadObject("textured_box"));  // 16 x 6 x 22 cm: 180 deg turns
  EXPECT_EQ(box.shapeSymmetries().size(), 4u);
  EXPECT_TRUE(box.textured());
  const PpfModel can = PpfModel::build(loadObject("labelled_can"));  // 36 turns x upside down
  EXPECT_EQ(can.shapeSymmetries().size(), 72u);
  const PpfModel bottle = PpfModel::build(loadObject("bottle"));  // turns only: its neck is on top
  EXPECT_EQ(bottle.shapeSymmetries().size(), 36u);
  // Each reported symmetry maps the box's points onto its surface (within the tolerance).
  for (const auto& S : box.shapeSymmetries())
    for (Eigen::Index i = 0; i < box.points().cols(); i += 25) {
      const Eigen::Vector3d q = S * box.points().col(i).cast<double>();
      EXPECT_LT(((box.points().cast<double>().colwise() - q).colwise().norm()).minCoeff(), 0.03);
    }
  TriangleMesh flat = loadObject("textured_box");
  flat.material.texture = cv::Mat();
  EXPECT_FALSE(PpfModel::build(flat).textured());
}

// The textured box with a slab on its top face: the slab keeps the half-turn about the vertical
// axis a symmetry, and turns the two about the horizontal axes into near flips.
TriangleMesh boxWithSlab() {
  TriangleMesh mesh = loadObject("textured_box");  // 16 x 6 x 22 cm, z up
  const TriangleMesh slab = makeBox({0.08f, 0.04f, 0.015f});
  const Eigen::Index n = mesh.vertexCount(), m = slab.vertexCount();
  mesh.vertices.conservativeResize(3, n + m);
  mesh.vertices.rightCols(m) = slab.vertices.colwise() + Eigen::Vector3f(0, 0, 0.11f + 0.0075f);
  mesh.normals.conservativeResize(3, n + m);
  mesh.normals.rightCols(m) = slab.normals;
  mesh.uvs.conservativeResize(2, n + m);
  mesh.uvs.rightCols(m) = slab.uvs;
  const Eigen::Index f = mesh.triangleCount();
  mesh.faces.conservativeResize(3, f + slab.triangleCount());
  mesh.faces.rightCols(slab.triangleCount()) = slab.faces.array() + std::uint32_t(n);
  mesh.name = "box_with_slab";
  return mesh;
}

TEST(PpfModel, NearFlipsAreTheHalfTurnsTheShapeBarelyTellsApart) {
  const TriangleMesh mesh = boxWithSlab();
  const PpfModel model = PpfModel::build(mesh);
  ASSERT_EQ(model.shapeSymmetries().size(), 2u);  // the identity and the half-turn about z
  ASSERT_EQ(model.nearFlips().size(), 2u);
  const double tolerance = model.config().flip_tolerance * model.diameter();
  for (const SE3d& F : model.nearFlips()) {
    EXPECT_NEAR(F.rotationMatrix().trace(), -1.0, 1e-6);  // a half-turn ...
    EXPECT_NEAR(F.rotationMatrix()(2, 2), -1.0, 0.02);    // ... about a horizontal axis
    int matched = 0;
    for (Eigen::Index i = 0; i < model.points().cols(); ++i) {
      const Eigen::Vector3d q = F * model.points().col(i).cast<double>();
      matched +=
          ((model.points().cast<double>().colwise() - q).colwise().norm()).minCoeff() < 1.5 * tolerance;
    }
    EXPECT_GT(matched, 0.8 * double(model.points().cols()));
  }
  // The cache keeps them.
  const std::string path =
      (std::filesystem::temp_directory_path() / ("ppf_flips_" + std::to_string(::getpid()) + ".psppf"))
          .string();
  model.write(path);
  std::string why;
  const auto loaded = PpfModel::read(path, model.key(), &why);
  std::filesystem::remove(path);
  ASSERT_TRUE(loaded) << why;
  ASSERT_EQ(loaded->nearFlips().size(), 2u);
  for (std::size_t k = 0; k < 2; ++k)
    EXPECT_TRUE(loaded->nearFlips()[k].matrix().isApprox(model.nearFlips()[k].matrix(), 1e-12));
  // Without the slab the flips are symmetries; a bottle turned upside down is not near itself.
  EXPECT_TRUE(PpfModel::build(loadObject("textured_box")).nearFlips().empty());
  EXPECT_TRUE(PpfModel::build(loadObject("bottle")).nearFlips().empty());
  PpfModelConfig none;
  none.flip_tolerance = 0;
  EXPECT_TRUE(PpfModel::build(mesh, none).nearFlips().empty());
  none.flip_misses = 0.6;
  EXPECT_THROW(PpfModel::build(mesh, none), InvalidArgument);
}

TEST(PpfModel, ACancelledBuildStopsWithinItsPairTableAndWritesNoCache) {
  const TriangleMesh mesh = loadObject("labelled_can");
  const std::string path =
      (std::filesystem::temp_directory_path() / ("ppf_cancel_" + std::to_string(::getpid()) + ".psppf"))
          .string();
  std::filesystem::remove(path);
  int polls = 0;
  try {
    (void)PpfModel::loadOrBuild(mesh, {}, path, nullptr, [&] { return ++polls > 2; });
    ADD_FAILURE() << "expected Cancelled";
  } catch (const Cancelled& e) {
    EXPECT_NE(std::string(e.what()).find("cancelled at model point 128 of"), std::string::npos) << e.what();
  }
  EXPECT_EQ(polls, 3);
  EXPECT_FALSE(std::filesystem::exists(path));
}

TEST(PpfModel, CacheRoundTripAndRebuildsWhenStaleOrCorrupt) {
  const TriangleMesh mesh = loadObject("labelled_can");
  const std::string path =
      (std::filesystem::temp_directory_path() / ("ppf_cache_" + std::to_string(::getpid()) + ".psppf"))
          .string();
  std::filesystem::remove(path);
  std::string why;
  const PpfModel built = PpfModel::loadOrBuild(mesh, {}, path, &why);
  EXPECT_EQ(why, "no cache file");
  const PpfModel loaded = PpfModel::loadOrBuild(mesh, {}, path, &why);
  EXPECT_TRUE(why.empty()) << why;
  EXPECT_EQ(loaded.key(), built.key());
  EXPECT_EQ(loaded.pairCount(), built.pairCount());
  EXPECT_TRUE(loaded.points().isApprox(built.points()));
  EXPECT_EQ(loaded.shapeSymmetries().size(), built.shapeSymmetries().size());
  EXPECT_EQ(loaded.colorPoints().size(), built.colorPoints().size());
  EXPECT_EQ(loaded.textured(), built.textured());
  const Eigen::Vector3f p = built.points().col(3), q = built.points().col(40);
  EXPECT_EQ(loaded.featureKey(p, built.normals().col(3), q, built.normals().col(40)),
            built.featureKey(p, built.normals().col(3), q, built.normals().col(40)));

  PpfModelConfig other;
  other.angle_bins = 24;
  PpfModel::loadOrBuild(mesh, other, path, &why);
  EXPECT_NE(why.find("another mesh or configuration"), std::string::npos) << why;
  {  // flip a byte in the middle
    std::fstream f(path, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(200);
    f.put('\x5a');
  }
  PpfModel::loadOrBuild(mesh, other, path, &why);
  EXPECT_NE(why.find("checksum"), std::string::npos) << why;
  std::filesystem::resize_file(path, 100);
  PpfModel::loadOrBuild(mesh, other, path, &why);
  EXPECT_FALSE(why.empty());
  std::filesystem::remove(path);
}

// A colour point's colour is the texture averaged over color_footprint (the pyramid level whose
// texels match it): print finer than a pixel is grey to a camera, and to the model.
TEST(PpfModel, ColourPointsAverageTheTextureOverTheirFootprint) {
  TriangleMesh box = makeBox(Eigen::Vector3f(0.1f, 0.08f, 0.06f));
  box.material.texture = cv::Mat(256, 256, CV_8UC3);  // 3 x 2 atlas: a texel is 0.6-0.9 mm here
  for (int y = 0; y < 256; ++y)
    for (int x = 0; x < 256; ++x)
      box.material.texture.at<cv::Vec3b>(y, x) = cv::Vec3b::all((x + y) % 2 ? 255 : 0);
  const auto spread = [&](double footprint) {
    PpfModelConfig config;
    config.color_footprint = footprint;
    config.surface_samples = 4000;
    const PpfModel model = PpfModel::build(box, config);
    double sum = 0, sum2 = 0;
    for (const auto& cp : model.colorPoints()) {
      const double grey = double(cp.rgb.x());
      sum += grey, sum2 += grey * grey;
    }
    const double n = double(model.colorPoints().size()), mean = sum / n;
    return std::pair{std::sqrt(std::max(0.0, sum2 / n - mean * mean)), model.textured()};
  };
  const auto [sharp, sharp_textured] = spread(0.0);        // texel by texel (bilinear)
  const auto [blurred, blurred_textured] = spread(0.004);  // 4-6 texels: level 2
  EXPECT_GT(sharp, 0.1);                                   // bilinear lookups of a one-texel checker: sd 1/6
  EXPECT_TRUE(sharp_textured);
  EXPECT_LT(blurred, 0.01);
  EXPECT_FALSE(blurred_textured);  // too uniform for colour to tell poses apart
  PpfModelConfig bad;
  bad.color_footprint = -0.001;
  EXPECT_THROW(PpfModel::build(box, bad), InvalidArgument);
}

TEST(PpfModel, DegenerateMeshesAreRejectedWithTheirName) {
  TriangleMesh mesh = loadObject("textured_box");
  mesh.name = "flat_thing";
  mesh.vertices.row(2).setZero();  // every triangle in one plane: there is area, but ...
  mesh.faces.setZero();            // ... now no triangle has area at all
  try {
    PpfModel::build(mesh);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("flat_thing"), std::string::npos) << e.what();
  }
  PpfModelConfig bad;
  bad.sampling_step = 0;
  EXPECT_THROW(PpfModel::build(loadObject("textured_box"), bad), InvalidArgument);
}

// A table scene with the box, a can and a ball; the box is the object looked for.
struct TableScene : BoxScene {
  std::shared_ptr<const PpfModel> box_ppf = std::make_shared<const PpfModel>(PpfModel::build(*mesh));
  std::shared_ptr<const ViewModel> box_views = test::boxModel(*mesh);
  int can = -1;
  TableScene() {
    can = scene.addInstance(scene.addMesh(std::make_shared<const TriangleMesh>(loadObject("labelled_can"))),
                            SE3d::fromTranslation({0.14, 0.1, 0.051}));
    scene.addSphere(0.04, SE3d::fromTranslation({-0.12, -0.12, 0.04}));
    scene.commit();
  }
};

// The table scene with the can's models too: two objects to look for.
struct TableSceneWithCanModel : TableScene {
  std::shared_ptr<const TriangleMesh> can_mesh =
      std::make_shared<const TriangleMesh>(loadObject("labelled_can"));
  std::shared_ptr<const PpfModel> can_ppf = std::make_shared<const PpfModel>(PpfModel::build(*can_mesh));
  std::shared_ptr<const ViewModel> can_views = test::boxModel(*can_mesh);
};

TEST(PpfLocalizer, FindsTheBoxOnAClutteredTableFromSeveralViews) {
  TableScene s;
  PpfLocalizer localizer(s.camera);
  localizer.addObject(7, s.box_ppf, s.box_views);
  int found = 0;
  const double azimuths[] = {0.3, 1.4, 2.6, 4.0, 5.3};
  for (double azimuth : azimuths) {
    SE3d X_CO;
    const RgbdFrame frame = s.render(BoxScene::cameraPose(azimuth, 0.7), &X_CO);
    const auto detections = localizer.detect(frame);
    ASSERT_LE(detections.size(), 1u);
    if (detections.empty()) continue;
    EXPECT_EQ(detections[0].obj_id, 7);
    EXPECT_LT(translationError(detections[0].X_CO, X_CO), 0.01) << azimuth;
    EXPECT_LT(rotationErrorDeg(detections[0].X_CO, X_CO), 3.0) << azimuth;
    EXPECT_GT(detections[0].score, localizer.config().min_score);
    const PoseVerification truth = localizer.verify(7, X_CO, frame);
    EXPECT_GT(truth.depth_agreement, 0.9);
    // The pose turned by half a turn about the camera axis fits the depth but not the colours.
    const SE3d flipped = X_CO * s.box_ppf->shapeSymmetries()[1];
    EXPECT_LT(localizer.verify(7, flipped, frame).color_agreement, truth.color_agreement);
    // Shifted by 5 cm it fits nothing.
    EXPECT_LT(localizer.verify(7, SE3d::fromTranslation({0.05, 0, 0}) * X_CO, frame).score, 0.3);
    ++found;
  }
  EXPECT_GE(found, 4);
  EXPECT_GT(localizer.timing().scene_points, 100);
}

// Two threads (the scene's pixels and normals split in order, the reference points dealt out in
// turn, the objects clustered side by side, candidates verified and detections refined in
// parallel) find exactly what one thread finds: the box and the can looked for on three views; so
// do the objects one by one (under a time budget) rather than all voted first. And detectOnly
// looks for the objects asked for only.
TEST(PpfLocalizer, TwoVotingThreadsFindExactlyWhatOneFinds) {
  TableSceneWithCanModel s;
  PpfLocalizerConfig config;
  PpfLocalizer one(s.camera, config);
  config.threads = 2;
  PpfLocalizer two(s.camera, config);
  config.time_budget_ms = 1e6;  // never reached
  PpfLocalizer one_by_one(s.camera, config);
  for (PpfLocalizer* localizer : {&one, &two, &one_by_one}) {
    localizer->addObject(7, s.box_ppf, s.box_views);
    localizer->addObject(8, s.can_ppf, s.can_views);
  }
  int detections = 0;
  for (double azimuth : {0.3, 2.6, 4.0}) {
    const RgbdFrame frame = s.render(BoxScene::cameraPose(azimuth, 0.7), nullptr);
    const auto a = one.detect(frame);
    for (PpfLocalizer* other : {&two, &one_by_one}) {
      const auto b = other->detect(frame);
      ASSERT_EQ(a.size(), b.size()) << azimuth;
      for (std::size_t i = 0; i < a.size(); ++i) {
        EXPECT_EQ(a[i].obj_id, b[i].obj_id);
        EXPECT_EQ(a[i].X_CO.matrix(), b[i].X_CO.matrix()) << azimuth;
        EXPECT_EQ(a[i].score, b[i].score);
      }
      EXPECT_EQ(one.timing().scene_points, other->timing().scene_points);
      EXPECT_EQ(one.timing().votes, other->timing().votes);
    }
    detections += int(a.size());
  }
  EXPECT_GE(detections, 4);  // most of the six (object, view) pairs found
  // Only the objects asked for (the BOP-19 protocol gives each image's targets).
  const RgbdFrame frame = s.render(BoxScene::cameraPose(0.3, 0.7), nullptr);
  const auto all = two.detect(frame), only_can = two.detectOnly(frame, {8});
  ASSERT_EQ(std::count_if(all.begin(), all.end(), [](const Detection& d) { return d.obj_id == 8; }), 1);
  ASSERT_EQ(only_can.size(), 1u);
  EXPECT_EQ(only_can[0].obj_id, 8);
  EXPECT_THROW(two.detectOnly(frame, {99}), InvalidArgument);
  EXPECT_TRUE(two.detectOnly(frame, {}).empty());  // an image without targets: nothing looked for
}

// One surface, one object: the box known twice (ids 7 and 8, the same model) is one detection, the
// first id's (equal scores keep the objects' order); judged alone, each id detects it. The can, on
// a surface of its own, is found either way.
TEST(PpfLocalizer, ASurfaceExplainedByOneDetectionIsNotGivenToAnotherObject) {
  TableSceneWithCanModel s;
  PpfLocalizerConfig config;
  config.threads = 2;
  PpfLocalizer exclusive(s.camera, config);
  config.max_shared_support = 1;
  PpfLocalizer alone(s.camera, config);
  for (PpfLocalizer* localizer : {&exclusive, &alone}) {
    localizer->addObject(7, s.box_ppf, s.box_views);
    localizer->addObject(8, s.box_ppf, s.box_views);
    localizer->addObject(9, s.can_ppf, s.can_views);
  }
  const auto ids = [](const std::vector<Detection>& d) {
    std::vector<int> out;
    for (const Detection& x : d) out.push_back(x.obj_id);
    return out;
  };
  int views = 0;
  for (double azimuth : {0.3, 2.6}) {
    SE3d X_CO;
    const RgbdFrame frame = s.render(BoxScene::cameraPose(azimuth, 0.7), &X_CO);
    const auto one = exclusive.detect(frame), both = alone.detect(frame);
    const std::vector<int> both_ids = ids(both);
    if (std::count(both_ids.begin(), both_ids.end(), 7) == 0) continue;  // the box not found here
    ++views;
    EXPECT_EQ(both_ids, (std::vector<int>{7, 8, 9})) << azimuth;
    EXPECT_EQ(ids(one), (std::vector<int>{7, 9})) << azimuth;
    EXPECT_LT(translationError(one[0].X_CO, X_CO), 0.01) << azimuth;
    EXPECT_EQ(one[0].X_CO.matrix(), both[0].X_CO.matrix()) << azimuth;
  }
  EXPECT_GE(views, 1);
}

// Scene pairs of one reference point that share a feature key and a scene angle bin vote once
// (Hinterstoisser et al. 2016): fewer votes, the same box found. The support plane goes before
// the normals are estimated: the table is most of the points without its removal.
TEST(PpfLocalizer, VotingOncePerBinCastsFewerVotesAndFindsTheSameBox) {
  TableScene s;
  PpfLocalizerConfig once, every, with_table;
  every.vote_once_per_bin = false;
  with_table.remove_support_plane = false;
  PpfLocalizer a(s.camera, once), b(s.camera, every), c(s.camera, with_table);
  for (PpfLocalizer* localizer : {&a, &b, &c}) localizer->addObject(7, s.box_ppf, s.box_views);
  int found = 0;
  for (double azimuth : {0.3, 2.6, 4.0}) {
    SE3d X_CO;
    const RgbdFrame frame = s.render(BoxScene::cameraPose(azimuth, 0.7), &X_CO);
    const auto with_once = a.detect(frame), without = b.detect(frame);
    EXPECT_LT(a.timing().votes, b.timing().votes) << azimuth;
    EXPECT_GT(a.timing().votes, b.timing().votes / 10) << azimuth;
    EXPECT_EQ(a.timing().scene_points, b.timing().scene_points);
    c.detect(frame);
    EXPECT_LT(2 * a.timing().scene_points, c.timing().scene_points) << azimuth;
    if (with_once.empty() || without.empty()) continue;
    EXPECT_LT(translationError(with_once[0].X_CO, X_CO), 0.01) << azimuth;
    EXPECT_LT(rotationErrorDeg(with_once[0].X_CO, X_CO), 3.0) << azimuth;
    EXPECT_LT(translationError(with_once[0].X_CO, without[0].X_CO), 0.01) << azimuth;
    ++found;
  }
  EXPECT_GE(found, 2);
}

// The detection score is the logistic of the verification's terms (by hand), near 1 for the true
// The can seen from around the box, partly or wholly behind it. With the clusters screened (the
// 24 heaviest refined, and the 12 best fitting of the next 136 as they are) it is found where at
// least 30 % of it is in view, as with the heaviest clusters alone. Screening that keeps none of
// the screened clusters changes nothing.
TEST(PpfLocalizer, ScreenedClustersFindThePartlyHiddenCanAsTheHeaviestDo) {
  TableSceneWithCanModel s;
  PpfLocalizerConfig config;
  config.min_score = 0;
  PpfLocalizer screened(s.camera, config);
  ASSERT_GT(config.screened_clusters, config.verified_clusters);
  config.screened_verified = 0;
  PpfLocalizer keeping_none(s.camera, config);
  config.screened_clusters = 0;
  PpfLocalizer heaviest(s.camera, config);
  for (PpfLocalizer* localizer : {&screened, &keeping_none, &heaviest})
    localizer->addObject(8, s.can_ppf, s.can_views);
  int views = 0, found_screened = 0, found_heaviest = 0;
  for (double azimuth = 3.0; azimuth < 5.0; azimuth += 0.1) {
    const SE3d X_WC = BoxScene::cameraPose(azimuth, 0.35);
    const RgbdFrame frame = s.render(X_WC, nullptr);
    const SE3d X_CO = X_WC.inverse() * s.scene.pose(s.can);
    const auto near = [&](const std::vector<Detection>& d) {
      return !d.empty() && translationError(d[0].X_CO, X_CO) < 0.01;
    };
    const auto a = screened.detect(frame), b = keeping_none.detect(frame), c = heaviest.detect(frame);
    ASSERT_EQ(b.size(), c.size()) << azimuth;
    for (std::size_t i = 0; i < b.size(); ++i) EXPECT_EQ(b[i].X_CO.matrix(), c[i].X_CO.matrix()) << azimuth;
    if (screened.verify(8, X_CO, frame).visible_fraction < 0.3) continue;
    ++views, found_screened += near(a), found_heaviest += near(c);
  }
  EXPECT_GE(views, 10);
  EXPECT_GE(found_screened, views - 1);
  EXPECT_GE(found_screened, found_heaviest - 1);
}

// pose and near 0 a few centimetres off; zero weights give exactly one half.
TEST(PpfLocalizer, TheScoreIsTheProbabilityFromTheVerificationTerms) {
  TableScene s;
  PpfLocalizer localizer(s.camera);
  localizer.addObject(7, s.box_ppf, s.box_views);
  SE3d X_CO;
  const RgbdFrame frame = s.render(BoxScene::cameraPose(0.3, 0.7), &X_CO);
  const auto& w = localizer.config().score_weights;
  const PoseVerification v = localizer.verify(7, X_CO, frame);
  const double z = w[0] + w[1] * v.depth_agreement + w[2] * v.edge_agreement + w[3] * v.visible_fraction +
                   w[4] * v.color_agreement + w[5] * v.visible_fraction * v.color_agreement;
  EXPECT_NEAR(v.confidence, 1 / (1 + std::exp(-z)), 1e-12);
  EXPECT_GT(v.confidence, 0.9);
  EXPECT_LT(localizer.verify(7, SE3d::fromTranslation({0.04, 0, 0}) * X_CO, frame).confidence, 0.1);
  const auto detections = localizer.detect(frame);
  ASSERT_EQ(detections.size(), 1u);
  EXPECT_NEAR(detections[0].score, localizer.verify(7, detections[0].X_CO, frame).confidence, 1e-12);
  PpfLocalizerConfig flat;
  flat.score_weights = {0, 0, 0, 0, 0, 0};
  PpfLocalizer indifferent(s.camera, flat);
  indifferent.addObject(7, s.box_ppf, s.box_views);
  EXPECT_EQ(indifferent.verify(7, X_CO, frame).confidence, 0.5);
}

// lastCandidates: every colour-checked pose of the last call, best first by the score the
// detection carries; without the tracker refinement the detection is the first of them. A call
// that looks for nothing leaves none.
TEST(PpfLocalizer, TheLastCandidatesAreTheScoredPosesWithTheDetectionFirst) {
  TableScene s;
  PpfLocalizerConfig config;
  config.tracker_refinement = false;
  PpfLocalizer localizer(s.camera, config);
  localizer.addObject(7, s.box_ppf, s.box_views);
  SE3d X_CO;
  const RgbdFrame frame = s.render(BoxScene::cameraPose(1.4, 0.7), &X_CO);
  const auto detections = localizer.detect(frame);
  ASSERT_EQ(detections.size(), 1u);
  const auto& candidates = localizer.lastCandidates();
  ASSERT_GE(candidates.size(), 2u);
  EXPECT_LE(candidates.size(), std::size_t(config.color_candidates + 4));  // clusters, partial faces
  EXPECT_TRUE(candidates[0].X_CO.matrix() == detections[0].X_CO.matrix());
  EXPECT_EQ(candidates[0].check.confidence, detections[0].score);
  EXPECT_FALSE(candidates[0].partial_face);  // a confident cluster comes first
  for (std::size_t i = 0; i < candidates.size(); ++i) {
    EXPECT_EQ(candidates[i].obj_id, 7);
    if (i > 0) {
      if (candidates[i].partial_face == candidates[i - 1].partial_face) {
        EXPECT_LE(candidates[i].check.confidence, candidates[i - 1].check.confidence) << i;
      }
      EXPECT_GE(candidates[i].partial_face, candidates[i - 1].partial_face) << i;
    }
    EXPECT_NEAR(candidates[i].check.confidence, localizer.verify(7, candidates[i].X_CO, frame).confidence,
                1e-12)
        << i;
  }
  EXPECT_LT(translationError(candidates[0].X_CO, X_CO), 0.01);
  localizer.detectOnly(frame, {});
  EXPECT_TRUE(localizer.lastCandidates().empty());
}

// The box's localizer with the default config, and one with `change` applied to it.
std::pair<PpfLocalizer, PpfLocalizer> boxLocalizers(const TableScene& s,
                                                    const std::function<void(PpfLocalizerConfig&)>& change) {
  PpfLocalizerConfig config;
  PpfLocalizer plain(s.camera, config);
  change(config);
  PpfLocalizer changed(s.camera, config);
  for (PpfLocalizer* localizer : {&plain, &changed}) localizer->addObject(7, s.box_ppf, s.box_views);
  return {std::move(plain), std::move(changed)};
}

// The colour gate: the box votes only with points its texture can show, so the can and the ball
// beside it mostly drop out of its vote, and it is found as without the gate; without a colour
// image the gate does not apply.
TEST(PpfLocalizer, TheColourGateVotesWithTheObjectsColoursOnlyAndFindsTheSame) {
  TableScene s;
  auto [gated, open] = boxLocalizers(s, [](PpfLocalizerConfig& c) { c.color_gate = false; });
  for (double azimuth : {0.3, 2.6}) {
    SE3d X_CO;
    RgbdFrame frame = s.render(BoxScene::cameraPose(azimuth, 0.7), &X_CO);
    const auto a = gated.detect(frame), b = open.detect(frame);
    ASSERT_EQ(a.size(), 1u) << azimuth;
    ASSERT_EQ(b.size(), 1u) << azimuth;
    EXPECT_LT(translationError(a[0].X_CO, X_CO), 0.01) << azimuth;
    EXPECT_LT(rotationErrorDeg(a[0].X_CO, X_CO), 3.0) << azimuth;
    EXPECT_LT(translationError(a[0].X_CO, b[0].X_CO), 0.005) << azimuth;
    const int gated_points = gated.timing().voting_points, all_points = open.timing().voting_points;
    // The table's and the distractors' points go (the box's colour points average its print over
    // a pixel's footprint, so the blends at its edges are plausible colours too: ~9 % go here).
    EXPECT_LT(gated_points, 0.95 * all_points) << azimuth;
    EXPECT_GT(gated_points, 0.2 * all_points) << azimuth;  // the box's own points stay
    frame.color = cv::Mat();
    gated.detect(frame), open.detect(frame);
    EXPECT_EQ(gated.timing().voting_points, open.timing().voting_points) << azimuth;
  }
}

// The slab-topped box on the table, seen from around: the shape barely tells it from its flips
// about the horizontal axes, the print does. Views where the vote alone places it upside down are
// turned right by the near flips; none is turned wrong.
TEST(PpfLocalizer, TheNearFlipsTurnUpsideDownPlacementsRight) {
  BoxScene s;
  const auto mesh = std::make_shared<const TriangleMesh>(boxWithSlab());
  s.scene.setVisible(s.box, false);
  const int slab_box = s.scene.addInstance(s.scene.addMesh(mesh), SE3d::fromTranslation({0, 0, 0.11}));
  s.scene.commit();
  const auto ppf = std::make_shared<const PpfModel>(PpfModel::build(*mesh));
  const auto views = test::boxModel(*mesh);
  PpfLocalizerConfig config;
  PpfLocalizer localizer(s.camera, config);
  config.flip_candidates = 0;
  PpfLocalizer without(s.camera, config);
  for (PpfLocalizer* l : {&localizer, &without}) l->addObject(3, ppf, views);
  int right = 0, right_without = 0, views_seen = 0;
  for (double azimuth = 0.2; azimuth < 6.2; azimuth += 0.5) {
    const SE3d X_WC = BoxScene::cameraPose(azimuth, 0.5);
    const RgbdFrame frame = s.render(X_WC, nullptr);
    const SE3d X_CO = X_WC.inverse() * s.scene.pose(slab_box);
    const auto a = localizer.detect(frame), b = without.detect(frame);
    ++views_seen;
    const auto isRight = [&](const std::vector<Detection>& d) {
      return d.size() == 1 && translationError(d[0].X_CO, X_CO) < 0.01 &&
             rotationErrorDeg(d[0].X_CO, X_CO) < 5;
    };
    right += isRight(a);
    right_without += isRight(b);
    EXPECT_TRUE(isRight(a) || !isRight(b)) << azimuth;  // never turned wrong
  }
  EXPECT_EQ(right, views_seen);
  EXPECT_LT(right_without, right);
}

// The box standing on the table, seen from 57 degrees up: along its bottom edge the table continues past
// the silhouette at the box's own depth. With support_contact the silhouette check says nothing
// there (the box meets its support); without it those contour points count against the truth.
// A pose lifted 3 cm off the table gets no such allowance.
TEST(PpfLocalizer, TheSilhouetteCheckExpectsTheTableWhereAnObjectStandsOnIt) {
  TableScene s;
  auto [localizer, without] = boxLocalizers(s, [](PpfLocalizerConfig& c) { c.support_contact = false; });
  for (double azimuth : {0.3, 2.6}) {
    const SE3d X_WC = BoxScene::cameraPose(azimuth, 1.0);
    SE3d X_CO;
    const RgbdFrame frame = s.render(X_WC, &X_CO);
    const PoseVerification with_contact = localizer.verify(7, X_CO, frame),
                           plain = without.verify(7, X_CO, frame);
    EXPECT_LT(plain.edge_agreement, 0.9) << azimuth;
    EXPECT_GT(with_contact.edge_agreement, plain.edge_agreement + 0.05) << azimuth;
    EXPECT_GT(with_contact.edge_agreement, 0.95) << azimuth;
    EXPECT_EQ(with_contact.depth_agreement, plain.depth_agreement);
    // Lifted off the table, its bottom edge is no contact: the same as without the allowance.
    const SE3d lifted = X_WC.inverse() * SE3d::fromTranslation({0, 0, 0.03}) * X_WC * X_CO;
    EXPECT_EQ(localizer.verify(7, lifted, frame).edge_agreement,
              without.verify(7, lifted, frame).edge_agreement);
    // And the detection is the truth.
    const auto detections = localizer.detect(frame);
    ASSERT_EQ(detections.size(), 1u) << azimuth;
    EXPECT_LT(translationError(detections[0].X_CO, X_CO), 0.01) << azimuth;
  }
}

TEST(PpfLocalizer, ABoxSeenFromStraightAboveIsPlacedByItsTopFace) {
  // One plane in view: point pairs alone cannot place it; the model's faces laid on the patch can.
  TableScene s;
  PpfLocalizer localizer(s.camera);
  localizer.addObject(7, s.box_ppf, s.box_views);
  SE3d X_CO;
  const RgbdFrame frame = s.render(BoxScene::cameraPose(0.4, 1.5), &X_CO);
  const auto detections = localizer.detect(frame);
  ASSERT_EQ(detections.size(), 1u);
  EXPECT_LT(translationError(detections[0].X_CO, X_CO), 0.005);
  EXPECT_LT(rotationErrorDeg(detections[0].X_CO, X_CO), 2.0);
}

// The box lying on its largest face, seen from straight above with the image border cutting that
// face.
struct BoxOnItsFaceScene : TableScene {
  BoxOnItsFaceScene() {
    scene.setPose(box, SE3d(SO3d::exp(Eigen::Vector3d(M_PI / 2, 0, 0)), Eigen::Vector3d(0, 0, 0.03)));
    scene.commit();
  }
  RgbdFrame cutView(SE3d* X_CO) {
    return render(SE3d::fromTranslation({0.25, 0, 0}) * BoxScene::cameraPose(0.3, 1.55), X_CO);
  }
};

// The face is laid along the visible part's sides as well, but where a cluster places the box
// confidently, those candidates come after it and the detection is the one found without them.
TEST(PpfLocalizer, PartialFaceCandidatesComeAfterAConfidentCluster) {
  BoxOnItsFaceScene s;
  auto [localizer, whole_faces_only] =
      boxLocalizers(s, [](PpfLocalizerConfig& c) { c.partial_face_candidates = false; });
  SE3d X_CO;
  const RgbdFrame frame = s.cutView(&X_CO);
  EXPECT_LT(localizer.verify(7, X_CO, frame).visible_fraction, 0.8);  // the border cuts the face
  const auto detections = localizer.detect(frame), without = whole_faces_only.detect(frame);
  ASSERT_EQ(detections.size(), 1u);
  ASSERT_EQ(without.size(), 1u);
  EXPECT_LT(translationError(detections[0].X_CO, X_CO), 0.01);
  EXPECT_LT(rotationErrorDeg(detections[0].X_CO, X_CO), 3.0);
  EXPECT_LT(translationError(detections[0].X_CO, without[0].X_CO), 1e-9);
  const auto& candidates = localizer.lastCandidates();
  EXPECT_TRUE(
      std::any_of(candidates.begin(), candidates.end(), [](const auto& c) { return c.partial_face; }));
  EXPECT_TRUE(std::none_of(whole_faces_only.lastCandidates().begin(), whole_faces_only.lastCandidates().end(),
                           [](const auto& c) { return c.partial_face; }));
}

// A small face fits a larger plane in many places as well as its own, and only colour tells them
// apart: the colour checks of the partial-face candidates go to distinct places, one each. (Here
// the box's one partly seen face gives one place; the ten-object scenes of docs/LOCALIZER.md show
// what the rule is for: a gelatin box's top beside a can's lid and a cracker box's face.)
TEST(PpfLocalizer, ThePartialFaceColourChecksGoToDistinctPlaces) {
  BoxOnItsFaceScene s;
  auto [one_per_place, four_per_place] =
      boxLocalizers(s, [](PpfLocalizerConfig& c) { c.partial_face_orientations_per_placement = 4; });
  const RgbdFrame frame = s.cutView(nullptr);
  const double nms = one_per_place.config().nms_distance * s.box_ppf->diameter();
  const auto places_shared = [&](const PpfLocalizer& localizer) {
    std::vector<Eigen::Vector3d> placed;
    int shared = 0;
    for (const auto& c : localizer.lastCandidates()) {
      if (!c.partial_face) continue;
      shared += int(std::any_of(placed.begin(), placed.end(), [&](const Eigen::Vector3d& t) {
        return (t - c.X_CO.translation()).norm() < nms;
      }));
      placed.push_back(c.X_CO.translation());
    }
    return std::pair{int(placed.size()), shared};
  };
  ASSERT_EQ(one_per_place.detect(frame).size(), 1u);
  ASSERT_EQ(four_per_place.detect(frame).size(), 1u);
  const auto [checked_one, shared_one] = places_shared(one_per_place);
  const auto [checked_four, shared_four] = places_shared(four_per_place);
  EXPECT_GE(checked_one, 1);
  EXPECT_EQ(shared_one, 0);
  EXPECT_GT(checked_four, checked_one);
  EXPECT_GT(shared_four, 0);  // without the rule the checks crowd into few places
}

TEST(PpfLocalizer, AnAbsentObjectIsNotFound) {
  TableScene s;
  s.scene.setVisible(s.box, false);
  s.scene.commit();
  PpfLocalizer localizer(s.camera);
  localizer.addObject(7, s.box_ppf, s.box_views);
  int false_positives = 0;
  for (double azimuth : {0.3, 2.0, 4.1})
    false_positives += int(localizer.detect(s.render(BoxScene::cameraPose(azimuth, 0.7), nullptr)).size());
  EXPECT_EQ(false_positives, 0);
}

TEST(PpfLocalizer, TwoInstancesAreBothFound) {
  TableScene s;
  s.scene.setPose(s.can, SE3d(SO3d::rotZ(0.8), Eigen::Vector3d(0.02, 0.2, 0.11)));
  s.scene.setVisible(s.can, false);
  const int second =
      s.scene.addInstance(s.scene.addMesh(s.mesh), SE3d(SO3d::rotZ(0.3), Eigen::Vector3d(0.0, 0.18, 0.11)));
  s.scene.commit();
  PpfLocalizerConfig config;
  config.max_instances = 3;
  PpfLocalizer localizer(s.camera, config);
  localizer.addObject(1, s.box_ppf, s.box_views);
  const SE3d X_WC = BoxScene::cameraPose(0.4, 1.1) * SE3d::fromTranslation({0.0, -0.06, -0.15});
  const auto detections = localizer.detect(s.render(X_WC, nullptr));
  const SE3d truths[] = {X_WC.inverse() * s.scene.pose(s.box), X_WC.inverse() * s.scene.pose(second)};
  int matched = 0;
  for (const auto& truth : truths)
    for (const auto& d : detections) matched += translationError(d.X_CO, truth) < 0.01;
  const RgbdFrame frame = s.render(X_WC, nullptr);
  EXPECT_EQ(matched, 2) << detections.size() << " detections; scores of the truths "
                        << localizer.verify(1, truths[0], frame).score << ", "
                        << localizer.verify(1, truths[1], frame).score;
}

TEST(PpfLocalizer, HintsRestrictTheSearchAndSeedIt) {
  TableScene s;
  PpfLocalizer localizer(s.camera);
  localizer.addObject(7, s.box_ppf, s.box_views);
  SE3d X_CO;
  const RgbdFrame frame = s.render(BoxScene::cameraPose(0.3, 0.7), &X_CO);
  // A prediction 1.5 cm and 4 degrees off: found near the truth.
  LocalizerHint near{
      7, std::nullopt,
      X_CO * SE3d::exp((Eigen::Matrix<double, 6, 1>() << 0.01, -0.011, 0, 0, 0.07, 0).finished())};
  auto detections = localizer.detect(frame, {near});
  ASSERT_EQ(detections.size(), 1u);
  EXPECT_LT(translationError(detections[0].X_CO, X_CO), 0.005);
  EXPECT_LT(rotationErrorDeg(detections[0].X_CO, X_CO), 2.0);
  const int all_points = localizer.timing().scene_points;
  // A prediction 60 cm to the side, on the empty table: only points there vote, nothing is found.
  LocalizerHint far{7, std::nullopt,
                    SE3d::fromTranslation(X_CO.rotationMatrix() * Eigen::Vector3d(0.6, 0, 0)) * X_CO};
  EXPECT_TRUE(localizer.detect(frame, {far}).empty());
  // A box around the can's pixels only: the box is not there.
  const SE3d X_CK = BoxScene::cameraPose(0.3, 0.7).inverse() * s.scene.pose(s.can);
  const Eigen::Vector2d can_pixel = s.camera.project(X_CK.translation());
  LocalizerHint can_box{7, std::array<int, 4>{int(can_pixel.x()) - 25, int(can_pixel.y()) - 35, 50, 70},
                        std::nullopt};
  EXPECT_TRUE(localizer.detect(frame, {can_box}).empty());
  // Hints for another object leave this one's search alone.
  EXPECT_EQ(localizer.detect(frame, {LocalizerHint{99, std::nullopt, X_CO}}).size(), 1u);
  EXPECT_EQ(localizer.timing().scene_points, all_points);
}

TEST(PpfLocalizer, BadInputGivesClearErrorsOrNothing) {
  TableScene s;
  PpfLocalizer localizer(s.camera);
  EXPECT_TRUE(localizer.detect(s.render(BoxScene::cameraPose(0.3, 0.7), nullptr)).empty());  // no objects yet
  localizer.addObject(7, s.box_ppf, s.box_views);
  EXPECT_THROW(localizer.addObject(7, s.box_ppf, s.box_views), InvalidArgument);
  EXPECT_THROW(localizer.addObject(8, nullptr, s.box_views), InvalidArgument);
  RgbdFrame frame = s.render(BoxScene::cameraPose(0.3, 0.7), nullptr);
  RgbdFrame empty = frame;
  empty.depth = cv::Mat();
  EXPECT_THROW(localizer.detect(empty), InvalidArgument);
  RgbdFrame small = frame;
  small.depth = cv::Mat(240, 320, CV_32F, cv::Scalar(0.5));
  try {
    localizer.detect(small);
    FAIL() << "expected a size error";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("320x240"), std::string::npos) << e.what();
  }
  RgbdFrame zeros = frame;
  zeros.depth = cv::Mat(frame.depth.size(), CV_32F, cv::Scalar(0));
  EXPECT_TRUE(localizer.detect(zeros).empty());
  RgbdFrame nans = frame;
  nans.depth = cv::Mat(frame.depth.size(), CV_32F, cv::Scalar(std::nan("")));
  EXPECT_TRUE(localizer.detect(nans).empty());
  RgbdFrame depth_only = frame;
  depth_only.color = cv::Mat();
  for (const auto& d : localizer.detect(depth_only)) EXPECT_TRUE(d.X_CO.allFinite());
  EXPECT_THROW(localizer.localize(LocalizerInput{}), InvalidArgument);
  EXPECT_THROW(localizer.verify(99, SE3d(), frame), InvalidArgument);
  EXPECT_EQ(localizer.verify(7, SE3d::fromTranslation({std::nan(""), 0, 0}), frame).score, 0.0);
}

TEST(RgbLocalizer, FindsTheCanFromColourAloneNearTheTruthAndRejectsBadInput) {
  // The weaker mode: the can's red label segments it; distance from its silhouette area.
  TableScene s;
  s.scene.setVisible(s.box, false);
  s.scene.commit();
  const TriangleMesh can = loadObject("labelled_can");
  auto can_ppf = std::make_shared<const PpfModel>(PpfModel::build(can));
  RgbLocalizer localizer(s.camera);
  localizer.addObject(2, can_ppf, test::boxModel(can));
  int close = 0;
  for (double azimuth : {0.3, 1.2, 2.0, 3.0, 4.1, 5.2}) {
    const SE3d X_WC = BoxScene::cameraPose(azimuth, 0.7);
    RgbdFrame frame = s.render(X_WC, nullptr);
    frame.depth = cv::Mat();
    const SE3d X_CO = X_WC.inverse() * s.scene.pose(s.can);
    const auto detections = localizer.detect(frame);
    ASSERT_LE(detections.size(), 1u);
    if (detections.empty()) continue;
    EXPECT_EQ(detections[0].obj_id, 2);
    // Along the image plane the blob pins it down; along the ray only the silhouette area does.
    const Eigen::Vector3d error = detections[0].X_CO.translation() - X_CO.translation();
    close += error.head<2>().norm() < 0.02 && std::abs(error.z()) < 0.08;
    std::printf("RGB-only at azimuth %.1f: error %.1f mm across, %.1f mm along the ray, score %.2f\n",
                azimuth, 1000 * error.head<2>().norm(), 1000 * error.z(), detections[0].score);
  }
  EXPECT_GE(close, 2);
  RgbdFrame no_color = s.render(BoxScene::cameraPose(0.3, 0.7), nullptr);
  no_color.color = cv::Mat();
  EXPECT_THROW(localizer.detect(no_color), InvalidArgument);
  TriangleMesh grey = loadObject("textured_box");
  grey.material.texture = cv::Mat();
  grey.material.diffuse = Eigen::Vector3f(0.5f, 0.5f, 0.5f);
  EXPECT_THROW(
      localizer.addObject(3, std::make_shared<const PpfModel>(PpfModel::build(grey)), test::boxModel(grey)),
      InvalidArgument);
}

TEST(PpfLocalizer, ConfigValuesOutOfRangeAreRefusedByName) {
  const PinholeCamerad camera(CameraIntrinsics{64, 48, 60, 60, 31.5, 23.5, {}});
  const std::vector<std::pair<std::function<void(PpfLocalizerConfig&)>, std::string>> cases{
      {[](PpfLocalizerConfig& c) { c.scene_sampling_step = 1e-9; }, "scene_sampling_step"},
      {[](PpfLocalizerConfig& c) { c.min_score = 5; }, "min_score must be in [0, 1], got 5"},
      {[](PpfLocalizerConfig& c) { c.verified_clusters = -3; }, "verified_clusters"},
      {[](PpfLocalizerConfig& c) { c.screened_clusters = -1; }, "screened_clusters"},
      {[](PpfLocalizerConfig& c) { c.screened_verified = -2; }, "screened_verified"},
      {[](PpfLocalizerConfig& c) { c.max_depth = std::nan(""); }, "max_depth"},
      {[](PpfLocalizerConfig& c) { c.reference_stride = 0; }, "reference_stride"},
      {[](PpfLocalizerConfig& c) { c.peak_fraction = 0; }, "peak_fraction"},
      {[](PpfLocalizerConfig& c) { c.min_visible_fraction = 1.5; }, "min_visible_fraction"},
      {[](PpfLocalizerConfig& c) { c.time_budget_ms = -1; }, "time_budget_ms"},
      {[](PpfLocalizerConfig& c) { c.threads = 0; }, "threads"},
      {[](PpfLocalizerConfig& c) { c.color_gate_fraction = 2; }, "color_gate_fraction"},
      {[](PpfLocalizerConfig& c) {
         c.score_weights = {1, 2};
       },
       "score_weights must be 6 finite numbers"},
      {[](PpfLocalizerConfig& c) { c.score_weights[3] = std::nan(""); }, "score_weights"},
  };
  for (const auto& [edit, expected] : cases) {
    PpfLocalizerConfig config;
    edit(config);
    try {
      PpfLocalizer localizer(camera, config);
      ADD_FAILURE() << "accepted: " << expected;
    } catch (const InvalidArgument& e) {
      EXPECT_NE(std::string(e.what()).find(expected), std::string::npos) << e.what();
    }
  }
  EXPECT_NO_THROW(PpfLocalizer(camera, PpfLocalizerConfig{}));
}

static_assert(LocalizerLike<PpfLocalizer>);
static_assert(LocalizerLike<RgbLocalizer>);

}  // namespace
}  // namespace poseservo
