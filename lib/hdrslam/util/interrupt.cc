// The SIGINT/SIGTERM handler: async-signal-safe, it only stores into lock-free atomics (and re-raises a second
// SIGINT with the default action).
#include "hdrslam/util/interrupt.h"

#include <csignal>

#include <spdlog/fmt/fmt.h>

namespace hdrslam {
namespace {

std::atomic<bool> g_interrupted{false};
std::atomic<int> g_signal{0};
static_assert(std::atomic<bool>::is_always_lock_free && std::atomic<int>::is_always_lock_free,
              "the interrupt flag is set from a signal handler");

extern "C" void OnInterrupt(int signal_number) {
  int none = 0;
  g_signal.compare_exchange_strong(none, signal_number);  // before the flag: whoever sees the flag sees the signal
  if (g_interrupted.exchange(true) && signal_number == SIGINT) {
    std::signal(SIGINT, SIG_DFL);
    std::raise(SIGINT);
  }
}

}  // namespace

const std::atomic<bool>* InstallInterruptFlag() {
  static const bool installed = [] {
    struct sigaction action {};
    action.sa_handler = OnInterrupt;
    sigemptyset(&action.sa_mask);
    action.sa_flags = 0;
    sigaction(SIGINT, &action, nullptr);
    sigaction(SIGTERM, &action, nullptr);
    return true;
  }();
  (void)installed;
  return &g_interrupted;
}

int InterruptSignal() { return g_signal.load(); }

std::string SignalName(int signal_number) {
  if (signal_number == SIGINT) return "SIGINT";
  if (signal_number == SIGTERM) return "SIGTERM";
  return fmt::format("signal {}", signal_number);
}

Interrupted::Interrupted(int signal_number)
    : Error(fmt::format("interrupted by {}", SignalName(signal_number))), signal_(signal_number) {}

void ThrowIfInterrupted(const std::atomic<bool>* stop) {
  if (stop != nullptr && stop->load()) throw Interrupted(InterruptSignal() != 0 ? InterruptSignal() : SIGINT);
}

}  // namespace hdrslam
