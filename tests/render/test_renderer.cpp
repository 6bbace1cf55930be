// Renderer against closed forms: depth of planes, spheres and boxes to 1e-6 m, normals, masks and
// visible fractions under analytic occlusion, Lambert shading and shadows, and invariance of the
// images to threads and to the bounding-box culling.
#include <cmath>
#include <optional>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "poseservo/dataset/bop.hpp"
#include "poseservo/geometry/primitives.hpp"
#include "poseservo/render/renderer.hpp"

namespace poseservo {
namespace {

using Vector3d = Eigen::Vector3d;

PinholeCamera<double> testCamera(int width = 320, int height = 240) {
  CameraIntrinsics k;
  k.width = width, k.height = height;
  k.fx = 300.0, k.fy = 310.0, k.cx = 0.5 * width - 0.3, k.cy = 0.5 * height + 0.2;
  return PinholeCamera<double>(k);
}

// A camera pose in W looking along +z of W, tilted a little so that no axis is trivial.
SE3d cameraPose() { return SE3d(SO3d::fromRpy(0.05, -0.08, 0.3), Vector3d(0.02, -0.03, -0.1)); }

Vector3d rayOf(const PinholeCamera<double>& camera, int x, int y) {
  return Vector3d((x - camera.cx()) / camera.fx(), (y - camera.cy()) / camera.fy(), 1.0);
}

RenderSettings backend(bool rasterize) {
  RenderSettings settings;
  settings.rasterize = rasterize;
  return settings;
}

// Closed-form depth (t along a z = 1 ray in C) of a sphere centred at c_C.
std::optional<double> sphereDepth(const Vector3d& d, const Vector3d& c_C, double r,
                                  double* margin = nullptr) {
  const double a = d.squaredNorm(), b = -2.0 * d.dot(c_C), cc = c_C.squaredNorm() - r * r;
  const double disc = b * b - 4 * a * cc;
  if (margin) *margin = disc / (4 * a * r * r);
  if (disc < 0) return std::nullopt;
  return (-b - std::sqrt(disc)) / (2 * a);
}

TEST(Renderer, TiltedPlaneDepthAndNormals) {
  RenderScene scene;
  BackgroundPlane plane;
  plane.normal_W = Vector3d(0.1, -0.2, -1.0).normalized();
  plane.offset = -0.9;
  scene.setBackgroundPlane(plane);
  scene.commit();
  const auto camera = testCamera();
  const SE3d X_WC = cameraPose();
  for (const bool raster : {true, false}) {
    SCOPED_TRACE(raster ? "rasterised" : "ray cast");
    RenderImages images;
    Renderer(backend(raster)).render(scene, camera, X_WC, {true, true, true, true}, images);
    const Eigen::Matrix3d R_CW = X_WC.inverse().rotationMatrix();
    const Vector3d n_C = R_CW * plane.normal_W;
    const double offset_C = plane.offset - plane.normal_W.dot(X_WC.translation());  // n_C . p_C = offset_C
    double worst = 0.0;
    for (int y = 0; y < camera.height(); ++y)
      for (int x = 0; x < camera.width(); ++x) {
        const Vector3d d = rayOf(camera, x, y);
        const double expected = offset_C / n_C.dot(d);
        ASSERT_GT(expected, 0.0);
        worst = std::max(worst, std::abs(double(images.depth.at<float>(y, x)) - expected));
        EXPECT_EQ(images.instances.at<std::uint16_t>(y, x), 0);
      }
    EXPECT_LT(worst, 1e-6);
    const cv::Vec3f n = images.normals.at<cv::Vec3f>(100, 100);
    const Vector3d facing = n_C.dot(rayOf(camera, 100, 100)) < 0 ? n_C : Vector3d(-n_C);
    EXPECT_LT((Vector3d(n[0], n[1], n[2]) - facing).norm(), 1e-6);
  }
}

TEST(Renderer, SphereDepthMatchesClosedForm) {
  RenderScene scene;
  const SE3d X_WC = cameraPose();
  const Vector3d c_C(0.03, -0.02, 0.7);
  const double r = 0.12;
  scene.addSphere(r, X_WC * SE3d::fromTranslation(c_C));
  scene.commit();
  const auto camera = testCamera();
  for (const bool raster : {true, false}) {
    SCOPED_TRACE(raster ? "rasterised" : "ray cast");
    RenderImages images;
    Renderer(backend(raster)).render(scene, camera, X_WC, {}, images);
    double worst = 0.0;
    int hits = 0;
    for (int y = 0; y < camera.height(); ++y)
      for (int x = 0; x < camera.width(); ++x) {
        double margin = 0.0;
        const auto expected = sphereDepth(rayOf(camera, x, y), c_C, r, &margin);
        const float depth = images.depth.at<float>(y, x);
        if (std::abs(margin) < 1e-4) continue;  // grazing rays: float and double may disagree
        ASSERT_EQ(expected.has_value(), depth > 0.f) << x << "," << y;
        EXPECT_EQ(images.instances.at<std::uint16_t>(y, x), expected ? 1 : 0);
        if (!expected) continue;
        ++hits;
        worst = std::max(worst, std::abs(double(depth) - *expected));
      }
    EXPECT_GT(hits, 5000);
    EXPECT_LT(worst, 1e-6);
  }
}

// Slab intersection of a ray (origin o, direction d in the box frame) with a centred box.
std::optional<double> boxHit(const Vector3d& o, const Vector3d& d, const Vector3d& half, double* margin) {
  double t0 = -1e300, t1 = 1e300;
  for (int k = 0; k < 3; ++k) {
    const double a = (-half[k] - o[k]) / d[k], b = (half[k] - o[k]) / d[k];
    t0 = std::max(t0, std::min(a, b));
    t1 = std::min(t1, std::max(a, b));
  }
  *margin = t1 - t0;
  if (t0 > t1 || t1 < 0) return std::nullopt;
  return t0;
}

TEST(Renderer, BoxMeshDepthMatchesSlabIntersection) {
  RenderScene scene;
  const Vector3d size(0.2, 0.12, 0.3);
  const int mesh = scene.addMesh(std::make_shared<TriangleMesh>(makeBox(size.cast<float>())));
  const SE3d X_WC = cameraPose();
  const SE3d X_CO(SO3d::fromRpy(0.4, -0.3, 0.7), Vector3d(-0.02, 0.03, 0.8));
  scene.addInstance(mesh, X_WC * X_CO);
  scene.commit();
  const auto camera = testCamera();
  for (const bool raster : {true, false}) {
    SCOPED_TRACE(raster ? "rasterised" : "ray cast");
    RenderImages images;
    Renderer(backend(raster)).render(scene, camera, X_WC, {true, true, true, false}, images);
    const SE3d X_OC = X_CO.inverse();
    double worst = 0.0;
    int hits = 0, edge_mismatch = 0;
    for (int y = 0; y < camera.height(); ++y)
      for (int x = 0; x < camera.width(); ++x) {
        double margin = 0.0;
        const auto expected =
            boxHit(X_OC.translation(), X_OC.rotationMatrix() * rayOf(camera, x, y), 0.5 * size, &margin);
        const float depth = images.depth.at<float>(y, x);
        if (std::abs(margin) < 1e-5) {  // the ray skims an edge
          edge_mismatch += expected.has_value() != (depth > 0.f);
          continue;
        }
        ASSERT_EQ(expected.has_value(), depth > 0.f) << x << "," << y;
        if (!expected) continue;
        ++hits;
        worst = std::max(worst, std::abs(double(depth) - *expected));
      }
    EXPECT_GT(hits, 5000);
    EXPECT_LT(worst, 1e-6);
    EXPECT_LE(edge_mismatch, 4);
  }
}

TEST(Renderer, OcclusionMasksAndVisibleFraction) {
  // Sphere A in front partly hides sphere B; both analytic, so every mask pixel has a closed form.
  RenderScene scene;
  const SE3d X_WC = cameraPose();
  const Vector3d a_C(-0.05, 0.0, 0.5), b_C(0.06, 0.02, 0.9);
  const double ra = 0.08, rb = 0.15;
  const int a = scene.addSphere(ra, X_WC * SE3d::fromTranslation(a_C));
  const int b = scene.addSphere(rb, X_WC * SE3d::fromTranslation(b_C));
  scene.commit();
  const auto camera = testCamera();
  const int margin = 40;
  const auto wide = PinholeCamera<double>::fromK((Eigen::Matrix3d() << camera.fx(), 0, camera.cx() + margin,
                                                  0, camera.fy(), camera.cy() + margin, 0, 0, 1)
                                                     .finished(),
                                                 camera.width() + 2 * margin, camera.height() + 2 * margin);
  for (const bool raster : {true, false}) {
    SCOPED_TRACE(raster ? "rasterised" : "ray cast");
    const Renderer renderer(backend(raster));
    RenderImages images;
    renderer.render(scene, camera, X_WC, {}, images);
    cv::Mat depth_b, mask_b_all;
    renderer.renderInstance(scene, b, wide, X_WC, depth_b, &mask_b_all);
    int expected_visible = 0, expected_all = 0, wrong = 0;
    for (int y = -margin; y < camera.height() + margin; ++y)
      for (int x = -margin; x < camera.width() + margin; ++x) {
        double ma = 0, mb = 0;
        const Vector3d d = rayOf(camera, x, y);
        const auto ta = sphereDepth(d, a_C, ra, &ma), tb = sphereDepth(d, b_C, rb, &mb);
        const bool clear = std::abs(ma) > 1e-4 && std::abs(mb) > 1e-4;
        expected_all += tb.has_value();
        if (clear) wrong += bool(tb) != (mask_b_all.at<uchar>(y + margin, x + margin) > 0);
        if (x < 0 || y < 0 || x >= camera.width() || y >= camera.height()) continue;
        const int expected_label = ta ? a + 1 : tb ? b + 1 : 0;
        expected_visible += expected_label == b + 1;
        if (clear) wrong += images.instances.at<std::uint16_t>(y, x) != expected_label;
      }
    EXPECT_EQ(wrong, 0);
    cv::Mat visib_b = images.instances == (b + 1);
    const bop::GtInfoEntry info = bop::computeGtInfo(mask_b_all, margin, visib_b, images.depth);
    EXPECT_NEAR(info.px_count_all, expected_all, 0.002 * expected_all);
    EXPECT_NEAR(info.px_count_visib, expected_visible, 0.002 * expected_visible + 2);
    EXPECT_NEAR(info.visib_fract, double(expected_visible) / expected_all, 2e-3);
    EXPECT_GT(info.visib_fract, 0.3);
    EXPECT_LT(info.visib_fract, 0.95);
    EXPECT_EQ(info.px_count_valid,
              cv::countNonZero(mask_b_all(cv::Rect(margin, margin, camera.width(), camera.height()))));
  }
}

TEST(Renderer, LambertShadingAndShadows) {
  RenderScene scene;
  BackgroundPlane table;  // z = 0, white
  table.material.diffuse = Eigen::Vector3f(1.f, 1.f, 1.f);
  table.material.specular = 0.f;
  scene.setBackgroundPlane(table);
  Material grey;
  grey.specular = 0.f;
  scene.addSphere(0.05, SE3d::fromTranslation(Vector3d(0.0, 0.0, 0.2)), grey);
  scene.commit();
  RenderSettings settings;
  settings.ambient = {0.1, 0.1, 0.1};
  settings.fill_light.enabled = false;
  settings.key_light.vector = {0.0, 0.0, -1.0};  // straight down
  settings.key_light.intensity = 0.6;
  settings.shadows = true;
  // Camera 1 m above the table, off to the side, looking down (optical z = -z_W).
  const SE3d X_WC(SO3d::rotX(M_PI), Vector3d(0.25, 0.0, 1.0));
  const auto camera = testCamera();
  RenderImages images;
  Renderer(settings).render(scene, camera, X_WC, {true, false, true, true}, images);
  // A lit table pixel far from the sphere: 255 * (0.1 + 0.6) = 178.5; a table pixel below the sphere: ambient
  // only.
  const Eigen::Vector2d lit = camera.project(X_WC.inverse() * Vector3d(0.3, 0.2, 0.0));
  // Inside the shadow disc (radius 0.05 about the origin) and outside the sphere's outline seen from C.
  const Eigen::Vector2d shadow = camera.project(X_WC.inverse() * Vector3d(0.035, 0.0, 0.0));
  const auto at = [&](const Eigen::Vector2d& p) {
    return images.color.at<cv::Vec3b>(int(std::lround(p.y())), int(std::lround(p.x())));
  };
  EXPECT_NEAR(at(lit)[1], 178.5, 1.0);
  ASSERT_EQ(images.instances.at<std::uint16_t>(int(std::lround(shadow.y())), int(std::lround(shadow.x()))),
            0);
  EXPECT_NEAR(at(shadow)[1], 25.5, 1.0);
  // The sphere's top, lit head-on: albedo 0.7 * (0.1 + 0.6).
  const Eigen::Vector2d top = camera.project(X_WC.inverse() * Vector3d(0.0, 0.0, 0.25));
  EXPECT_NEAR(at(top)[2], 255 * 0.7 * 0.7, 1.5);
}

TEST(Renderer, ImagesDoNotDependOnThreadsOrCulling) {
  RenderScene scene;
  const int mesh = scene.addMesh(std::make_shared<TriangleMesh>(loadObject("textured_box")));
  const int can = scene.addMesh(std::make_shared<TriangleMesh>(loadObject("labelled_can")));
  const SE3d X_WC = cameraPose();
  scene.addInstance(mesh, X_WC * SE3d(SO3d::fromRpy(0.3, 0.2, 0.1), Vector3d(0.05, 0.0, 0.7)));
  scene.addInstance(can, X_WC * SE3d(SO3d::fromRpy(1.2, 0.0, 0.3), Vector3d(-0.1, 0.05, 0.5)));
  scene.addSphere(0.03, X_WC * SE3d::fromTranslation(Vector3d(0.12, -0.08, 0.45)));
  scene.setBackgroundPlane(BackgroundPlane{Vector3d(0, 0, 1), -1.0, 0.5, {}});
  scene.commit();
  const auto camera = testCamera();
  RenderSettings one, many, uncut;
  one.shadows = many.shadows = uncut.shadows = true;
  many.threads = 3;
  uncut.cull_to_bounds = false;
  uncut.rasterize = false;
  RenderSettings traced = uncut;
  traced.cull_to_bounds = true;
  traced.threads = 2;
  RenderImages a, b, c, d;
  const RenderRequest all{true, true, true, true};
  Renderer(one).render(scene, camera, X_WC, all, a);
  Renderer(many).render(scene, camera, X_WC, all, b);
  Renderer(uncut).render(scene, camera, X_WC, all, c);
  Renderer(traced).render(scene, camera, X_WC, all, d);
  EXPECT_EQ(cv::norm(a.depth, b.depth, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(a.instances, b.instances, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(a.color, b.color, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(c.depth, d.depth, cv::NORM_INF), 0.0);  // culling changes nothing
  EXPECT_EQ(cv::norm(c.color, d.color, cv::NORM_INF), 0.0);
  // Rasterised and ray-cast images agree except on a few pixels centred exactly on an edge.
  const cv::Mat differ = a.instances != c.instances;
  EXPECT_LT(cv::countNonZero(differ), 20);
  cv::Mat depth_error;
  cv::absdiff(a.depth, c.depth, depth_error);
  depth_error.setTo(0, differ);
  EXPECT_LT(cv::norm(depth_error, cv::NORM_INF), 1e-5);
  // Each object is visible; hiding one removes its label.
  for (int label = 1; label <= 3; ++label) EXPECT_GT(cv::countNonZero(a.instances == label), 100) << label;
  scene.setVisible(0, false);
  EXPECT_THROW(Renderer().render(scene, camera, X_WC, all, a), InvalidArgument);  // not committed
  scene.commit();
  Renderer().render(scene, camera, X_WC, all, a);
  EXPECT_EQ(cv::countNonZero(a.instances == 1), 0);
}

TEST(Renderer, DistortedCameraPutsPointsWhereTheModelProjectsThem) {
  CameraIntrinsics k;
  k.width = 320, k.height = 240, k.fx = 280, k.fy = 280, k.cx = 160, k.cy = 120;
  k.distortion = {-0.25, 0.08, 0.001, -0.0005, 0.0};
  const PinholeCamera<double> camera(k);
  RenderScene scene;
  const Vector3d c_C(0.18, 0.1, 0.6);  // towards a corner, where distortion is strong
  scene.addSphere(0.02, SE3d::fromTranslation(c_C));
  scene.commit();
  RenderImages images;
  Renderer().render(scene, camera, SE3d::identity(), {}, images);
  cv::Moments m = cv::moments(images.instances == 1, true);
  const Eigen::Vector2d centroid(m.m10 / m.m00, m.m01 / m.m00), projected = camera.project(c_C);
  EXPECT_LT((centroid - projected).norm(), 0.6);
}

TEST(Renderer, RasteriserIsWatertight) {
  // A UV sphere seen along its axis with the pole on a pixel corner: its 45-degree edges pass
  // exactly through pixel centres, where rounding must not open cracks between triangles.
  RenderScene scene;
  scene.addInstance(scene.addMesh(std::make_shared<TriangleMesh>(makeSphere(0.06f, 48, 96))), SE3d());
  scene.commit();
  const auto camera = PinholeCamera<double>::fromK(
      (Eigen::Matrix3d() << 1200, 0, 99.5, 0, 1200, 99.5, 0, 0, 1).finished(), 200, 200);
  // Above the north pole looking down, and below the south pole looking up.
  for (const SE3d& X_WC : {SE3d(SO3d::rotX(M_PI), Vector3d(0, 0, 0.8)), SE3d(SO3d(), Vector3d(0, 0, -0.8))}) {
    RenderImages images;
    Renderer().render(scene, camera, X_WC, {}, images);
    int holes = 0;
    for (int y = 1; y < 199; ++y)
      for (int x = 1; x < 199; ++x)
        if (!images.instances.at<std::uint16_t>(y, x) && images.instances.at<std::uint16_t>(y - 1, x) &&
            images.instances.at<std::uint16_t>(y + 1, x) && images.instances.at<std::uint16_t>(y, x - 1) &&
            images.instances.at<std::uint16_t>(y, x + 1))
          ++holes;
    EXPECT_EQ(holes, 0) << X_WC.translation().transpose();
    EXPECT_GT(cv::countNonZero(images.instances), 20000);
  }
}

TEST(Renderer, BadCallsAreRejected) {
  RenderScene scene;
  EXPECT_THROW(scene.addInstance(3, SE3d()), InvalidArgument);
  EXPECT_THROW(scene.addSphere(-1.0, SE3d()), InvalidArgument);
  EXPECT_THROW(scene.setPose(0, SE3d()), InvalidArgument);
  const int s = scene.addSphere(0.1, SE3d());
  SE3d nan_pose = SE3d::fromTranslation(Vector3d(std::nan(""), 0, 0));
  EXPECT_THROW(scene.setPose(s, nan_pose), InvalidArgument);
  TriangleMesh empty;
  EXPECT_THROW(scene.addMesh(std::make_shared<TriangleMesh>(empty)), InputError);
}

}  // namespace
}  // namespace poseservo
