// SIGINT/SIGTERM as a flag that long runs poll between frames or views, and which signal it was, so that the
// tools exit 128 + signal (130, 143) after an interrupted run, as a shell, a pipeline or Slurm expects.
#pragma once

#include <atomic>
#include <string>

#include "hdrslam/util/error.h"

namespace hdrslam {

// A flag that SIGINT and SIGTERM set (handlers installed on the first call; later calls return the same flag),
// for the stop options of the capture loop, reconstruction and export. A second SIGINT restores the default
// handler and re-raises, so it kills.
const std::atomic<bool>* InstallInterruptFlag();

// The first signal that set the flag (SIGINT or SIGTERM), 0 if none did.
int InterruptSignal();

// "SIGINT", "SIGTERM", else "signal N".
std::string SignalName(int signal_number);

// The exit status of a run ended by `signal_number`: 128 + the signal (130 SIGINT, 143 SIGTERM).
inline int InterruptExitCode(int signal_number) { return 128 + signal_number; }

// Thrown by work that stops at an interrupt and keeps no output (export): main exits InterruptExitCode(signal()).
class Interrupted : public Error {
 public:
  explicit Interrupted(int signal_number);
  int signal() const { return signal_; }

 private:
  int signal_;
};

// Throws Interrupted if `stop` (may be null) is set.
void ThrowIfInterrupted(const std::atomic<bool>* stop);

}  // namespace hdrslam
