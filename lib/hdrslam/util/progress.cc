#include "hdrslam/util/progress.h"

#include <unistd.h>

#include <algorithm>
#include <cstdio>

#include <spdlog/spdlog.h>

namespace hdrslam {
namespace {
constexpr double kShowAfterSeconds = 1.0;  // short work draws nothing
constexpr double kRedrawSeconds = 0.1;
}  // namespace

Progress::Progress(std::string label, std::size_t total, std::string rate_unit)
    : label_(std::move(label)), rate_unit_(std::move(rate_unit)), total_(std::max<std::size_t>(total, 1)), tty_(isatty(STDERR_FILENO) != 0) {}

Progress::~Progress() { Done(); }

void Progress::Step(std::size_t n) {
  std::lock_guard<std::mutex> lock(mutex_);
  done_ = std::min(total_, done_ + n);
  Draw(false);
}

void Progress::Done() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (finished_) return;
  finished_ = true;
  if (drawn_) Draw(true);
}

void Progress::Draw(bool final) {
  if (!spdlog::should_log(spdlog::level::info)) return;
  const double elapsed = timer_.ElapsedSeconds();
  if (!final && elapsed < kShowAfterSeconds) return;
  const double fraction = static_cast<double>(done_) / static_cast<double>(total_);
  const std::string rate =
      rate_unit_.empty() || elapsed <= 0.0 ? std::string() : fmt::format(" {:.1f} {}/s", done_ / elapsed, rate_unit_);
  if (tty_) {
    if (!final && elapsed - last_draw_s_ < kRedrawSeconds && done_ < total_) return;
    last_draw_s_ = elapsed;
    constexpr int kWidth = 30;
    const int filled = static_cast<int>(fraction * kWidth);
    std::fprintf(stderr, "\r%-28s [%s%s] %3d%% %zu/%zu %.1fs%s%s", label_.c_str(), std::string(filled, '#').c_str(),
                 std::string(kWidth - filled, '.').c_str(), static_cast<int>(fraction * 100.0), done_, total_,
                 elapsed, rate.c_str(), final ? "\n" : "");
    std::fflush(stderr);
    drawn_ = true;
  } else {
    const int quarter = static_cast<int>(fraction * 4.0);
    if (quarter <= last_quarter_ && (!final || quarter == 4)) return;  // each quarter once, 100% once
    last_quarter_ = quarter;
    spdlog::info("{}: {}/{} ({:.0f}%, {:.1f} s{})", label_, done_, total_, fraction * 100.0, elapsed, rate);
    drawn_ = true;
  }
}

}  // namespace hdrslam
