// PPF features and models: the voting geometry by hand (alignment, angles, colour classes,
// outlines, vote read-out, sorting, slabs), the model table and its cache, shape symmetries and
// near flips, colour points, and degenerate meshes.
#include "poseservo/perception/ppf_localizer.hpp"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <random>

#include <gtest/gtest.h>

#include "poseservo/core/error.hpp"
#include "poseservo/geometry/primitives.hpp"
#include "support/box_scene.hpp"

namespace poseservo {
namespace {

using test::boxWithSlab;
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
}  // namespace
}  // namespace poseservo
