#include "poseservo/runtime/stop_signal.hpp"

#include <atomic>
#include <csignal>

namespace poseservo {

namespace {
std::atomic<int> received{0};
static_assert(std::atomic<int>::is_always_lock_free, "the signal handler needs a lock-free atomic");

extern "C" void onStopSignal(int signal) { received.store(signal); }
}  // namespace

void installStopSignalHandler() {
  struct sigaction action {};
  action.sa_handler = onStopSignal;
  sigemptyset(&action.sa_mask);
  // SA_RESETHAND: the next signal of this kind gets the default action (ends the process), so a
  // run that does not stop can still be killed with a second Ctrl-C.
  action.sa_flags = SA_RESETHAND;
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);
}

bool stopRequested() { return received.load() != 0; }
int stopSignal() { return received.load(); }

}  // namespace poseservo
