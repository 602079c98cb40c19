#include "hdrslam/util/atomic_file.h"

#include <fcntl.h>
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

namespace {
// Flushes a file (or directory) to disk, so a rename after it cannot expose an empty or torn file after a
// power loss. Best effort: a file system that cannot sync is not an error.
void SyncPath(const fs::path& path, bool directory) {
  const int fd = ::open(path.c_str(), directory ? O_RDONLY | O_DIRECTORY : O_RDONLY);
  if (fd < 0) return;
  ::fsync(fd);
  ::close(fd);
}
}  // namespace

void AtomicFile::Commit() {
  std::error_code ec;
  if (!fs::exists(temp_, ec)) ThrowFileError(target_, "output was not written");
  SyncPath(temp_, false);
  fs::rename(temp_, target_, ec);
  if (ec) ThrowFileError(target_, "cannot move output into place: " + ec.message());
  committed_ = true;
  SyncPath(target_.has_parent_path() ? target_.parent_path() : fs::path("."), true);
}

std::filesystem::path AtomicOutputs::Add(const std::filesystem::path& target) {
  if (target.empty()) return target;
  CheckOutputPath(target);
  files_.push_back(std::make_unique<AtomicFile>(target));
  return files_.back()->temp_path();
}

void AtomicOutputs::CommitAll() {
  for (auto& file : files_) file->Commit();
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
