// The apps' Motion-JPEG AVI writer: the RIFF structure adds up, the header counts the frames, and
// every indexed chunk decodes back to the frame that was added.
#include <cstring>
#include <fstream>
#include <iterator>

#include <opencv2/imgcodecs.hpp>

#include "mjpeg_avi.hpp"
#include "poseservo/core/error.hpp"
#include "support/data_fixtures.hpp"

namespace poseservo {
namespace {

std::uint32_t u32At(const std::vector<char>& b, std::size_t at) {
  std::uint32_t v = 0;
  std::memcpy(&v, b.data() + at, 4);
  return v;
}

TEST(MjpegAvi, StructureAddsUpAndFramesDecode) {
  const auto path = (test::scratchDir() / "video.avi").string();
  apps::MjpegAviWriter video(path, 64, 48, 30.0);
  for (int k = 0; k < 5; ++k) video.add(cv::Mat(48, 64, CV_8UC3, cv::Scalar(40 * k, 255 - 40 * k, 128)));
  video.close();
  std::ifstream in(path, std::ios::binary);
  const std::vector<char> b((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  ASSERT_GT(b.size(), 200u);
  EXPECT_EQ(std::string(b.data(), 4), "RIFF");
  EXPECT_EQ(u32At(b, 4), b.size() - 8);
  EXPECT_EQ(std::string(b.data() + 8, 4), "AVI ");
  // avih: microseconds per frame, total frames, width, height.
  const std::size_t avih = 12 + 12;
  EXPECT_EQ(std::string(b.data() + avih, 4), "avih");
  EXPECT_EQ(u32At(b, avih + 8), 33333u);
  EXPECT_EQ(u32At(b, avih + 8 + 16), 5u);
  EXPECT_EQ(u32At(b, avih + 8 + 32), 64u);
  EXPECT_EQ(u32At(b, avih + 8 + 36), 48u);
  // The index points at each frame chunk of the movi list; each decodes to its colour.
  std::size_t movi = 0;
  for (std::size_t i = 0; i + 4 < b.size(); ++i)
    if (std::memcmp(b.data() + i, "movi", 4) == 0) {
      movi = i;
      break;
    }
  ASSERT_GT(movi, 0u);
  const std::size_t idx1 = movi - 8 + 8 + u32At(b, movi - 4);
  ASSERT_EQ(std::string(b.data() + idx1, 4), "idx1");
  ASSERT_EQ(u32At(b, idx1 + 4), 5u * 16u);
  for (int k = 0; k < 5; ++k) {
    const std::size_t entry = idx1 + 8 + 16 * std::size_t(k);
    EXPECT_EQ(std::string(b.data() + entry, 4), "00dc");
    const std::size_t chunk = movi + u32At(b, entry + 8);
    ASSERT_EQ(std::string(b.data() + chunk, 4), "00dc");
    const std::uint32_t size = u32At(b, entry + 12);
    EXPECT_EQ(u32At(b, chunk + 4), size);
    const cv::Mat frame = cv::imdecode(
        cv::Mat(1, int(size), CV_8UC1, const_cast<char*>(b.data() + chunk + 8)), cv::IMREAD_COLOR);
    ASSERT_EQ(frame.cols, 64);
    EXPECT_NEAR(frame.at<cv::Vec3b>(20, 30)[0], 40 * k, 3);
    EXPECT_NEAR(frame.at<cv::Vec3b>(20, 30)[1], 255 - 40 * k, 3);
  }
  EXPECT_THROW(video.add(cv::Mat(10, 10, CV_8UC3)), InvalidArgument);
}

}  // namespace
}  // namespace poseservo
