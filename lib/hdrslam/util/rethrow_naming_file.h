// RethrowNamingFile: an error raised while a file's content is processed names that file. Beside util/error.h,
// which every file includes, so that this template and its OpenCV-aware helper stay out of the rest.
#pragma once

#include <filesystem>
#include <string>

#include "hdrslam/util/error.h"

namespace hdrslam {

// What RethrowNamingFile names the file in.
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
