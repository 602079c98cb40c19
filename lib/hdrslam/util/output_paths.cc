#include "hdrslam/util/output_paths.h"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <cerrno>
#include <cstring>

#include "hdrslam/util/atomic_file.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/input_file.h"

namespace hdrslam {
namespace fs = std::filesystem;

namespace {

// Linux's own limit on the symlinks followed in one lookup (MAXSYMLINKS).
constexpr int kMaxSymlinks = 40;

// `path` absolute, symlinks resolved where it exists, "." and ".." folded: what it really names.
fs::path RealPath(const fs::path& path) {
  std::error_code ec;
  fs::path real = fs::weakly_canonical(path, ec);
  if (ec) real = fs::absolute(path, ec).lexically_normal();
  // weakly_canonical keeps a trailing separator ("out/" -> "/abs/out/"); compare without it.
  return WithoutTrailingSeparators(real);
}

// Whether `inner` lies inside `outer` (both real paths), or is it.
bool IsWithin(const fs::path& inner, const fs::path& outer) {
  auto i = inner.begin();
  for (auto o = outer.begin(); o != outer.end(); ++o, ++i)
    if (i == inner.end() || *i != *o) return false;
  return true;
}

std::string PidIn(int fd) {
  char buffer[32] = {};
  const ssize_t n = ::pread(fd, buffer, sizeof(buffer) - 1, 0);
  std::string pid = n > 0 ? std::string(buffer, static_cast<std::size_t>(n)) : std::string();
  while (!pid.empty() && !std::isdigit(static_cast<unsigned char>(pid.back()))) pid.pop_back();
  return pid.empty() || !std::all_of(pid.begin(), pid.end(), [](char c) { return std::isdigit(c) != 0; })
             ? std::string("unknown")
             : pid;
}

}  // namespace

fs::path FollowSymlinks(const fs::path& path) {
  fs::path current = path;
  for (int links = 0; links <= kMaxSymlinks; ++links) {
    std::error_code ec;
    if (fs::symlink_status(current, ec).type() != fs::file_type::symlink) return current;
    const fs::path link = fs::read_symlink(current, ec);
    if (ec) ThrowFileError(path, "cannot read the symlink: " + ec.message());
    current = link.is_absolute() ? link : current.parent_path() / link;
  }
  ThrowFileError(path, fmt::format("a symlink loop (more than {} links)", kMaxSymlinks));
}

fs::path ResolveOutputFile(const fs::path& path) {
  if (path.empty()) ThrowFileError(path, "an empty output path");
  const fs::path resolved = FollowSymlinks(path);
  std::error_code ec;
  const fs::file_type type = fs::status(resolved, ec).type();
  if (type == fs::file_type::not_found || type == fs::file_type::regular) return resolved;
  const std::string via = resolved == path ? "" : " (the symlink's target " + resolved.string() + ")";
  ThrowFileError(path, fmt::format("is {}{}, not a regular file: outputs only replace regular files",
                                   DescribeFileType(resolved), via));
}

fs::path ResolveOutputDirectory(const fs::path& path) {
  if (path.empty()) ThrowFileError(path, "an empty output path");
  const fs::path resolved = FollowSymlinks(WithoutTrailingSeparators(path));
  std::error_code ec;
  const fs::file_type type = fs::status(resolved, ec).type();
  if (type == fs::file_type::not_found || type == fs::file_type::directory) return resolved;
  const std::string via = resolved == path ? "" : " (the symlink's target " + resolved.string() + ")";
  ThrowFileError(path, fmt::format("exists and is {}{}, not a directory", DescribeFileType(resolved), via));
}

void CheckNotAnInput(const fs::path& output, const std::vector<fs::path>& inputs, OutputKind kind) {
  const fs::path real_output = RealPath(output);
  for (const fs::path& input : inputs) {
    if (input.empty()) continue;
    const fs::path real_input = RealPath(input);
    if (real_input == real_output)
      ThrowFileError(output, fmt::format("is {} of this run ({}); an output never replaces an input, not even with "
                                         "--overwrite",
                                         input == output ? "an input" : "the input " + input.string(),
                                         real_input.string()));
    if (kind == OutputKind::kDirectory && IsWithin(real_input, real_output))
      ThrowFileError(output, fmt::format("contains the input {} of this run; the output directory is replaced as a "
                                         "whole, so choose one outside the inputs (--overwrite never overrides this)",
                                         input.string()));
  }
}

void CheckOverwrite(const fs::path& output, bool overwrite) {
  std::error_code ec;
  if (!overwrite && fs::exists(fs::symlink_status(output, ec)))
    ThrowFileError(output, "exists (use --overwrite to replace it)");
}

fs::path LockFileOf(const fs::path& target) { return WithoutTrailingSeparators(target).string() + ".lock"; }

OutputLock::OutputLock(const fs::path& target) : lock_file_(LockFileOf(target)) {
  // The lock file is removed on release, so a claim must check that the file it locked is still the one named
  // TARGET.lock: a run that opened it just before its holder removed it would otherwise lock a dead file.
  for (int attempt = 0;; ++attempt) {
    fd_ = ::open(lock_file_.c_str(), O_RDWR | O_CREAT | O_CLOEXEC | O_NOFOLLOW, 0644);
    if (fd_ < 0)
      ThrowFileError(target, fmt::format("cannot create the lock file {}: {}", lock_file_.string(),
                                         std::strerror(errno)));
    if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
      const int error = errno;
      const std::string holder = PidIn(fd_);
      ::close(fd_);
      fd_ = -1;
      if (error == EWOULDBLOCK) ThrowFileError(target, fmt::format("is being written by another run (pid {})", holder));
      ThrowFileError(target, fmt::format("cannot lock {}: {}", lock_file_.string(), std::strerror(error)));
    }
    struct stat held {}, named {};
    if (::fstat(fd_, &held) == 0 && ::stat(lock_file_.c_str(), &named) == 0 && held.st_dev == named.st_dev &&
        held.st_ino == named.st_ino)
      break;
    ::close(fd_);
    fd_ = -1;
    if (attempt == 100) ThrowFileError(target, "cannot take the lock " + lock_file_.string() + " (it keeps changing)");
  }
  // The pid is only for another run's message: a lock whose file could not take it still excludes.
  const std::string pid = std::to_string(static_cast<long>(::getpid())) + "\n";
  if (::ftruncate(fd_, 0) == 0) (void)!::pwrite(fd_, pid.data(), pid.size(), 0);
}

