// The recorded and video camera sources: a BOP scene written by the synthetic-sequence writer is
// played back with its images, stamps i / fps and ground truth; a video file is read back frame
// by frame with stamps from its position; wrong sizes and missing inputs are errors naming them.
#include <chrono>
#include <filesystem>

#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "poseservo/runtime/recorded_camera.hpp"
#include "poseservo/runtime/video_camera.hpp"
#include "poseservo/sim/synthetic_sequence.hpp"
#include "support/data_fixtures.hpp"
#include "support/expect_error.hpp"

namespace poseservo {
namespace {

TEST(BopSceneCamera, PlaysTheSceneWithStampsAndGroundTruth) {
  const auto root = test::scratchDir();
  SyntheticSequenceConfig synth;
  synth.frames = 4;
  synth.camera.width = 160, synth.camera.height = 120, synth.camera.fx = synth.camera.fy = 150;
  synth.camera.cx = 79.5, synth.camera.cy = 59.5;
  writeSyntheticSequence(root.string(), synth);
  BopSceneCameraConfig config;
  config.dataset = root.string(), config.fps = 20, config.speed = 0, config.start_time = 2.0;
  BopSceneCamera camera(config);
  EXPECT_EQ(camera.imageCount(), 4u);
  EXPECT_EQ(camera.intrinsics().width, 160);
  CameraFrame frame;
  for (int i = 0; i < 4; ++i) {
    ASSERT_TRUE(camera.next(frame)) << i;
    EXPECT_DOUBLE_EQ(frame.rgbd->time, 2.0 + i / 20.0);
    EXPECT_EQ(frame.rgbd->color.cols, 160);
    EXPECT_EQ(frame.rgbd->depth.type(), CV_32F);
    ASSERT_EQ(frame.ground_truth.size(), 1u);
    EXPECT_EQ(frame.ground_truth[0].obj_id, 1);
    EXPECT_GT(frame.ground_truth[0].X_CO.translation().z(), 0.1);
  }
  EXPECT_FALSE(camera.next(frame));  // the end of the scene
  // Paced at real time: four frames at 20 Hz take ~0.15 s; stop() ends it.
  config.speed = 1.0, config.depth = false;
  BopSceneCamera paced(config);
  const auto t0 = std::chrono::steady_clock::now();
  for (int i = 0; i < 4; ++i) ASSERT_TRUE(paced.next(frame));
  EXPECT_GE(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 0.14);
  EXPECT_TRUE(frame.rgbd->depth.empty());
  paced.stop();
  EXPECT_FALSE(paced.next(frame));
  config.scene_id = 7;
  const std::string message = test::inputErrorOf([&] { BopSceneCamera missing(config); });
  EXPECT_NE(message.find("000007"), std::string::npos) << message;
}

TEST(VideoCaptureCamera, ReadsAVideoFileWithItsStampsAndChecksTheSize) {
  const auto dir = test::scratchDir();
  const std::string path = (dir / "clip.avi").string();
  {
    cv::VideoWriter writer(path, cv::CAP_OPENCV_MJPEG, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 25.0,
                           cv::Size(64, 48));
    ASSERT_TRUE(writer.isOpened());
    for (int i = 0; i < 5; ++i) writer.write(cv::Mat(48, 64, CV_8UC3, cv::Scalar(40 * i, 100, 200)));
  }
  VideoCaptureCameraConfig config;
  config.file = path, config.pace_file = false, config.clock_offset = 1.0;
  config.backend = cv::CAP_OPENCV_MJPEG;  // OpenCV's own reader: no GStreamer state left at exit
  config.intrinsics.width = 64, config.intrinsics.height = 48,
  config.intrinsics.fx = config.intrinsics.fy = 60;
  VideoCaptureCamera camera(config);
  EXPECT_FALSE(camera.hasDepth());
  CameraFrame frame;
  int frames = 0;
  while (camera.next(frame)) {
    EXPECT_NEAR(frame.rgbd->time, 1.0 + frames / 25.0, 1e-9);
    EXPECT_EQ(frame.rgbd->color.cols, 64);
    ++frames;
  }
  EXPECT_EQ(frames, 5);
  config.intrinsics.width = 640;
  VideoCaptureCamera wrong(config);
  const std::string message = test::inputErrorOf([&] { wrong.next(frame); });
  EXPECT_NE(message.find("64x48"), std::string::npos) << message;
  config.file = (dir / "absent.avi").string();
  EXPECT_NE(test::inputErrorOf([&] { VideoCaptureCamera absent(config); }).find("absent.avi"),
            std::string::npos);
}

}  // namespace
}  // namespace poseservo
