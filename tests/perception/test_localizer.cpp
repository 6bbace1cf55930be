// Replay localizer: answers that depend only on the frame, miss and error statistics, and the
// recorded CosyPose errors of ../shared/data/ycbv_keyframe_poses (skipped when absent), with
// malformed pose files reported by file and line.
#include <algorithm>
#include <fstream>

#include "poseservo/core/error.hpp"
#include "poseservo/perception/localizer.hpp"
#include "support/data_fixtures.hpp"
#include "support/expect_error.hpp"

namespace poseservo {
namespace {

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

TEST(ReplayLocalizer, AnswersDependOnlyOnTheFrameAndMissAsOftenAsRecorded) {
  ReplayLocalizer localizer(gaussianErrors(0.02, 0.005, 0.3, 2000, 9));
  for (std::uint64_t k = 0; k < 2000; ++k)
    localizer.setGroundTruth(k, {{5, SE3d::fromTranslation({0, 0, 1}), 1}});
  const auto late = localizer.answer(1234);
  for (std::uint64_t k = 0; k < 100; ++k) localizer.answer(k);
  const auto again = localizer.answer(1234);
  ASSERT_EQ(late.size(), again.size());
  if (!late.empty()) {
    EXPECT_EQ(late[0].X_CO.matrix(), again[0].X_CO.matrix());
  }
  int found = 0;
  std::vector<double> t_err;
  for (std::uint64_t k = 0; k < 2000; ++k)
    for (const Detection& d : localizer.answer(k)) {
      ++found;
      EXPECT_EQ(d.obj_id, 5);
      t_err.push_back((d.X_CO.translation() - Eigen::Vector3d(0, 0, 1)).norm());
    }
  EXPECT_NEAR(1.0 - found / 2000.0, 0.3, 0.04);
  // |N(0, s^2 I3)| has median 1.538 s.
  EXPECT_NEAR(median(t_err), 1.538 * 0.005, 0.0006);
  EXPECT_TRUE(localizer.answer(999999).empty());  // a frame without ground truth
}

TEST(ReplayLocalizer, RecordedCosyPoseErrorsHaveThePublishedSize) {
  const auto dir = test::sharedData("ycbv_keyframe_poses");
  if (!dir) GTEST_SKIP() << "../shared/data/ycbv_keyframe_poses is not there";
  const PoseErrorSamples all = readKeyframeErrors(dir->string(), true);
  std::vector<double> t_err;
  for (const SE3d& e : all.errors) t_err.push_back(e.translation().norm());
  // Its README: translation error median 7.1 mm, 1.5 % misses (204 of 14,025 lines).
  EXPECT_NEAR(median(t_err), 0.0071, 0.0005);
  EXPECT_NEAR(all.miss_rate, 204.0 / 14025.0, 0.002);
  const PoseErrorSamples asymmetric = readKeyframeErrors(dir->string());
  EXPECT_LT(asymmetric.errors.size(), all.errors.size());
}

TEST(ReplayLocalizer, MalformedPoseFilesNameTheFileAndLine) {
  const auto dir = test::scratchDir();
  std::filesystem::create_directories(dir / "ground_truth");
  std::filesystem::create_directories(dir / "cosypose");
  std::ofstream(dir / "ground_truth" / "0048_005_tomato_soup_can.txt")
      << "1 0 0 0 0 0 0.5\n1 0 0 0 0 0 0.6\n";
  std::ofstream(dir / "cosypose" / "0048_005_tomato_soup_can.txt") << "1 0 0 0 0 0 0.5\n1 0 0 zero 0 0 0.6\n";
  const std::string message = test::inputErrorOf([&] { readKeyframeErrors(dir.string()); });
  EXPECT_NE(message.find("cosypose/0048_005_tomato_soup_can.txt:2"), std::string::npos) << message;
  EXPECT_THROW(readKeyframeErrors((dir / "missing").string()), InputError);
  EXPECT_THROW(ReplayLocalizer(PoseErrorSamples{}), InvalidArgument);
}

}  // namespace
}  // namespace poseservo
