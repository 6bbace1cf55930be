#include "poseservo/sim/synthetic_sequence.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <exception>
#include <filesystem>
#include <map>
#include <memory>
#include <numbers>
#include <random>
#include <thread>

#include <Eigen/Geometry>
#include <opencv2/imgcodecs.hpp>

#include "poseservo/core/config.hpp"
#include "poseservo/core/error.hpp"
#include "poseservo/core/ring_buffer.hpp"
#include "poseservo/dataset/bop.hpp"
#include "poseservo/geometry/primitives.hpp"
#include "poseservo/sim/mujoco_camera.hpp"

namespace poseservo {

namespace fs = std::filesystem;
using Vec3d = Eigen::Vector3d;

MotionProfile parseMotionProfile(const std::string& name) {
  for (auto p : {MotionProfile::slow, MotionProfile::shake, MotionProfile::fast, MotionProfile::occluder,
                 MotionProfile::leave})
    if (motionProfileName(p) == name) return p;
  throw InvalidArgument("unknown motion profile '" + name +
                        "' (expected slow, shake, fast, occluder or leave)");
}

std::string motionProfileName(MotionProfile p) {
  switch (p) {
    case MotionProfile::slow:
      return "slow";
    case MotionProfile::shake:
      return "shake";
    case MotionProfile::fast:
      return "fast";
    case MotionProfile::occluder:
      return "occluder";
    case MotionProfile::leave:
      return "leave";
  }
  return "?";
}

void readConfig(ConfigMap& map, SyntheticSequenceConfig& c) {
  map.field("objects", c.objects)
      .field("distractors", c.distractors)
      .field("mesh_unit", c.mesh_unit)
      .field("motion", c.motion)
      .field("frames", c.frames)
      .field("fps", c.fps)
      .field("seed", c.seed)
      .field("scene_id", c.scene_id)
      .field("split", c.split)
      .field("camera", c.camera)
      .field("distance", c.distance)
      .field("motion_blur", c.motion_blur)
      .field("threads", c.threads)
      .field("render", c.render)
      .field("color_sensor", c.color_sensor)
      .field("depth_sensor", c.depth_sensor)
      .field("depth_scale", c.depth_scale)
      .field("renderer", c.renderer);
  try {
    parseMotionProfile(c.motion);
  } catch (const InvalidArgument& e) {
    map.fail("motion", e.what());
  }
  if (c.renderer != "own" && c.renderer != "mujoco")
    map.fail("renderer", "unknown renderer '" + c.renderer + "' (known: own, mujoco)");
}

namespace {

// splitmix64: independent, reproducible seeds for each frame and noise stream.
std::uint64_t mixSeed(std::uint64_t a, std::uint64_t b, std::uint64_t c) {
  std::uint64_t z = a * 0x9E3779B97F4A7C15ull + b * 0xBF58476D1CE4E5B9ull + c * 0x94D049BB133111EBull + 1;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

double uniform01(std::uint64_t seed) {
  return double(mixSeed(seed, 7, 11) >> 11) * (1.0 / 9007199254740992.0);
}

// Camera at `eye` looking at `target`, world z up: optical x right, y down, z forward.
SE3d lookAt(const Vec3d& eye, const Vec3d& target) {
  const Vec3d z = (target - eye).normalized();
  Vec3d x = z.cross(Vec3d::UnitZ());
  if (x.norm() < 1e-6) x = z.cross(Vec3d::UnitY());
  x.normalize();
  const Vec3d y = z.cross(x);
  Eigen::Matrix3d R;
  R << x, y, z;
  return SE3d(SO3d::fromMatrix(R), eye);
}

Vec3d orbitEye(const Vec3d& center, double radius, double azimuth, double elevation) {
  return center + radius * Vec3d(std::cos(elevation) * std::cos(azimuth),
                                 std::cos(elevation) * std::sin(azimuth), std::sin(elevation));
}

}  // namespace

SE3d SequenceMotion::cameraPose(double t) const {
  const std::uint64_t s = std::uint64_t(seed);
  const double phase = 2.0 * std::numbers::pi * uniform01(s);
  const Vec3d target = center_W + Vec3d(0, 0, 0.05);
  const double deg = std::numbers::pi / 180.0;
  auto slowPose = [&](double time) {
    const double az = phase + 0.25 * time;
    const double el = (35.0 + 6.0 * std::sin(0.3 * time)) * deg;
    return lookAt(orbitEye(center_W, distance, az, el), target);
  };
  switch (profile) {
    case MotionProfile::slow:
    case MotionProfile::occluder:
      return slowPose(t);
    case MotionProfile::shake: {
      // Sum of three sines per axis with seeded phases: smooth, hand-like tremor.
      Eigen::Matrix<double, 6, 1> xi = Eigen::Matrix<double, 6, 1>::Zero();
      const double freq[3] = {1.3, 2.9, 4.7};
      for (int axis = 0; axis < 6; ++axis)
        for (int k = 0; k < 3; ++k) {
          const double ph =
              2 * std::numbers::pi * uniform01(mixSeed(s, std::uint64_t(axis), std::uint64_t(k)));
          xi[axis] += std::sin(2 * std::numbers::pi * freq[k] * t + ph) / 3.0;
        }
      xi.head<3>() *= 0.004;
      xi.tail<3>() *= 0.8 * deg;
      return slowPose(t) * SE3d::exp(xi);
    }
    case MotionProfile::fast: {
      // Random viewpoints every 0.35 s, joined by smoothstep ramps: fast, jerky, large steps.
      const double period = 0.35;
      const int k = int(std::floor(t / period));
      auto waypoint = [&](int index) {
        double az = phase;
        for (int j = 1; j <= index; ++j) az += 1.8 * (uniform01(mixSeed(s, 100, std::uint64_t(j))) - 0.5);
        const double el = (20.0 + 40.0 * uniform01(mixSeed(s, 200, std::uint64_t(index)))) * deg;
        const double r = distance * (0.75 + 0.5 * uniform01(mixSeed(s, 300, std::uint64_t(index))));
        const Vec3d aim = target + 0.04 * Vec3d(uniform01(mixSeed(s, 400, std::uint64_t(index))) - 0.5,
                                                uniform01(mixSeed(s, 500, std::uint64_t(index))) - 0.5, 0.0);
        return std::tuple{az, el, r, aim};
      };
      const auto [az0, el0, r0, aim0] = waypoint(k);
      const auto [az1, el1, r1, aim1] = waypoint(k + 1);
      const double u = t / period - k, w = u * u * (3.0 - 2.0 * u);
      const double az = az0 + w * (az1 - az0), el = el0 + w * (el1 - el0), r = r0 + w * (r1 - r0);
      return lookAt(orbitEye(center_W, r, az, el), aim0 + w * (aim1 - aim0));
    }
    case MotionProfile::leave: {
      // The aim point swings sideways by 0.9 x distance: the objects leave the view and return.
      const double az = phase + 0.1 * t;
      const Vec3d eye = orbitEye(center_W, distance, az, 35.0 * deg);
      const Vec3d side = Vec3d(-std::sin(az), std::cos(az), 0.0);
      return lookAt(eye, target + 0.9 * distance * std::sin(2 * std::numbers::pi * t / 6.0) * side);
    }
  }
  return slowPose(t);
}

SE3d SequenceMotion::occluderPose(double t) const {
  // A bar crossing the view every 3 s, 45 % of the way from the camera to the objects.
  const double u = t / 3.0 - std::floor(t / 3.0);
  const double x = (-0.8 + 1.6 * u) * 0.45 * distance;
  return cameraPose(t) * SE3d::fromTranslation(Vec3d(x, 0.0, 0.45 * distance));
}

namespace {

// One rendered frame on its way from the render thread to the writer thread.
struct FrameJob {
  int index = 0;
  cv::Mat color, depth, normals, instances;
  std::vector<cv::Mat> masks_all;  // per annotated object, on the enlarged canvas
  std::vector<SE3d> X_C0C;         // per label: camera-frame motion during the exposure
  SE3d X_WC;
  std::vector<SE3d> X_CO;
};

void validateSequenceConfig(const SyntheticSequenceConfig& c) {
  require(!c.objects.empty(), "synthetic sequence: at least one object is needed");
  require(c.frames >= 1, "synthetic sequence: frames must be >= 1, got ", c.frames);
  require(c.fps > 0.0, "synthetic sequence: fps must be positive, got ", c.fps);
  require(c.distance > 0.05, "synthetic sequence: distance must be > 0.05 m, got ", c.distance);
  require(c.camera.width > 0 && c.camera.height > 0, "synthetic sequence: bad image size");
  require(c.renderer == "own" || c.renderer == "mujoco", "synthetic sequence: unknown renderer '", c.renderer,
          "' (known: own, mujoco)");
}

struct SequenceScene {
  RenderScene scene;
  std::vector<int> annotated;  // instance ids of the objects, in obj_id order
  int occluder = -1;
  std::unique_ptr<MujocoRenderer> mujoco;  // renders colour and depth when config.renderer == "mujoco"
};

// MuJoCo's renderer of every instance of the scene (in instance order) and of its table.
std::unique_ptr<MujocoRenderer> makeMujocoRenderer(const RenderScene& scene,
                                                   const PinholeCamera<double>& camera) {
  std::vector<const TriangleMesh*> meshes;
  for (int i = 0; i < scene.instanceCount(); ++i) {
    require(scene.instanceMesh(i) != nullptr, "synthetic sequence: MuJoCo renders meshes only");
    meshes.push_back(scene.instanceMesh(i));
  }
  return std::make_unique<MujocoRenderer>(camera, meshes, MujocoRendererConfig{},
                                          scene.backgroundPlane() ? &*scene.backgroundPlane() : nullptr);
}

// The rectangle of the table an object resting on it covers: its mesh bounds in x and y, turned
// by its yaw about the table's normal.
struct Footprint {
  Eigen::Vector2d centre, half;
  Eigen::Matrix2d axes;  // columns: the turned x and y axes
};

Footprint footprintOf(const Aabb& bounds, const Eigen::Vector2d& position, double yaw) {
  Footprint f;
  f.axes = Eigen::Rotation2Dd(yaw).toRotationMatrix();
  const Eigen::Vector2d min = bounds.min.head<2>().cast<double>(), max = bounds.max.head<2>().cast<double>();
  f.centre = position + f.axes * (0.5 * (min + max));
  f.half = 0.5 * (max - min);
  return f;
}

// Separating axes of two rectangles: they overlap (closer than `clearance`) unless one of their
// four edge directions separates them.
bool footprintsOverlap(const Footprint& a, const Footprint& b, double clearance) {
  const Eigen::Vector2d d = b.centre - a.centre;
  const auto radius = [](const Footprint& f, const Eigen::Vector2d& u) {
    return f.half.x() * std::abs(u.dot(f.axes.col(0))) + f.half.y() * std::abs(u.dot(f.axes.col(1)));
  };
  const Eigen::Vector2d edges[] = {a.axes.col(0), a.axes.col(1), b.axes.col(0), b.axes.col(1)};
  for (const Eigen::Vector2d& u : edges)
    if (std::abs(u.dot(d)) > radius(a, u) + radius(b, u) + clearance) return false;
  return true;
}

// Where an object (its mesh bounds) goes on the table: at `position` unless its footprint
// overlaps one of `placed` (objects must not pass through each other), else moved away from the
// table's centre 5 mm at a time until it is clear. No random draw is made, so a scene without
// overlaps is unchanged.
Eigen::Vector2d clearPosition(const Aabb& bounds, Eigen::Vector2d position, double yaw,
                              std::vector<Footprint>& placed) {
  constexpr double kClearance = 0.003, kStep = 0.005;
  const Eigen::Vector2d outwards =
      position.norm() > 1e-9 ? Eigen::Vector2d(position.normalized()) : Eigen::Vector2d::UnitX();
  for (int step = 0;; ++step) {
    const Footprint f = footprintOf(bounds, position, yaw);
    if (std::none_of(placed.begin(), placed.end(),
                     [&](const Footprint& other) { return footprintsOverlap(f, other, kClearance); })) {
      placed.push_back(f);
      return position;
    }
    require(step < 400, "synthetic sequence: no room on the table for object ", placed.size() + 1);
    position += kStep * outwards;
  }
}

// A textured table, the objects in a ring (their models written to <root>/models in mm),
// distractors around them (none overlapping another: clearPosition), and the bar of the
// occluder motion.
SequenceScene buildSequenceScene(const std::string& root, const SyntheticSequenceConfig& c,
                                 const SequenceMotion& motion) {
  MeshLoadOptions mesh_options;
  mesh_options.unit = parseLengthUnit(c.mesh_unit);
  mesh_options.max_texture_size = 2048;
  SequenceScene out;
  RenderScene& scene = out.scene;
  BackgroundPlane table;
  TextureConfig wood;
  wood.pattern = "wood";
  wood.base_color = {0.62, 0.47, 0.33};
  wood.cells = 48;
  wood.seed = c.seed;
  wood.size = 512;
  table.material.texture = makeTexture(wood);
  table.material.specular = 0.05f;
  table.tile_size = 0.8;
  scene.setBackgroundPlane(table);

  std::mt19937 place(std::uint32_t(mixSeed(std::uint64_t(c.seed), 1, 2)));
  auto uniform = [&](double lo, double hi) {
    return lo + (hi - lo) * double(place() >> 8) * (1.0 / 16777216.0);
  };
  std::vector<Footprint> placed;
  auto restOnTable = [&](const TriangleMesh& mesh, double x, double y, double yaw) {
    const Aabb box = meshBounds(mesh);
    const Eigen::Vector2d p = clearPosition(box, {x, y}, yaw, placed);
    return SE3d(SO3d::rotZ(yaw), Vec3d(p.x(), p.y(), -double(box.min.z())));
  };
  bop::ModelsInfo models_info;
  const int n = int(c.objects.size());
  // Up to five objects share a 12 cm ring; more get a wider one (about 15 cm of arc each), and
  // the distractors move out by as much.
  const double ring_radius = std::max(0.12, 0.024 * n);
  for (int k = 0; k < n; ++k) {
    auto mesh = std::make_shared<TriangleMesh>(loadObject(c.objects[std::size_t(k)], mesh_options));
    const double angle = 2 * std::numbers::pi * k / n + uniform(-0.3, 0.3);
    const double ring = n > 1 ? ring_radius : 0.0;
    out.annotated.push_back(scene.addInstance(
        scene.addMesh(mesh),
        restOnTable(*mesh, ring * std::cos(angle), ring * std::sin(angle), uniform(-3.1, 3.1))));
    char name[32];
    std::snprintf(name, sizeof name, "obj_%06d", k + 1);
    writePly((fs::path(root) / "models" / (std::string(name) + ".ply")).string(), *mesh,
             LengthUnit::millimeter, std::string(name) + ".png");
    bop::ModelInfo info;
    const Aabb box = meshBounds(*mesh);
    info.diameter = 1000.0 * meshDiameter(*mesh);
    info.min = 1000.0 * box.min.cast<double>();
    info.size = 1000.0 * box.size().cast<double>();
    models_info[k + 1] = info;
  }
  bop::writeModelsInfo((fs::path(root) / "models" / "models_info.json").string(), models_info);
  for (std::size_t k = 0; k < c.distractors.size(); ++k) {
    auto mesh = std::make_shared<TriangleMesh>(loadObject(c.distractors[k], mesh_options));
    const double angle = uniform(0, 2 * std::numbers::pi),
                 radius = uniform(0.22, 0.32) + (ring_radius - 0.12);
    scene.addInstance(scene.addMesh(mesh), restOnTable(*mesh, radius * std::cos(angle),
                                                       radius * std::sin(angle), uniform(-3.1, 3.1)));
  }
  if (motion.profile == MotionProfile::occluder) {
    auto bar = std::make_shared<TriangleMesh>(makeBox(Eigen::Vector3f(0.035f, 0.5f, 0.035f)));
    TextureConfig bar_texture;
    bar_texture.pattern = "checker";
    bar_texture.base_color = {0.9, 0.9, 0.9};
    bar_texture.size = 128;
    bar->material.texture = makeTexture(bar_texture);
    out.occluder = scene.addInstance(scene.addMesh(bar), motion.occluderPose(0.0));
  }
  return out;
}

// Renders frame i: clean images, each object's full silhouette on the enlarged canvas `wide`, the
// poses, and the camera-frame motion of each surface during the exposure (for the blur).
std::shared_ptr<FrameJob> renderFrame(int i, const SyntheticSequenceConfig& c, const SequenceMotion& motion,
                                      SequenceScene& s, const Renderer& renderer,
                                      const PinholeCamera<double>& camera,
                                      const PinholeCamera<double>& wide) {
  const double t = i / c.fps, shutter = c.color_sensor.shutter_fraction / c.fps;
  auto shared_job = std::make_shared<FrameJob>();
  FrameJob& job = *shared_job;
  job.index = i;
  job.X_WC = motion.cameraPose(t);
  if (s.occluder >= 0) s.scene.setPose(s.occluder, motion.occluderPose(t));
  s.scene.commit();
  RenderImages images;
  RenderRequest request{true, true, true, true};
  request.color = !s.mujoco;  // MuJoCo shades the colour image; the own renderer gives the labels
  renderer.render(s.scene, camera, job.X_WC, request, images);
  job.color = images.color, job.depth = images.depth, job.normals = images.normals,
  job.instances = images.instances;
  if (s.mujoco) {
    std::vector<SE3d> X_WO;
    for (int k = 0; k < s.scene.instanceCount(); ++k) X_WO.push_back(s.scene.pose(k));
    s.mujoco->render(job.X_WC, X_WO, job.color, job.depth);
  }
  const SE3d X_CW = job.X_WC.inverse();
  for (int id : s.annotated) {
    cv::Mat depth_all, mask_all;
    renderer.renderInstance(s.scene, id, wide, job.X_WC, depth_all, &mask_all);
    job.masks_all.push_back(mask_all);
    job.X_CO.push_back(X_CW * s.scene.pose(id));
  }
  // Where each surface was when the shutter opened: the world is static, the occluder moves.
  const SE3d X_C0W = motion.cameraPose(t - shutter).inverse();  // camera when the shutter opened
  const SE3d X_C0C = X_C0W * job.X_WC;
  job.X_C0C.assign(std::size_t(s.scene.instanceCount()) + 1, X_C0C);
  if (s.occluder >= 0)
    job.X_C0C[std::size_t(s.occluder) + 1] =
        X_C0W * motion.occluderPose(t - shutter) * motion.occluderPose(t).inverse() * job.X_WC;
  return shared_job;
}

// The writer thread's side: sensor models, PNGs, and the scene's JSON tables (owned until the end).
struct FrameWriter {
  const SyntheticSequenceConfig& c;
  const bop::ScenePaths& paths;
  const PinholeCamera<double>& camera;
  const std::vector<int>& annotated;
  int margin;
  bop::SceneCamera scene_camera;
  bop::SceneGt scene_gt;
  bop::SceneGtInfo scene_gt_info;
  double visib_sum = 0.0;
  int written = 0;

