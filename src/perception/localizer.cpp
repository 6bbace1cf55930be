#include "poseservo/perception/localizer.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>
#include <thread>

#include "poseservo/core/config.hpp"
#include "poseservo/core/data_path.hpp"
#include "poseservo/core/error.hpp"

namespace poseservo {

namespace {

// One `qw qx qy qz tx ty tz` line; nullopt for a line of zeros (nothing found).
std::optional<SE3d> readPoseLine(const std::string& line, const std::string& path, int line_number) {
  std::istringstream in(line);
  double v[7];
  for (double& x : v)
    if (!(in >> x) || !std::isfinite(x))
      throw InputError({path, line_number, {}}, "expected 7 finite numbers: qw qx qy qz tx ty tz");
  if (std::all_of(v, v + 7, [](double x) { return x == 0.0; })) return std::nullopt;
  const Eigen::Quaterniond q(v[0], v[1], v[2], v[3]);
  if (std::abs(q.norm() - 1.0) > 1e-3)
    throw InputError({path, line_number, {}}, detail::concat("quaternion norm ", q.norm(), " is not 1"));
  return SE3d::fromQuaternion(q.normalized(), Eigen::Vector3d(v[4], v[5], v[6]));
}

std::vector<std::optional<SE3d>> readPoseFile(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError({path, -1, {}}, "cannot read");
  std::vector<std::optional<SE3d>> poses;
  std::string line;
  for (int n = 1; std::getline(in, line); ++n)
    if (line.find_first_not_of(" \t\r") != std::string::npos) poses.push_back(readPoseLine(line, path, n));
  return poses;
}

}  // namespace

PoseErrorSamples readKeyframeErrors(const std::string& dir, bool keep_symmetric) {
  namespace fs = std::filesystem;
  const fs::path gt_dir = fs::path(dir) / "ground_truth", est_dir = fs::path(dir) / "cosypose";
  if (!fs::is_directory(gt_dir) || !fs::is_directory(est_dir))
    throw InputError({dir, -1, {}}, "expected the folders ground_truth/ and cosypose/");
  const int symmetric[] = {1, 13, 16, 18, 19, 20, 21};
  std::vector<fs::path> files;
  for (const auto& entry : fs::directory_iterator(gt_dir))
    if (entry.path().extension() == ".txt") files.push_back(entry.path().filename());
  std::sort(files.begin(), files.end());
  PoseErrorSamples samples;
  samples.source = dir;
  long lines = 0, misses = 0;
  for (const auto& name : files) {
    // SCENE_OBJECT.txt, OBJECT = "002_master_chef_can": its leading number is the YCB-V object id.
    const std::string stem = name.stem().string();
    const auto underscore = stem.find('_');
    const int obj_id = underscore == std::string::npos ? 0 : std::atoi(stem.c_str() + underscore + 1);
    if (!keep_symmetric &&
        std::find(std::begin(symmetric), std::end(symmetric), obj_id) != std::end(symmetric))
      continue;
    const auto gt = readPoseFile((gt_dir / name).string());
    const auto est = readPoseFile((est_dir / name).string());
    if (gt.size() != est.size())
      throw InputError({(est_dir / name).string(), -1, {}},
                       detail::concat(est.size(), " poses but the ground truth has ", gt.size()));
    for (std::size_t i = 0; i < gt.size(); ++i) {
      if (!gt[i]) continue;
      ++lines;
      if (!est[i]) {
        ++misses;
        continue;
      }
      samples.errors.push_back(gt[i]->inverse() * *est[i]);
    }
  }
  if (samples.errors.empty()) throw InputError({dir, -1, {}}, "no pose pairs found");
  samples.miss_rate = double(misses) / double(lines);
  return samples;
}

PoseErrorSamples defaultLocalizerErrors() {
  const std::string dir = sharedDataPath("ycbv_keyframe_poses");
  if (!dir.empty()) return readKeyframeErrors(dir);
  // A mean of 1.54 sigma for the angle and norm of a 3-D isotropic Gaussian.
  PoseErrorSamples samples = gaussianErrors(2.9 * M_PI / 180.0 / 1.54, 0.0071 / 1.54, 0.015, 20000, 1);
  samples.source = "Gaussian errors of CosyPose's size (ycbv_keyframe_poses not found)";
  return samples;
}

PoseErrorSamples gaussianErrors(double rotation_sigma, double translation_sigma, double miss_rate, int count,
                                std::uint64_t seed) {
  require(count > 0 && rotation_sigma >= 0 && translation_sigma >= 0 && miss_rate >= 0 && miss_rate < 1,
          "gaussianErrors: count > 0, sigmas >= 0 and miss_rate in [0, 1) are required");
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  PoseErrorSamples samples;
  samples.miss_rate = miss_rate;
  samples.source = "gaussian";
  for (int i = 0; i < count; ++i) {
    const Eigen::Vector3d w(normal(rng), normal(rng), normal(rng)), t(normal(rng), normal(rng), normal(rng));
    samples.errors.emplace_back(SO3d::exp(rotation_sigma * w), translation_sigma * t);
  }
  return samples;
}

void readConfig(ConfigMap& map, ReplayLocalizerConfig& c) {
  map.field("latency", c.latency).field("seed", c.seed);
}

ReplayLocalizer::ReplayLocalizer(PoseErrorSamples samples, ReplayLocalizerConfig config)
    : samples_(std::move(samples)), config_(config) {
  require(!samples_.errors.empty(), "ReplayLocalizer: no error samples");
  require(config_.latency >= 0 && std::isfinite(config_.latency), "ReplayLocalizer: latency must be >= 0");
}

void ReplayLocalizer::setGroundTruth(std::uint64_t frame_index, std::vector<Detection> truth) {
  const std::lock_guard<std::mutex> lock(mutex_);
  truth_[frame_index] = std::move(truth);
}

std::vector<Detection> ReplayLocalizer::answer(std::uint64_t frame_index) {
  std::vector<Detection> out;
  const std::lock_guard<std::mutex> lock(mutex_);
  const auto it = truth_.find(frame_index);
  if (it == truth_.end()) return out;
  for (std::size_t k = 0; k < it->second.size(); ++k) {
    // Seeded per (frame, instance): the answer for a frame does not depend on what was asked before.
    std::mt19937_64 rng(std::uint64_t(config_.seed) * 0x9E3779B97F4A7C15ull ^ (frame_index * 131 + k));
    std::uniform_real_distribution<double> uniform(0.0, 1.0);
    if (uniform(rng) < samples_.miss_rate) continue;
    const SE3d& error =
        samples_.errors[std::size_t(uniform(rng) * double(samples_.errors.size())) % samples_.errors.size()];
    Detection d = it->second[k];
    d.X_CO = d.X_CO * error;
    out.push_back(d);
  }
  return out;
}

std::vector<Detection> ReplayLocalizer::localize(const LocalizerInput& input) {
  std::this_thread::sleep_for(std::chrono::duration<double>(config_.latency));
  return answer(input.frame_index);
}

}  // namespace poseservo
