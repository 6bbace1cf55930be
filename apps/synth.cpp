// poseservo-synth: writes a BOP-format synthetic RGB-D video sequence (see sim/synthetic_sequence.hpp).
//
//   poseservo-synth --out DIR [--config FILE.yaml] [--objects a,b] [--distractors c,d]
//                   [--motion slow|shake|fast|occluder|leave] [--frames N] [--fps F] [--seed S]
//                   [--scene-id ID] [--width W --height H] [--distance M] [--threads T]
//                   [--mesh-unit m|mm] [--renderer own|mujoco] [--no-blur] [--quiet]
//                   [--preview FILE.png [--preview-frame N]]
// Objects are built-in names (see data/objects/) or mesh paths. Options override the config file.
// --preview writes colour | depth | visible masks of one written frame side by side, at half size.
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <sstream>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "command_line.hpp"
#include "poseservo/core/config.hpp"
#include "poseservo/core/error.hpp"
#include "poseservo/dataset/bop.hpp"
#include "poseservo/geometry/primitives.hpp"
#include "poseservo/sim/synthetic_sequence.hpp"

namespace {

using namespace poseservo;
using apps::splitList;

std::string builtinObjectsLine() {
  std::string line = "built-in objects:";
  try {
    for (const auto& name : builtinObjectNames()) line += " " + name;
  } catch (const std::exception&) {
    line += " (data folder not found)";
  }
  return line;
}

// Colour | depth (turbo colour map, black = no reading) | visible masks over a dimmed colour image.
void writePreview(const std::string& path, const std::string& root, const SyntheticSequenceConfig& config,
                  int frame) {
  const bop::ScenePaths scene = bop::scenePaths(root, config.split, config.scene_id);
  const cv::Mat color = cv::imread(scene.rgb(frame), cv::IMREAD_COLOR);
  if (color.empty()) throw InputError({scene.rgb(frame), -1, {}}, "cannot read the frame to preview");
  const cv::Mat depth = bop::readDepthPng(scene.depth(frame), config.depth_scale);
  double lo = 0, hi = 0;
  cv::minMaxLoc(depth, &lo, &hi, nullptr, nullptr, depth > 0);
  cv::Mat scaled, depth_view;
  depth.convertTo(scaled, CV_8U, 255.0 / std::max(1e-6, hi - lo), -255.0 * lo / std::max(1e-6, hi - lo));
  cv::applyColorMap(scaled, depth_view, cv::COLORMAP_TURBO);
  depth_view.setTo(cv::Scalar::all(0), depth == 0);
  cv::Mat masks = color * 0.35;
  const cv::Scalar palette[] = {{60, 220, 255}, {255, 140, 40}, {80, 255, 80}, {220, 80, 255}, {40, 40, 255}};
  for (std::size_t k = 0; k < config.objects.size(); ++k) {
    const cv::Mat visib = cv::imread(scene.maskVisib(frame, int(k)), cv::IMREAD_GRAYSCALE);
    if (!visib.empty()) masks.setTo(palette[k % 5], visib);
  }
  cv::Mat row;
  cv::hconcat(std::vector<cv::Mat>{color, depth_view, masks}, row);
  cv::resize(row, row, cv::Size(), 0.5, 0.5, cv::INTER_AREA);  // half size: a preview, not data
  if (!cv::imwrite(path, row)) throw InputError({path, -1, {}}, "cannot write the preview");
}

}  // namespace