  void write(const FrameJob& job) {
    static const std::vector<int> png_fast{cv::IMWRITE_PNG_COMPRESSION, 1};
    const std::uint64_t s = std::uint64_t(c.seed);
    cv::Mat color = job.color;
    if (c.motion_blur && c.color_sensor.blur_samples > 1)
      color = motionBlur(job.color, imageMotion(job.depth, job.instances, camera, job.X_C0C),
                         c.color_sensor.blur_samples);
    applyColorSensor(color, c.color_sensor, mixSeed(s, std::uint64_t(job.index), 1));
    cv::Mat depth = job.depth.clone();
    applyDepthSensor(depth, job.normals, camera, c.depth_sensor, mixSeed(s, std::uint64_t(job.index), 2));
    if (!cv::imwrite(paths.rgb(job.index), color, png_fast))
      throw InputError({paths.rgb(job.index), -1, {}}, "cannot write image");
    bop::writeDepthPng(paths.depth(job.index), depth, c.depth_scale);
    bop::CameraEntry cam;
    cam.K = camera.K();
    cam.depth_scale = c.depth_scale;
    const SE3d X_CW = job.X_WC.inverse();
    cam.R_w2c = X_CW.rotationMatrix();
    cam.t_w2c = 1000.0 * X_CW.translation();
    scene_camera[job.index] = cam;
    for (std::size_t k = 0; k < annotated.size(); ++k) {
      const cv::Mat mask = job.masks_all[k](cv::Rect(margin, margin, c.camera.width, c.camera.height));
      // The image and the enlarged silhouette canvas are two renders, which can differ by a pixel
      // along an edge: a visible pixel must lie in the full silhouette (visib_fract <= 1).
      const cv::Mat visib = (job.instances == (annotated[k] + 1)) & mask;
      const bop::GtInfoEntry info = bop::computeGtInfo(job.masks_all[k], margin, visib, depth);
      scene_gt[job.index].push_back(bop::GtEntry::fromPose(int(k) + 1, job.X_CO[k]));
      scene_gt_info[job.index].push_back(info);
      visib_sum += info.visib_fract;
      if (!cv::imwrite(paths.mask(job.index, int(k)), mask, png_fast) ||
          !cv::imwrite(paths.maskVisib(job.index, int(k)), visib, png_fast))
        throw InputError({paths.mask(job.index, int(k)), -1, {}}, "cannot write mask");
    }
    ++written;
  }

