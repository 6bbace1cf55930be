// panda_servo as a user runs it: Ctrl-C (SIGINT) or SIGTERM during a long run stops it within a
// second, the logs and summary of the part that ran are written (marked as interrupted), and the
// exit code is 128 + the signal; a results folder that cannot be written fails before the run.
#include <chrono>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include "support/data_fixtures.hpp"

namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

pid_t start(const std::string& out) {
  const pid_t pid = fork();
  if (pid == 0) {
    const int null = ::open("/dev/null", O_WRONLY);
    dup2(null, 1);
    execl(POSESERVO_PANDA_SERVO, POSESERVO_PANDA_SERVO, "--no-perception", "--no-frames", "--quiet",
          "--seconds", "30", "--out", out.c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  return pid;
}

// The exit status, or -1 when it has not ended within `seconds`.
int waitFor(pid_t pid, double seconds) {
  const auto deadline = Clock::now() + std::chrono::duration<double>(seconds);
  int status = 0;
  while (Clock::now() < deadline) {
    if (waitpid(pid, &status, WNOHANG) == pid) return WIFEXITED(status) ? WEXITSTATUS(status) : 256;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  kill(pid, SIGKILL);
  waitpid(pid, &status, 0);
  return -1;
}

std::string read(const fs::path& path) {
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

void expectStopsAndKeepsResults(int signal, int expected_exit) {
  const fs::path out = poseservo::test::scratchDir() / "results";
  const pid_t pid = start(out.string());
  ASSERT_GT(pid, 0);
  // Let the loop run a while (its log grows), then interrupt it.
  std::this_thread::sleep_for(std::chrono::milliseconds(2500));
  const auto sent = Clock::now();
  kill(pid, signal);
  EXPECT_EQ(waitFor(pid, 10.0), expected_exit);
  EXPECT_LT(std::chrono::duration<double>(Clock::now() - sent).count(), 5.0);
  const std::string summary = read(out / "summary.json");
  EXPECT_NE(summary.find("\"interrupted_by_signal\": " + std::to_string(signal)), std::string::npos)
      << summary;
  EXPECT_NE(summary.find("\"stopped_early\": true"), std::string::npos) << summary;
  const std::string log = read(out / "log.csv");
  EXPECT_GT(std::count(log.begin(), log.end(), '\n'), 20) << "the control log of the part that ran";
  for (const auto& entry : fs::directory_iterator(out))  // no temporary file left
    EXPECT_EQ(entry.path().filename().string().find(".part"), std::string::npos) << entry.path();
}

TEST(PandaServoApp, SigintStopsTheRunAndKeepsItsResults) { expectStopsAndKeepsResults(SIGINT, 130); }
TEST(PandaServoApp, SigtermStopsTheRunAndKeepsItsResults) { expectStopsAndKeepsResults(SIGTERM, 143); }

TEST(PandaServoApp, AnUnwritableResultsFolderFailsBeforeTheRun) {
  const fs::path file = poseservo::test::scratchDir() / "a_file";
  std::ofstream(file) << "not a folder";
  const auto t0 = Clock::now();
  const std::string command = std::string(POSESERVO_PANDA_SERVO) + " --no-perception --quiet --out " +
                              (file / "results").string() + " 2>&1";
  FILE* pipe = popen(command.c_str(), "r");
  ASSERT_NE(pipe, nullptr);
  std::string output;
  char buffer[256];
  while (fgets(buffer, sizeof buffer, pipe)) output += buffer;
  const int status = pclose(pipe);
  EXPECT_EQ(WEXITSTATUS(status), 1);
  EXPECT_NE(output.find((file / "results").string()), std::string::npos) << output;
  EXPECT_LT(std::chrono::duration<double>(Clock::now() - t0).count(), 5.0);
}

}  // namespace