int main(int argc, char** argv) {
  try {
    std::vector<std::string> args(argv + 1, argv + argc);
    std::string out, config_path, preview;
    int preview_frame = -1;
    bool quiet = false;
    for (std::size_t i = 0; i < args.size(); ++i)
      if (args[i] == "--config" && i + 1 < args.size()) config_path = args[i + 1];
    SyntheticSequenceConfig config =
        config_path.empty() ? SyntheticSequenceConfig{} : loadConfig<SyntheticSequenceConfig>(config_path);
    int width = 0, height = 0;
    bool no_blur = false;
    apps::OptionTable options(
        "usage: poseservo-synth --out DIR [options]\nWrites a BOP-format synthetic RGB-D "
        "video sequence.\n" +
        builtinObjectsLine());
    options.text("--out", out, "dataset root to write", "DIR")
        .custom("--config", "FILE", "a SyntheticSequenceConfig YAML; the options below override it",
                [](const std::string&) {})
        .custom("--objects", "A,B", "annotated objects: built-in names or mesh paths",
                [&](const std::string& v) { config.objects = splitList(v); })
        .custom("--distractors", "A,B", "unannotated clutter",
                [&](const std::string& v) { config.distractors = splitList(v); })
        .custom("--motion", "M", "slow | shake | fast | occluder | leave",
                [&](const std::string& v) { config.motion = v, parseMotionProfile(v); })
        .number("--frames", config.frames, "frames to write")
        .number("--fps", config.fps, "frame rate, Hz")
        .number("--seed", config.seed, "the same seed gives the same files")
        .number("--scene-id", config.scene_id, "scene folder id")
        .number("--width", width, "image width, px (the field of view is kept)")
        .number("--height", height, "image height, px")
        .number("--distance", config.distance, "camera distance, m")
        .number("--threads", config.threads, "writer threads")
        .text("--mesh-unit", config.mesh_unit, "unit of mesh files given by path: m | mm")
        .text("--renderer", config.renderer, "who renders colour and depth: own | mujoco")
        .flag("--no-blur", no_blur, "no motion blur")
        .flag("--quiet", quiet, "no progress")
        .text("--preview", preview, "write a preview PNG of one frame", "FILE")
        .number("--preview-frame", preview_frame, "the frame to preview (the middle one)");
    if (!options.parse(argc, argv)) return 0;
    if (no_blur) config.motion_blur = false;
    if (out.empty()) throw InvalidArgument("--out DIR is required (see --help)");
    if (width > 0 || height > 0) {  // keep the field of view: scale the intrinsics
      const double sx =
          width > 0 ? double(width) / config.camera.width : double(height) / config.camera.height;
      const double sy = height > 0 ? double(height) / config.camera.height : sx;
      config.camera.fx *= sx, config.camera.cx = (config.camera.cx + 0.5) * sx - 0.5;
      config.camera.fy *= sy, config.camera.cy = (config.camera.cy + 0.5) * sy - 0.5;
      config.camera.width = width > 0 ? width : int(std::lround(config.camera.width * sx));
      config.camera.height = height > 0 ? height : int(std::lround(config.camera.height * sy));
    }
    const auto progress = [quiet](int done, int total) {
      if (quiet) return;
      const int width_bar = 30, filled = done * width_bar / total;
      std::fprintf(stderr, "\r[%.*s%.*s] %d/%d frames", filled, "##############################",
                   width_bar - filled, "..............................", done, total);
      if (done == total) std::fputc('\n', stderr);
      std::fflush(stderr);
    };
    installStopSignalHandler();
    const SequenceSummary summary =
        writeSyntheticSequence(out, config, progress, [] { return stopRequested(); });
    std::printf(
        "wrote %d frames (%s motion, %zu object(s)) to %s in %.1f s (%.1f frames/s); mean visible fraction "
        "%.2f\n",
        summary.frames, config.motion.c_str(), config.objects.size(), summary.scene_dir.c_str(),
        summary.seconds, summary.frames / summary.seconds, summary.mean_visib_fract);
    if (summary.stopped) {
      apps::reportInterrupted("poseservo-synth", "the scene holds the " + std::to_string(summary.frames) +
                                                     " frames written, with their tables");
      return apps::exitStatus();
    }
    if (!preview.empty()) {
      const int frame = preview_frame >= 0 ? std::min(preview_frame, config.frames - 1) : config.frames / 2;
      writePreview(preview, out, config, frame);
      std::printf("preview of frame %d: %s\n", frame, preview.c_str());
    }
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "poseservo-synth: %s\n", e.what());
    return 1;
  }
}
