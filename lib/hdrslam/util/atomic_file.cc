#include "hdrslam/util/atomic_file.h"

#include <fcntl.h>
#include <stdio.h>  // renameat2, RENAME_EXCHANGE (glibc >= 2.28, _GNU_SOURCE)
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <map>
#include <mutex>
#include <system_error>

#include "hdrslam/util/error.h"
#include "hdrslam/util/output_paths.h"

namespace hdrslam {
namespace fs = std::filesystem;

namespace {
// temporary -> target of every live AtomicFile, for OutputNamed().
struct TemporaryRegistry {
  std::mutex mutex;
  std::map<fs::path, fs::path> targets;
};
TemporaryRegistry& Registry() {
  static TemporaryRegistry registry;
  return registry;
}
}  // namespace

fs::path OutputNamed(const fs::path& path) {
  TemporaryRegistry& registry = Registry();
  const std::lock_guard<std::mutex> lock(registry.mutex);
  fs::path name = path;
  for (auto it = registry.targets.find(name); it != registry.targets.end(); it = registry.targets.find(name))
    name = it->second;
  return name;
}

AtomicFile::AtomicFile(const fs::path& target) : requested_(target), target_(ResolveOutputFile(target)) {
  static std::atomic<int> counter{0};
  const fs::path dir = target_.has_parent_path() ? target_.parent_path() : fs::path(".");
  temp_ = dir / fmt::format(".{}.tmp{}-{}{}", target_.stem().string(), ::getpid(), counter++,
                            target_.extension().string());
  TemporaryRegistry& registry = Registry();
  const std::lock_guard<std::mutex> lock(registry.mutex);
  registry.targets[temp_] = requested_;
}

AtomicFile::~AtomicFile() {
  {
    TemporaryRegistry& registry = Registry();
    const std::lock_guard<std::mutex> lock(registry.mutex);
    registry.targets.erase(temp_);
  }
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
  if (!fs::exists(temp_, ec)) ThrowFileError(requested_, "output was not written");
  ResolveOutputFile(target_);  // still a regular file or nothing (not a device or FIFO made while we wrote)
  SyncPath(temp_, false);
  fs::rename(temp_, target_, ec);
  if (ec) ThrowFileError(requested_, "cannot move output into place: " + ec.message());
  committed_ = true;
  SyncPath(target_.has_parent_path() ? target_.parent_path() : fs::path("."), true);
}

std::filesystem::path AtomicOutputs::Add(const std::filesystem::path& target) {
  if (target.empty()) return target;
  CheckOutputPath(target);
  CheckNotAnInput(target, inputs_, OutputKind::kFile);
  CheckOverwrite(target, overwrite_);
  // Two outputs of one run naming one file would each replace the other.
  std::error_code ec;
  const fs::path real = fs::weakly_canonical(ResolveOutputFile(target), ec);
  for (const auto& file : files_)
    if (fs::weakly_canonical(file->target(), ec) == real) ThrowFileError(target, "is named twice among this run's outputs");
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
  const fs::path resolved = ResolveOutputFile(path);
  const fs::path dir = resolved.has_parent_path() ? resolved.parent_path() : fs::path(".");
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) ThrowFileError(path, "output directory does not exist");
  if (::access(dir.c_str(), W_OK) != 0) ThrowFileError(path, "output directory is not writable");
}

fs::path WithoutTrailingSeparators(const fs::path& directory) {
  // Only trailing separators are stripped (lexical normalisation would also fold "link/.." where link is a symlink).
  fs::path out = directory;
  while (!out.has_filename() && out.has_relative_path()) out = out.parent_path();
  return out;
}

void CommitDirectory(const fs::path& staged, const fs::path& target) {
  const fs::path parent = target.has_parent_path() ? target.parent_path() : fs::path(".");
  std::error_code ec;
  SyncPath(staged, true);
  if (!fs::exists(target, ec)) {
    fs::rename(staged, target, ec);
    if (ec) ThrowFileError(target, "cannot rename " + staged.string() + " into place: " + ec.message());
    SyncPath(parent, true);
    return;
  }
  const int error = ::renameat2(AT_FDCWD, staged.c_str(), AT_FDCWD, target.c_str(), RENAME_EXCHANGE) == 0 ? 0 : errno;
  if (error == 0) {
    SyncPath(parent, true);
    fs::remove_all(staged, ec);  // the previous output; a kill here leaves it for the next run to remove
    return;
  }
  if (error != EINVAL && error != ENOSYS && error != EOPNOTSUPP)
    ThrowFileError(target, "cannot swap " + staged.string() + " into place: " + std::strerror(error));
  // No atomic exchange here (e.g. an old kernel or a network file system): move the previous output aside under
  // a name of our own (never a user's directory), and restore it if the second rename fails.
  fs::path old;
  for (int k = 0;; ++k) {
    old = target.string() + fmt::format(".replaced-{}-{}", static_cast<long>(::getpid()), k);
    if (!fs::exists(old, ec)) break;
  }
  fs::rename(target, old, ec);
  if (ec) ThrowFileError(target, "cannot move the previous output aside: " + ec.message());
  fs::rename(staged, target, ec);
  if (ec) {
    std::error_code restore;
    fs::rename(old, target, restore);
    ThrowFileError(target, "cannot rename " + staged.string() + " into place: " + ec.message());
  }
  SyncPath(parent, true);
  fs::remove_all(old, ec);
}

}  // namespace hdrslam
