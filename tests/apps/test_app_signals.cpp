// The long-running tools as a user runs them: Ctrl-C (SIGINT) or SIGTERM stops them within a
// second, what they computed so far is written (consistent, marked as interrupted) and the exit
// code is 128 + the signal. poseservo-synth writes a partial scene whose tables match its images;
// poseservo-localize and poseservo-track score the frames they did.
#include <chrono>
#include <csignal>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <nlohmann/json.hpp>

#include "support/data_fixtures.hpp"

namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

/// Runs `argv`, sends `signal` once its standard output has shown `marker` (or after `delay` s
/// when the marker is empty); returns the exit code (-1: still running 10 s after the signal, then
/// killed) and the seconds from the signal to the exit. Standard error goes to /dev/null.
std::pair<int, double> runAndInterrupt(const std::vector<std::string>& argv, double delay, int signal,
                                       const std::string& marker = "") {
  int out[2];
  if (pipe(out) != 0) return {-2, 0.0};
  const pid_t pid = fork();
  if (pid == 0) {
    const int null = ::open("/dev/null", O_WRONLY);
    dup2(out[1], 1), dup2(null, 2);
    close(out[0]);
    std::vector<char*> args;
    for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
    args.push_back(nullptr);
    execv(args[0], args.data());
    _exit(127);
  }
  close(out[1]);
  fcntl(out[0], F_SETFL, O_NONBLOCK);
  std::string seen;
  auto drain = [&] {
    char buffer[4096];
    for (ssize_t n; (n = read(out[0], buffer, sizeof buffer)) > 0;) seen.append(buffer, std::size_t(n));
  };
  const auto started = Clock::now();
  int status = 0;
  bool exited = false;
  while (!exited && Clock::now() - started < std::chrono::seconds(180)) {
    drain();
    if (marker.empty() ? Clock::now() - started >= std::chrono::duration<double>(delay)
                       : seen.find(marker) != std::string::npos)
      break;
    exited = waitpid(pid, &status, WNOHANG) == pid;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  const auto sent = Clock::now();
  if (!exited) kill(pid, signal);
  while (!exited && Clock::now() - sent < std::chrono::seconds(10)) {
    drain();
    exited = waitpid(pid, &status, WNOHANG) == pid;
    if (!exited) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  close(out[0]);
  if (!exited) {
    kill(pid, SIGKILL);
    waitpid(pid, &status, 0);
    return {-1, 10.0};
  }
  return {WIFEXITED(status) ? WEXITSTATUS(status) : 256 + WTERMSIG(status),
          std::chrono::duration<double>(Clock::now() - sent).count()};
}

nlohmann::json readJson(const fs::path& path) {
  std::ifstream in(path);
  return nlohmann::json::parse(in);
}

/// A scene of a few hundred frames, cut short by Ctrl-C: images and tables agree.
fs::path interruptedSequence(const fs::path& root) {
  const auto [code, seconds] =
      runAndInterrupt({POSESERVO_SYNTH, "--out", root.string(), "--objects", "textured_box", "--frames",
                       "5000", "--width", "160", "--height", "120", "--quiet"},
                      2.0, SIGINT);  // it renders from its first second on
  EXPECT_EQ(code, 130);
  EXPECT_LT(seconds, 1.0);
  const fs::path scene = root / "test" / "000001";
  std::size_t images = 0;
  for ([[maybe_unused]] const auto& f : fs::directory_iterator(scene / "rgb")) ++images;
  const nlohmann::json gt = readJson(scene / "scene_gt.json");
  EXPECT_GT(images, 20u);
  EXPECT_LT(images, 5000u);
  EXPECT_EQ(gt.size(), images);
  EXPECT_EQ(readJson(scene / "scene_camera.json").size(), images);
  EXPECT_TRUE(fs::exists(root / "camera.json"));
  return root;
}

TEST(AppSignals, SynthLocalizeAndTrackKeepWhatTheyDidAndExitWith128PlusTheSignal) {
  const fs::path dir = poseservo::test::scratchDir();
  const fs::path root = interruptedSequence(dir / "dataset");
  // A signal as the object's view model starts to be built (seconds, before the first frame) stops the
  // build within a second, writes no cache file and exits with 128 + the signal.
  const fs::path cold_cache = dir / "cold_cache";
  const auto [cold_code, cold_seconds] = runAndInterrupt(
      {POSESERVO_LOCALIZE, "--dataset", root.string(), "--every", "1000", "--cache", cold_cache.string()},
      0.0, SIGINT, "loading or building its view model");
  EXPECT_EQ(cold_code, 130);
  EXPECT_LT(cold_seconds, 1.0);
  std::size_t cached_models = 0;
  if (fs::exists(cold_cache))
    for (const auto& f : fs::recursive_directory_iterator(cold_cache))
      cached_models += f.path().extension() == ".psvm";
  EXPECT_EQ(cached_models, 0u);

  // Build the object's models once, uninterrupted, so that the runs below are interrupted in
  // their frame loops.
  const std::string cache = (dir / "cache").string();
  const std::string warm = std::string(POSESERVO_LOCALIZE) + " --dataset " + root.string() +
                           " --every 1000 --quiet --cache " + cache + " > /dev/null 2>&1";
  ASSERT_EQ(std::system(warm.c_str()), 0);

  const fs::path localize_json = dir / "localize.json", terms_csv = dir / "terms.csv";
  const auto [localize_code, localize_seconds] =
      runAndInterrupt({POSESERVO_LOCALIZE, "--dataset", root.string(), "--every", "1", "--json",
                       localize_json.string(), "--terms", terms_csv.string(), "--cache", cache},
                      0.0, SIGTERM, " frame 2:");  // its progress line of the third frame
  EXPECT_EQ(localize_code, 143);
  EXPECT_LT(localize_seconds, 1.0);
  const nlohmann::json localized = readJson(localize_json);
  EXPECT_EQ(localized["interrupted_by_signal"], 15);
  EXPECT_GT(int(localized["frames"]), 0);
  // The frames done keep their candidates' terms: one row each, ranked from 0 within each
  // frame's object, twelve fields.
  std::ifstream terms(terms_csv);
  std::string line;
  ASSERT_TRUE(std::getline(terms, line));
  EXPECT_EQ(
      line,
      "set,scene_id,im_id,obj_id,rank,correct,confidence,depth_agreement,edge_agreement,visible_fraction,"
      "color_agreement,visib_fract");
  int rows = 0;
  std::string previous_group;
  int previous_rank = -1;
  while (std::getline(terms, line)) {
    std::vector<std::string> fields;
    std::stringstream split(line);
    for (std::string f; std::getline(split, f, ',');) fields.push_back(f);
    ASSERT_EQ(fields.size(), 12u) << line;
    const std::string group = fields[1] + "/" + fields[2] + "/" + fields[3];
    const int rank = std::stoi(fields[4]);
    EXPECT_EQ(rank, group == previous_group ? previous_rank + 1 : 0) << line;
    previous_group = group, previous_rank = rank;
    ++rows;
  }
  EXPECT_GT(rows, 0);

  // --basin makes the run long enough to be interrupted: the signal comes once the sequence is
  // tracked (its summary line printed), during the basin trials.
  const fs::path track_json = dir / "track.json";
  const auto [track_code, track_seconds] =
      runAndInterrupt({POSESERVO_TRACK, "--dataset", root.string(), "--basin", "--json", track_json.string(),
                       "--cache", cache},
                      0.0, SIGINT, "ADD-S AUC");
  EXPECT_EQ(track_code, 130);
  EXPECT_LT(track_seconds, 1.0);
  const nlohmann::json tracked = readJson(track_json);
  EXPECT_EQ(tracked["interrupted_by_signal"], 2);
  EXPECT_GT(int(tracked["object_frames"]), 0);
}

}  // namespace
