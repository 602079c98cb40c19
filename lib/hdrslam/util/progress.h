// A progress bar on stderr for work longer than a second: drawn in place on a terminal,
// as a few log lines otherwise (CI logs, pipes). Silent when logging is quieter than info.
#pragma once

#include <cstddef>
#include <mutex>
#include <string>

#include "hdrslam/util/timer.h"

namespace hdrslam {

class Progress {
 public:
  // `rate_unit` non-empty: the bar also shows the rate, e.g. "12.5 frames/s".
  Progress(std::string label, std::size_t total, std::string rate_unit = "");
  ~Progress();
  Progress(const Progress&) = delete;
  Progress& operator=(const Progress&) = delete;

  // Thread-safe: may be called from worker threads.
  void Step(std::size_t n = 1);
  void Done();

 private:
  void Draw(bool final);

  std::string label_;
  std::string rate_unit_;
  std::size_t total_;
  std::size_t done_ = 0;
  int last_quarter_ = 0;
  bool finished_ = false;
  bool drawn_ = false;
  bool tty_;
  double last_draw_s_ = 0.0;
  Timer timer_;
  std::mutex mutex_;
};

}  // namespace hdrslam
