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

// RethrowNamingFile: an error raised while a file's content is processed names that file. What it names the file in:
enum class FileNaming {
  kUnlessNamed,         // an Error whose message does not contain the file's name already, and allocation failures
  kEveryError,          // every Error, whatever its message; allocation failures pass unchanged
  kAllocationFailures,  // only allocation failures; Errors pass unchanged
};

namespace detail {
// Called inside a catch block: rethrows the exception being handled, named after `file` as `naming` says.
[[noreturn]] void RethrowCurrentNamingFile(const std::filesystem::path& file, FileNaming naming,
                                           const std::string& prefix);
}  // namespace detail

// Runs f() and returns its result. What f() throws is rethrown naming `file`, "FILE: PREFIXmessage", so that a
// library error (which knows no file names) names the culprit:
// - an hdrslam::Error, unless `naming` is kAllocationFailures; with kUnlessNamed only when its message does not
//   contain the file's name already;
// - an allocation failure (std::bad_alloc, or OpenCV's cv::Error::StsNoMem), unless `naming` is kEveryError, as
//   "FILE: out of memory while processing (...)": main would report a bare std::bad_alloc, or OpenCV's message,
//   without the file that asked for gigabytes.
// Anything else passes unchanged.
template <typename F>
decltype(auto) RethrowNamingFile(const std::filesystem::path& file, F&& f, FileNaming naming = FileNaming::kUnlessNamed,
                                 const std::string& prefix = "") {
  try {
    return f();
  } catch (...) {
    detail::RethrowCurrentNamingFile(file, naming, prefix);
  }
}

}  // namespace hdrslam

// HDRSLAM_CHECK(cond, "fmt {}", args...): throws hdrslam::Error with the formatted message when cond is false.
#define HDRSLAM_CHECK(cond, ...)                              \
  do {                                                        \
    if (!(cond)) throw ::hdrslam::Error(fmt::format(__VA_ARGS__)); \
  } while (false)
