#include "hdrslam/util/atomic_file.h"

#include <unistd.h>

#include <atomic>
#include <fstream>
#include <system_error>

#include "hdrslam/util/error.h"

namespace hdrslam {
namespace fs = std::filesystem;

AtomicFile::AtomicFile(fs::path target) : target_(std::move(target)) {
  static std::atomic<int> counter{0};
  const fs::path dir = target_.has_parent_path() ? target_.parent_path() : fs::path(".");
  temp_ = dir / fmt::format(".{}.tmp{}-{}{}", target_.stem().string(), ::getpid(), counter++,
                            target_.extension().string());
}

AtomicFile::~AtomicFile() {
  if (!committed_) {
    std::error_code ec;
    fs::remove(temp_, ec);
  }
}

void AtomicFile::Commit() {
  std::error_code ec;
  if (!fs::exists(temp_, ec)) ThrowFileError(target_, "output was not written");
  fs::rename(temp_, target_, ec);
  if (ec) ThrowFileError(target_, "cannot move output into place: " + ec.message());
  committed_ = true;
}

void WriteFileAtomic(const fs::path& path, const std::function<void(const fs::path&)>& write) {
  CheckOutputPath(path);
  AtomicFile file(path);
  write(file.temp_path());
  file.Commit();
}

void WriteTextFileAtomic(const fs::path& path, const std::string& contents) {
  WriteFileAtomic(path, [&](const fs::path& temp) {
    std::ofstream out(temp, std::ios::binary);
    if (!out) ThrowFileError(path, "cannot open for writing");
    out << contents;
    out.flush();
    if (!out) ThrowFileError(path, "write failed (disk full?)");
  });
}

void CheckOutputPath(const fs::path& path) {
  const fs::path dir = path.has_parent_path() ? path.parent_path() : fs::path(".");
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) ThrowFileError(path, "output directory does not exist");
  if (::access(dir.c_str(), W_OK) != 0) ThrowFileError(path, "output directory is not writable");
  if (fs::is_directory(path, ec)) ThrowFileError(path, "output path is a directory");
}

}  // namespace hdrslam
