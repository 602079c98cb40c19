// Errors: bad input is an exception whose message names the culprit (file and line); only main() catches.
#pragma once

#include <filesystem>
#include <stdexcept>
#include <string>

#include <spdlog/fmt/fmt.h>

namespace hdrslam {

// Thrown for bad input (files, options) and violated preconditions. what() is the whole user message.
class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// "FILE:LINE: message", or "FILE: message" when line <= 0.
std::string FormatLocation(const std::filesystem::path& file, int line, const std::string& message);

[[noreturn]] void ThrowFileError(const std::filesystem::path& file, int line, const std::string& message);
[[noreturn]] inline void ThrowFileError(const std::filesystem::path& file, const std::string& message) {
  ThrowFileError(file, 0, message);
}

}  // namespace hdrslam

// HDRSLAM_CHECK(cond, "fmt {}", args...): throws hdrslam::Error with the formatted message when cond is false.
#define HDRSLAM_CHECK(cond, ...)                              \
  do {                                                        \
    if (!(cond)) throw ::hdrslam::Error(fmt::format(__VA_ARGS__)); \
  } while (false)