  void writeTables(const std::string& root) const {
    bop::writeSceneCamera(paths.sceneCamera(), scene_camera);
    bop::writeSceneGt(paths.sceneGt(), scene_gt);
    bop::writeSceneGtInfo(paths.sceneGtInfo(), scene_gt_info);
    bop::writeTargets((fs::path(root) / "test_targets_bop19.json").string(),
                      bop::targetsFromGt(c.scene_id, scene_gt, scene_gt_info));
    bop::writeCameraInfo((fs::path(root) / "camera.json").string(), bop::CameraInfo{c.camera, c.depth_scale});
  }
};

}  // namespace

SequenceSummary writeSyntheticSequence(const std::string& root, const SyntheticSequenceConfig& c,
                                       const ProgressCallback& progress, const StopCallback& stop) {
  validateSequenceConfig(c);
  const auto start = std::chrono::steady_clock::now();
  const MotionProfile profile = parseMotionProfile(c.motion);
  const PinholeCamera<double> camera(c.camera);
  require(!camera.hasDistortion(),
          "synthetic sequence: BOP cameras have no distortion; set camera.distortion to 0");
  const bop::ScenePaths paths = bop::scenePaths(root, c.split, c.scene_id);
  for (const char* sub : {"rgb", "depth", "mask", "mask_visib"})
    fs::create_directories(fs::path(paths.dir) / sub);
  fs::create_directories(fs::path(root) / "models");
  const SequenceMotion motion{profile, Vec3d::Zero(), c.distance, c.seed};
  SequenceScene scene = buildSequenceScene(root, c, motion);
  if (c.renderer == "mujoco") scene.mujoco = makeMujocoRenderer(scene.scene, camera);
  RenderSettings settings = c.render;
  settings.threads = std::max(1, c.threads);
  const Renderer renderer(settings);
  // Full silhouettes are drawn on a canvas enlarged by `margin` on each side, so that the
  // visible fraction of an object partly outside the image is right (BOP counts those pixels).
  const int margin = std::max(c.camera.width, c.camera.height) / 2;
  const PinholeCamera<double> wide =
      PinholeCamera<double>::fromK((Eigen::Matrix3d() << camera.fx(), 0, camera.cx() + margin, 0, camera.fy(),
                                    camera.cy() + margin, 0, 0, 1)
                                       .finished(),
                                   c.camera.width + 2 * margin, c.camera.height + 2 * margin);

  // The writer thread post-processes and writes; the caller's thread renders.
  // Jobs travel as shared_ptr: cv::Mat is not nothrow-movable, and a rejected push keeps our copy.
  SpscRingBuffer<std::shared_ptr<const FrameJob>> queue(4);
  std::atomic<bool> rendering_done{false};
  std::exception_ptr writer_error;
  std::atomic<bool> writer_failed{false};  // set after writer_error, read by this thread
  FrameWriter out{c, paths, camera, scene.annotated, margin, {}, {}, {}, 0.0, 0};
  std::thread writer([&]() {
    try {
      std::shared_ptr<const FrameJob> next;
      while (true) {
        if (!queue.pop(next)) {
          if (rendering_done.load(std::memory_order_acquire) && queue.emptyApprox()) break;
          std::this_thread::sleep_for(std::chrono::microseconds(200));
          continue;
        }
        out.write(*next);
        if (progress) progress(out.written, c.frames);
      }
    } catch (...) {
      writer_error = std::current_exception();
      writer_failed.store(true, std::memory_order_release);
    }
  });
  bool stopped = false;
  try {
    for (int i = 0; i < c.frames && !writer_failed.load(std::memory_order_acquire); ++i) {
      if (stop && stop()) {
        stopped = true;
        break;
      }
      std::shared_ptr<const FrameJob> job = renderFrame(i, c, motion, scene, renderer, camera, wide);
      while (queue.push(job) == PushResult::full && !writer_failed.load(std::memory_order_acquire))
        std::this_thread::sleep_for(std::chrono::microseconds(200));
    }
  } catch (...) {
    rendering_done.store(true, std::memory_order_release);
    writer.join();
    throw;
  }
  rendering_done.store(true, std::memory_order_release);
  writer.join();
  if (writer_error) std::rethrow_exception(writer_error);
  out.writeTables(root);

  SequenceSummary summary;
  summary.scene_dir = paths.dir;
  summary.frames = out.written;
  summary.stopped = stopped;
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  summary.mean_visib_fract =
      out.visib_sum / double(std::max<std::size_t>(1, std::size_t(out.written) * scene.annotated.size()));
  return summary;
}

}  // namespace poseservo
