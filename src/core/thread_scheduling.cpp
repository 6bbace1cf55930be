#include "poseservo/core/thread_scheduling.hpp"

#include <pthread.h>
#include <sched.h>

#include "poseservo/core/error.hpp"

namespace poseservo {

bool setRealtimePriority(int priority) {
  if (priority < 1 || priority > 99)
    throw InvalidArgument(detail::concat("setRealtimePriority: priority ", priority, " is not in 1..99"));
  sched_param param{};
  param.sched_priority = priority;
  return pthread_setschedparam(pthread_self(), SCHED_FIFO, &param) == 0;
}

bool pinCurrentThread(const std::vector<int>& cpus) {
  if (cpus.empty()) return true;
  cpu_set_t set;
  CPU_ZERO(&set);
  for (int cpu : cpus) {
    if (cpu < 0) throw InvalidArgument(detail::concat("pinCurrentThread: CPU id ", cpu, " is negative"));
    if (cpu >= CPU_SETSIZE) return false;
    CPU_SET(cpu, &set);
  }
  return pthread_setaffinity_np(pthread_self(), sizeof set, &set) == 0;
}

std::vector<int> currentThreadCpus() {
  cpu_set_t set;
  CPU_ZERO(&set);
  std::vector<int> cpus;
  if (pthread_getaffinity_np(pthread_self(), sizeof set, &set) != 0) return cpus;
  for (int cpu = 0; cpu < CPU_SETSIZE; ++cpu)
    if (CPU_ISSET(cpu, &set)) cpus.push_back(cpu);
  return cpus;
}

}  // namespace poseservo