OutputLock::~OutputLock() {
  if (fd_ < 0) return;
  ::unlink(lock_file_.c_str());  // while still held: a waiting claim then finds the file gone and retries
  ::close(fd_);
}

bool IsPartialDirectoryOf(const std::string& name, const std::string& target_name) {
  const std::string legacy = target_name + ".partial";
  if (name == legacy) return true;
  if (name.rfind(legacy + "-", 0) != 0) return false;
  const std::string suffix = name.substr(legacy.size() + 1);  // PID-N
  const std::size_t dash = suffix.find('-');
  auto digits = [](const std::string& s) {
    return !s.empty() && std::all_of(s.begin(), s.end(), [](char c) { return std::isdigit(c) != 0; });
  };
  return dash != std::string::npos && digits(suffix.substr(0, dash)) && digits(suffix.substr(dash + 1));
}

namespace {

fs::path PrepareTarget(const fs::path& requested) {
  const fs::path target = ResolveOutputDirectory(requested);
  // The lock file and the partial directory lie beside the target: its parent must exist.
  const fs::path parent = target.has_parent_path() ? target.parent_path() : fs::path(".");
  std::error_code ec;
  if (fs::exists(parent, ec) && !fs::is_directory(parent, ec))
    ThrowFileError(requested, "cannot create the output directory: " + parent.string() + " is not a directory");
  fs::create_directories(parent, ec);
  if (ec) ThrowFileError(requested, "cannot create the output directory: " + ec.message());
  return target;
}

}  // namespace

StagedDirectory::StagedDirectory(const fs::path& target) : target_(PrepareTarget(target)), lock_(target_) {
  const fs::path parent = target_.has_parent_path() ? target_.parent_path() : fs::path(".");
  const std::string name = target_.filename().string();
  std::error_code ec;
  // Under the lock no other run writes into a partial directory of this target: any there is stale.
  for (const auto& entry : fs::directory_iterator(parent, ec))
    if (IsPartialDirectoryOf(entry.path().filename().string(), name)) fs::remove_all(entry.path(), ec);
  static std::atomic<int> counter{0};
  partial_ = target_.string() + fmt::format(".partial-{}-{}", static_cast<long>(::getpid()), counter++);
  fs::create_directory(partial_, ec);
  if (ec) ThrowFileError(target_, "cannot create the output directory " + partial_.string() + ": " + ec.message());
}

StagedDirectory::~StagedDirectory() {
  if (committed_) return;
  std::error_code ec;
  fs::remove_all(partial_, ec);  // never leave a half-written output behind
}

void StagedDirectory::Commit() {
  CommitDirectory(partial_, target_);
  committed_ = true;
}

}  // namespace hdrslam
