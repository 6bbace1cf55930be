// Synthetic BOP sequences: files read back consistently (poses, masks, statistics), the output is
// deterministic in the seed, and each motion profile moves the way it promises.
#include <cmath>
#include <filesystem>
#include <fstream>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "poseservo/core/config.hpp"
#include "poseservo/dataset/bop.hpp"
#include "poseservo/sim/synthetic_sequence.hpp"
#include "support/data_fixtures.hpp"
#include "support/expect_error.hpp"

namespace poseservo {
namespace {

namespace fs = std::filesystem;

SyntheticSequenceConfig smallConfig() {
  SyntheticSequenceConfig c;
  c.objects = {"textured_box", "labelled_can"};
  c.distractors = {"ball"};
  c.frames = 8;
  c.camera.width = 160, c.camera.height = 120, c.camera.fx = c.camera.fy = 150, c.camera.cx = 79.5,
  c.camera.cy = 59.5;
  c.seed = 5;
  c.threads = 2;
  return c;
}

std::string bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  std::string data(static_cast<std::size_t>(std::max<std::streamoff>(0, in.tellg())), '\0');
  in.seekg(0);
  in.read(data.data(), std::streamsize(data.size()));
  return data;
}

TEST(SyntheticSequence, FilesAreConsistentBopData) {
  const auto root = test::scratchDir();
  const SyntheticSequenceConfig config = smallConfig();
  int calls = 0;
  const SequenceSummary summary = writeSyntheticSequence(root.string(), config, [&](int done, int total) {
    EXPECT_EQ(done, ++calls);
    EXPECT_EQ(total, config.frames);
  });
  EXPECT_EQ(summary.frames, config.frames);
  const auto paths = bop::scenePaths(root.string(), "test", 1);
  const auto cameras = bop::readSceneCamera(paths.sceneCamera());
  const auto gt = bop::readSceneGt(paths.sceneGt());
  const auto info = bop::readSceneGtInfo(paths.sceneGtInfo());
  const auto models = bop::readModelsInfo((root / "models" / "models_info.json").string());
  ASSERT_EQ(cameras.size(), 8u);
  ASSERT_EQ(gt.size(), 8u);
  ASSERT_EQ(models.size(), 2u);
  EXPECT_NEAR(models.at(1).diameter, 1000.0 * std::sqrt(0.16 * 0.16 + 0.06 * 0.06 + 0.22 * 0.22), 0.01);
  EXPECT_TRUE(fs::exists(root / "models" / "obj_000001.ply"));
  const bop::CameraInfo camera_info = bop::readCameraInfo((root / "camera.json").string());
  EXPECT_EQ(camera_info.intrinsics.width, 160);
  // The objects do not move: X_WO = X_WC X_CO is the same in every frame.
  for (int obj = 0; obj < 2; ++obj) {
    const SE3d X_WO0 = cameras.at(0).X_CW()->inverse() * gt.at(0)[std::size_t(obj)].X_CO();
    for (const auto& [im, entries] : gt) {
      EXPECT_EQ(entries[std::size_t(obj)].obj_id, obj + 1);
      const SE3d X_WO = cameras.at(im).X_CW()->inverse() * entries[std::size_t(obj)].X_CO();
      EXPECT_TRUE(X_WO.isApprox(X_WO0, 1e-9)) << "image " << im;
    }
  }
  // Masks agree with the statistics; depth is zero where no surface was rendered... or dropped.
  for (const auto& [im, entries] : info) {
    for (std::size_t k = 0; k < entries.size(); ++k) {
      const cv::Mat visib = cv::imread(paths.maskVisib(im, int(k)), cv::IMREAD_GRAYSCALE);
      const cv::Mat mask = cv::imread(paths.mask(im, int(k)), cv::IMREAD_GRAYSCALE);
      ASSERT_FALSE(visib.empty());
      EXPECT_EQ(cv::countNonZero(visib), entries[k].px_count_visib);
      EXPECT_LE(cv::countNonZero(mask), entries[k].px_count_all);
      EXPECT_EQ(cv::countNonZero(visib & ~mask), 0);  // visible pixels are part of the full silhouette
      EXPECT_GT(entries[k].visib_fract, 0.0);
    }
    const cv::Mat depth = bop::readDepthPng(paths.depth(im), cameras.at(im).depth_scale);
    EXPECT_GT(cv::countNonZero(depth), depth.total() / 2);  // the table fills most of the view
  }
  const auto targets = bop::readTargets((root / "test_targets_bop19.json").string());
  EXPECT_FALSE(targets.empty());
  for (const auto& t : targets) EXPECT_EQ(t.scene_id, 1);
}

// Ten objects on the table (the ring is crowded: boxes 16 x 22 cm on 15 cm of arc each) stand
// apart: no point of one object's footprint lies inside another's, checked on a 2 mm grid in the
// table frame from the written ground truth (X_WO = X_WC X_CO) and the models' bounds.
TEST(SyntheticSequence, ObjectsOnACrowdedTableDoNotPassThroughEachOther) {
  const auto root = test::scratchDir();
  SyntheticSequenceConfig config = smallConfig();
  config.objects.clear();
  for (int k = 0; k < 10; ++k)
    config.objects.push_back(k % 3 == 0 ? "textured_box" : k % 3 == 1 ? "labelled_can" : "bottle");
  config.distractors = {"checker_block", "ball"};
  config.frames = 1;
  config.seed = 22;
  writeSyntheticSequence(root.string(), config);
  const auto paths = bop::scenePaths(root.string(), "test", 1);
  const auto cameras = bop::readSceneCamera(paths.sceneCamera());
  const auto gt = bop::readSceneGt(paths.sceneGt());
  const auto models = bop::readModelsInfo((root / "models" / "models_info.json").string());
  ASSERT_EQ(gt.at(0).size(), 10u);
  struct Placed {
    SE3d X_WO;
    Eigen::Vector3d min, max;  // model bounds, m
  };
  std::vector<Placed> placed;
  for (const auto& e : gt.at(0)) {
    const bop::ModelInfo& m = models.at(e.obj_id);
    placed.push_back({cameras.at(0).X_CW()->inverse() * e.X_CO(), m.min / 1000, (m.min + m.size) / 1000});
    EXPECT_GT(placed.back().X_WO.rotationMatrix()(2, 2), 1 - 1e-9);  // upright on the table
  }
  int inside = 0;
  for (std::size_t a = 0; a < placed.size(); ++a)
    for (std::size_t b = 0; b < placed.size(); ++b) {
      if (a == b) continue;
      const SE3d X_BA = placed[b].X_WO.inverse() * placed[a].X_WO;
      for (double x = placed[a].min.x(); x <= placed[a].max.x(); x += 0.002)
        for (double y = placed[a].min.y(); y <= placed[a].max.y(); y += 0.002) {
          const Eigen::Vector3d p_B = X_BA * Eigen::Vector3d(x, y, 0);
          inside += int(p_B.x() > placed[b].min.x() && p_B.x() < placed[b].max.x() &&
                        p_B.y() > placed[b].min.y() && p_B.y() < placed[b].max.y());
        }
    }
  EXPECT_EQ(inside, 0);
}

TEST(SyntheticSequence, SameSeedSameFiles) {
  const auto a = test::scratchDir() / "a", b = a.parent_path() / "b", c = a.parent_path() / "c";
  SyntheticSequenceConfig config = smallConfig();
  config.frames = 3;
  config.motion = "shake";
  writeSyntheticSequence(a.string(), config);
  writeSyntheticSequence(b.string(), config);
  config.seed = 6;
  writeSyntheticSequence(c.string(), config);
  const auto pa = bop::scenePaths(a.string(), "test", 1), pb = bop::scenePaths(b.string(), "test", 1),
             pc = bop::scenePaths(c.string(), "test", 1);
  for (int im = 0; im < 3; ++im) {
    EXPECT_EQ(bytes(pa.rgb(im)), bytes(pb.rgb(im))) << im;
    EXPECT_EQ(bytes(pa.depth(im)), bytes(pb.depth(im))) << im;
    EXPECT_NE(bytes(pa.rgb(im)), bytes(pc.rgb(im))) << im;
  }
  EXPECT_EQ(bytes(pa.sceneGt()), bytes(pb.sceneGt()));
}

// Rotation (deg) and translation (m) between consecutive frames at 30 fps over 10 s.
std::pair<double, double> maxInterFrameMotion(const SequenceMotion& motion) {
  double rot = 0.0, trans = 0.0;
  for (int i = 1; i < 300; ++i) {
    const SE3d step = motion.cameraPose((i - 1) / 30.0).inverse() * motion.cameraPose(i / 30.0);
    rot = std::max(rot, step.rotation().log().norm() * 180.0 / M_PI);
    trans = std::max(trans, step.translation().norm());
  }
  return {rot, trans};
}

TEST(SequenceMotion, ProfilesMoveAsPromised) {
  const SequenceMotion slow{MotionProfile::slow, Eigen::Vector3d::Zero(), 0.6, 1};
  const SequenceMotion fast{MotionProfile::fast, Eigen::Vector3d::Zero(), 0.6, 1};
  const SequenceMotion shake{MotionProfile::shake, Eigen::Vector3d::Zero(), 0.6, 1};
  const auto [slow_rot, slow_trans] = maxInterFrameMotion(slow);
  const auto [fast_rot, fast_trans] = maxInterFrameMotion(fast);
  EXPECT_LT(slow_rot, 1.0);  // YCB-Video-like: under a degree per frame
  EXPECT_LT(slow_trans, 0.01);
  EXPECT_GT(fast_rot, 4.0);  // jerky: several degrees and centimetres per frame
  EXPECT_GT(fast_trans, 0.03);
  // Shake stays within millimetres and a degree of the slow orbit but adds high-frequency motion.
  double max_dev = 0.0;
  for (int i = 0; i < 300; ++i) {
    const SE3d d = slow.cameraPose(i / 30.0).inverse() * shake.cameraPose(i / 30.0);
    max_dev = std::max(max_dev, d.translation().norm());
    EXPECT_LT(d.rotation().log().norm(), 1.5 * M_PI / 180.0);
  }
  EXPECT_GT(max_dev, 0.002);
  EXPECT_LT(max_dev, 0.008);

  // Leave: the objects' centre is in the image at t = 0 and out of it at the far swings.
  CameraIntrinsics k;
  const PinholeCamera<double> camera(k);
  const SequenceMotion leave{MotionProfile::leave, Eigen::Vector3d::Zero(), 0.6, 1};
  auto centreInView = [&](double t) {
    const Eigen::Vector3d p_C = leave.cameraPose(t).inverse() * Eigen::Vector3d(0, 0, 0.05);
    return p_C.z() > 0 && camera.isInImage(camera.project(p_C));
  };
  EXPECT_TRUE(centreInView(0.0));
  EXPECT_FALSE(centreInView(1.5));
  EXPECT_FALSE(centreInView(4.5));
  EXPECT_TRUE(centreInView(3.0));
  // Occluder: between the camera and the objects, crossing the optical axis.
  const SequenceMotion occluder{MotionProfile::occluder, Eigen::Vector3d::Zero(), 0.6, 1};
  const SE3d X_CK = occluder.cameraPose(1.5).inverse() * occluder.occluderPose(1.5);
  EXPECT_NEAR(X_CK.translation().z(), 0.27, 1e-9);
  EXPECT_NEAR(X_CK.translation().x(), 0.0, 1e-9);
}

TEST(SyntheticSequence, BadConfigIsReported) {
  const std::string message = test::inputErrorOf(
      [] { loadConfigFromString<SyntheticSequenceConfig>("frames: 10\nmotion: wobbly\n", "synth.yaml"); });
  EXPECT_NE(message.find("synth.yaml:2"), std::string::npos) << message;
  SyntheticSequenceConfig config = smallConfig();
  config.objects = {"no_such_object"};
  EXPECT_THROW(writeSyntheticSequence((test::scratchDir() / "x").string(), config), InputError);
}

}  // namespace
}  // namespace poseservo
