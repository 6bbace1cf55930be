#pragma once
/// SIGINT / SIGTERM as a stop request: a long run (the servo loop, a benchmark over a dataset)
/// polls `stopRequested()`, ends its work, writes what it has and exits with `128 + stopSignal()`
/// (130 for Ctrl-C, 143 for SIGTERM), as shells expect. The handler only stores the signal number
/// in a lock-free atomic (async-signal-safe); a second signal of the same kind while the first is
/// being handled kills the process as usual.
namespace poseservo {

/// Installs the handler for SIGINT and SIGTERM (idempotent).
void installStopSignalHandler();
/// True once SIGINT or SIGTERM arrived after installStopSignalHandler().
bool stopRequested();
/// The signal that asked to stop (SIGINT = 2, SIGTERM = 15), 0 if none.
int stopSignal();

}  // namespace poseservo
