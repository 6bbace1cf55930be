// Sparse view models: the geodesic sphere, contour and surface points against the closed forms of
// a box and a sphere, the closest-view lookup, and a cache that is rebuilt when stale or corrupt.
#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>

#include "poseservo/core/error.hpp"
#include "poseservo/geometry/primitives.hpp"
#include "poseservo/perception/view_model.hpp"
#include "support/data_fixtures.hpp"

namespace poseservo {
namespace {

TEST(GeodesicSphere, CountsAndUniformity) {
  const int expected[] = {12, 42, 162, 642, 2562};
  for (int n = 0; n <= 4; ++n) {
    const auto v = geodesicSphere(n);
    ASSERT_EQ(int(v.size()), expected[n]);
    for (const auto& p : v) EXPECT_NEAR(p.norm(), 1.0, 1e-12);
  }
  // Every direction has a view within half the spacing (~3.9 degrees for 2,562 views).
  const auto v = geodesicSphere(4);
  for (int k = 0; k < 200; ++k) {
    const Eigen::Vector3d d =
        Eigen::Vector3d(std::sin(k * 1.7), std::cos(k * 0.9), std::sin(k * 0.37)).normalized();
    double best = -1;
    for (const auto& p : v) best = std::max(best, p.dot(d));
    EXPECT_GT(best, std::cos(3.0 * M_PI / 180.0));
  }
}

ViewModelConfig smallConfig() {
  ViewModelConfig c;
  c.sphere_subdivisions = 1;  // 42 views
  c.contour_points = 60;
  c.surface_points = 60;
  c.image_size = 200;
  return c;
}

TEST(ViewModel, BoxPointsLieOnTheBoxAndTheContour) {
  const Eigen::Vector3f half(0.08f, 0.05f, 0.11f);
  const ViewModel model = ViewModel::build(makeBox(2.f * half), smallConfig());
  ASSERT_EQ(model.views().size(), 42u);
  for (const auto& view : model.views()) {
    ASSERT_GE(view.contour.size(), 50u);
    ASSERT_GE(view.surface.size(), 50u);
    for (const auto& p : view.contour) {
      // On the silhouette edge of the box: within half a render pixel (0.8 mm here) of its surface.
      const Eigen::Vector3f d = p.p_O.cwiseAbs() - half;
      EXPECT_LT(d.cwiseMax(0.f).norm(), 1e-3f);
      EXPECT_GT(d.maxCoeff(), -1e-3f);
      // The contour normal is a unit vector perpendicular to the view direction, pointing away
      // from the object's centre line.
      EXPECT_NEAR(p.normal_O.norm(), 1.f, 1e-4f);
      EXPECT_NEAR(p.normal_O.dot(view.direction_O), 0.f, 1e-4f);
      const Eigen::Vector3f lateral = p.p_O - p.p_O.dot(view.direction_O) * view.direction_O;
      EXPECT_GT(p.normal_O.dot(lateral), 0.f);
      EXPECT_GT(p.foreground_distance, 0.f);
      EXPECT_GT(p.background_distance, 0.f);
    }
    for (const auto& p : view.surface) {
      const Eigen::Vector3f q = p.p_O.cwiseAbs().cwiseQuotient(half);
      EXPECT_NEAR(q.maxCoeff(), 1.f, 2e-3f);
      EXPECT_GT(p.normal_O.dot(view.direction_O), 0.f);           // visible from the view
      EXPECT_NEAR(p.normal_O.cwiseAbs().maxCoeff(), 1.f, 1e-4f);  // a face normal
    }
  }
}

TEST(ViewModel, SphereContourIsTheGreatCircleSeenFromTheView) {
  // Seen from distance d, a sphere's outline is the circle of tangency: |p| = r and p.v = r^2 / d.
  const float r = 0.06f;
  const ViewModelConfig c = smallConfig();
  const TriangleMesh sphere = makeSphere(r, 48, 96);
  const ViewModel model = ViewModel::build(sphere, c);
  // The view cameras' focal length: the bounding sphere spans 90 % of the image.
  const double f =
      0.45 * c.image_size * c.sphere_radius / double(sphere.vertices.colwise().norm().maxCoeff());
  const double limb_px = f * std::tan(std::asin(double(r) / c.sphere_radius));
  for (const auto& view : model.views())
    for (const auto& p : view.contour) {
      // On the silhouette edge, not at a boundary pixel's centre: within half a pixel (0.33 mm).
      EXPECT_NEAR(p.p_O.norm(), r, 4e-4f);
      const Eigen::Vector3f lateral = p.p_O - p.p_O.dot(view.direction_O) * view.direction_O;
      const double image_radius =
          f * double(lateral.norm()) / (c.sphere_radius - double(p.p_O.dot(view.direction_O)));
      EXPECT_NEAR(image_radius, limb_px, 0.6);
      // Boundary pixels lie up to a pixel inside the limb, where the surface turns towards the view:
      // at 90 px image radius that moves the point ~0.15 rad round the sphere (r sin 0.15 = 9 mm).
      EXPECT_NEAR(p.p_O.dot(view.direction_O), r * r / float(c.sphere_radius), 0.012f);
      const Eigen::Vector3f radial = (p.p_O - p.p_O.dot(view.direction_O) * view.direction_O).normalized();
      EXPECT_GT(p.normal_O.dot(radial), 0.99f);
      // Across the disc: the foreground run is about the apparent diameter.
      EXPECT_NEAR(p.foreground_distance, 2 * r, 0.01f);
    }
}

TEST(ViewModel, ClosestViewIsTheBestAligned) {
  const ViewModel model = ViewModel::build(makeBox(Eigen::Vector3f::Constant(0.1f)), smallConfig());
  for (int k = 0; k < 50; ++k) {
    const Eigen::Vector3d d(std::cos(k * 0.7), std::sin(k * 1.3), std::cos(k * 0.29) - 0.2);
    const std::size_t i = model.closestView(d);
    for (const auto& v : model.views())
      EXPECT_LE(v.direction_O.dot(d.normalized().cast<float>()),
                model.views()[i].direction_O.dot(d.normalized().cast<float>()) + 1e-6f);
  }
  EXPECT_THROW(model.closestView(Eigen::Vector3d::Zero()), InvalidArgument);
}

// With 2,562 views closestView looks in a cube-map cell's list: the same index as a scan of every
// view (largest dot, lowest index among equals) for random directions, the views' own directions,
// the cube's axes, edges and corners (cell borders), and after a cache round trip.
TEST(ViewModel, TheCellLookupGivesTheScansViewEverywhere) {
  ViewModelConfig c = smallConfig();
  c.sphere_subdivisions = 4;
  c.image_size = 32, c.contour_points = 4, c.surface_points = 4;
  const ViewModel model = ViewModel::build(makeBox(Eigen::Vector3f::Constant(0.1f)), c);
  ASSERT_EQ(model.views().size(), 2562u);
  const auto scan = [&](const Eigen::Vector3d& direction) {
    const Eigen::Vector3f d = direction.normalized().cast<float>();
    std::size_t best = 0;
    float best_dot = -2.f;
    for (std::size_t i = 0; i < model.views().size(); ++i)
      if (const float dot = model.views()[i].direction_O.dot(d); dot > best_dot) best_dot = dot, best = i;
    return best;
  };
  std::vector<Eigen::Vector3d> directions;
  std::mt19937 rng(4);
  std::normal_distribution<double> g;
  for (int k = 0; k < 20000; ++k) directions.emplace_back(g(rng), g(rng), g(rng));
  for (const auto& v : model.views()) directions.push_back(v.direction_O.cast<double>());
  for (int x = -1; x <= 1; ++x)
    for (int y = -1; y <= 1; ++y)
      for (int z = -1; z <= 1; ++z)
        if (x || y || z) directions.emplace_back(x, y, z);
  // Just either side of a cell border (cells are 1/8 of a face coordinate wide).
  for (int k = -8; k <= 8; ++k)
    for (const double e : {-1e-7, 0.0, 1e-7}) directions.emplace_back(1.0, k / 8.0 + e, 0.3);
  int mismatches = 0;
  for (const auto& d : directions) mismatches += model.closestView(d) != scan(d);
  EXPECT_EQ(mismatches, 0) << "of " << directions.size();
  const auto path = std::filesystem::temp_directory_path() / "poseservo_test_cell_lookup.psvm";
  model.write(path.string());
  std::string why;
  const auto read = ViewModel::read(path.string(), model.key(), &why);
  ASSERT_TRUE(read) << why;
  for (std::size_t k = 0; k < 2000; ++k) EXPECT_EQ(read->closestView(directions[k]), scan(directions[k]));
  std::filesystem::remove(path);
}

TEST(ViewModel, ACancelledBuildStopsAtTheNextViewAndWritesNoCache) {
  const auto dir = test::scratchDir();
  const std::string path = (dir / "cancelled.psvm").string();
  const TriangleMesh box = makeBox(Eigen::Vector3f(0.1f, 0.06f, 0.04f));
  int polls = 0;
  const auto cancelAfterFive = [&] { return ++polls > 5; };
  try {
    (void)ViewModel::loadOrBuild(box, smallConfig(), path, nullptr, cancelAfterFive);
    ADD_FAILURE() << "expected Cancelled";
  } catch (const Cancelled& e) {
    EXPECT_NE(std::string(e.what()).find("cancelled after 5 of"), std::string::npos) << e.what();
  }
  EXPECT_EQ(polls, 6);  // polled once a view, stopped at the first true
  EXPECT_FALSE(std::filesystem::exists(path));
  // Never cancelled: the same model as without a check.
  const ViewModel built = ViewModel::build(box, smallConfig(), [] { return false; });
  EXPECT_EQ(built.views().size(), ViewModel::build(box, smallConfig()).views().size());
}

TEST(ViewModel, CacheIsReusedOnlyWhenIntact) {
  const auto dir = test::scratchDir();
  const std::string path = (dir / "box.psvm").string();
  const TriangleMesh box = makeBox(Eigen::Vector3f(0.1f, 0.06f, 0.04f));
  std::string why;
  const ViewModel built = ViewModel::loadOrBuild(box, smallConfig(), path, &why);
  EXPECT_EQ(why, "no cache file");
  const ViewModel loaded = ViewModel::loadOrBuild(box, smallConfig(), path, &why);
  EXPECT_TRUE(why.empty()) << why;
  ASSERT_EQ(loaded.views().size(), built.views().size());
  for (std::size_t i = 0; i < built.views().size(); ++i) {
    ASSERT_EQ(loaded.views()[i].contour.size(), built.views()[i].contour.size());
    EXPECT_EQ(loaded.views()[i].contour.back().p_O, built.views()[i].contour.back().p_O);
    EXPECT_EQ(loaded.views()[i].surface.front().normal_O, built.views()[i].surface.front().normal_O);
  }
  // Another config or mesh: stale.
  ViewModelConfig other = smallConfig();
  other.contour_points = 61;
  ViewModel::loadOrBuild(box, other, path, &why);
  EXPECT_NE(why.find("another mesh or configuration"), std::string::npos) << why;
  // A flipped byte in the middle, or a truncated file: corrupt.
  {
    std::fstream f(path, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(200);
    f.put('\x7f');
  }
  ViewModel::loadOrBuild(box, other, path, &why);
  EXPECT_NE(why.find("checksum"), std::string::npos) << why;
  std::filesystem::resize_file(path, 100);
  ViewModel::loadOrBuild(box, other, path, &why);
  EXPECT_FALSE(why.empty());
  ViewModel::loadOrBuild(box, other, path, &why);
  EXPECT_TRUE(why.empty()) << why;  // rebuilt and rewritten: now intact
}

}  // namespace
}  // namespace poseservo
