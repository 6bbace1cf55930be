#pragma once
/// Scheduling of the calling thread, best effort: a robot's control threads want a real-time
/// priority and cores of their own, but neither is needed for correctness, and both may be
/// refused (SCHED_FIFO needs CAP_SYS_NICE or an rtprio limit; a container may hide CPUs). Each
/// call says whether it held (Linux, pthread).
#include <vector>

namespace poseservo {

/// SCHED_FIFO at `priority` for the calling thread. Throws InvalidArgument unless 1 <= priority
/// <= 99; returns false when the system refuses.
bool setRealtimePriority(int priority);

/// Pins the calling thread to `cpus` (ids >= 0; threads it creates inherit the set). Empty: no
/// change, true. Throws InvalidArgument for a negative id; false when the system refuses (e.g.
/// no such CPU).
bool pinCurrentThread(const std::vector<int>& cpus);

/// The CPUs the calling thread may run on, ascending.
std::vector<int> currentThreadCpus();

}  // namespace poseservo
