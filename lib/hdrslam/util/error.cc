#include "hdrslam/util/error.h"

#include <new>

#include <opencv2/core.hpp>

#include "hdrslam/util/atomic_file.h"

namespace hdrslam {

std::string FormatLocation(const std::filesystem::path& file, int line, const std::string& message) {
  if (line > 0) return fmt::format("{}:{}: {}", file.string(), line, message);
  return fmt::format("{}: {}", file.string(), message);
}

void ThrowFileError(const std::filesystem::path& file, int line, const std::string& message) {
  // A writer given a temporary (AtomicOutputs, nested atomic writes) still names the output.
  throw Error(FormatLocation(OutputNamed(file), line, message));
}

namespace detail {

void RethrowCurrentNamingFile(const std::filesystem::path& file, FileNaming naming, const std::string& prefix) {
  try {
    throw;
  } catch (const Error& e) {
    const std::string message = e.what();
    if (naming == FileNaming::kAllocationFailures ||
        (naming == FileNaming::kUnlessNamed && message.find(file.string()) != std::string::npos))
      throw;
    ThrowFileError(file, prefix + message);
  } catch (const std::bad_alloc& e) {
    if (naming == FileNaming::kEveryError) throw;
    ThrowFileError(file, fmt::format("out of memory while processing ({})", e.what()));
  } catch (const cv::Exception& e) {
    if (naming == FileNaming::kEveryError || e.code != cv::Error::StsNoMem) throw;
    ThrowFileError(file, fmt::format("out of memory while processing (OpenCV: {})", e.err));
  }
}

}  // namespace detail

}  // namespace hdrslam
