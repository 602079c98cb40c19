// The rules every output follows, so that writing one never destroys data (docs/hardening.md, "Outputs"):
// - only regular files are replaced; a symlink's target is written, never the link; a device, FIFO, socket or a
//   directory where a file is meant is an error naming the path;
// - an output never is, and a directory that a run replaces whole never contains, one of the run's inputs
//   (compared as real paths, so a symlink cannot hide the overlap; --overwrite never overrides this);
// - an output directory is written by one run at a time: OUTDIR.lock is held from the start to the commit, and the
//   contents go to a partial directory of this run's own.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

namespace hdrslam {

// The path that `path` finally names once every symlink in the chain at its end is followed (relative links
// against the link's directory); it may not exist yet (a dangling link names its target). A path that is no
// symlink is returned as is. Throws hdrslam::Error naming `path` when the chain loops or is longer than 40 links.
std::filesystem::path FollowSymlinks(const std::filesystem::path& path);

// An output file: FollowSymlinks(path), which must be a regular file or not exist. A directory, device, FIFO or
// socket there is an error naming `path` ("is a character device, not a regular file").
std::filesystem::path ResolveOutputFile(const std::filesystem::path& path);
// An output directory: FollowSymlinks(path), which must be a directory or not exist.
std::filesystem::path ResolveOutputDirectory(const std::filesystem::path& path);

// How an output relates to the run's inputs.
enum class OutputKind {
  kFile,       // replaced: must not be an input
  kDirectory,  // replaced whole (reconstruct's OUTDIR, capture's SEQDIR): must neither be nor contain an input
};

// Throws hdrslam::Error naming `output` when it is one of `inputs`, or (kDirectory) contains one, comparing real
// paths (symlinks resolved, "." and ".." folded). Empty paths in `inputs` are skipped; inputs that do not exist
// are compared as written. An output inside an input directory is allowed (it destroys nothing).
void CheckNotAnInput(const std::filesystem::path& output, const std::vector<std::filesystem::path>& inputs,
                     OutputKind kind);

// Refuses an existing `output` unless `overwrite` ("exists (use --overwrite to replace it)").
void CheckOverwrite(const std::filesystem::path& output, bool overwrite);

// A run's exclusive claim on an output target: an flock(2) on TARGET.lock beside it, held until destruction,
// when the lock file is removed. A second claim on the same target, from this process or another, throws
// hdrslam::Error at once: "TARGET: is being written by another run (pid N)". Claims on different targets in one
// directory never block each other. The lock dies with its process, so a killed run leaves no stale claim (at most
// a stale TARGET.lock file, which the next claim takes over).
class OutputLock {
 public:
  explicit OutputLock(const std::filesystem::path& target);
  ~OutputLock();
  OutputLock(const OutputLock&) = delete;
  OutputLock& operator=(const OutputLock&) = delete;
  const std::filesystem::path& lock_file() const { return lock_file_; }

 private:
  std::filesystem::path lock_file_;
  int fd_ = -1;
};

// TARGET.lock, the lock file of OutputLock.
std::filesystem::path LockFileOf(const std::filesystem::path& target);

// An output directory written as a whole: its contents go to a partial directory of this run's own
// (OUTDIR.partial-PID-N beside OUTDIR) under an OutputLock on OUTDIR, and Commit() moves them into place
// (CommitDirectory: at every instant OUTDIR is the old or the new complete directory). Partial directories of
// OUTDIR that no run holds the lock of are stale (a killed run's) and removed when the lock is taken. Destruction
// without Commit() removes the partial directory; the lock is released either way.
class StagedDirectory {
 public:
  // `target` is followed through symlinks (ResolveOutputDirectory); trailing separators are ignored.
  explicit StagedDirectory(const std::filesystem::path& target);
  ~StagedDirectory();
  StagedDirectory(const StagedDirectory&) = delete;
  StagedDirectory& operator=(const StagedDirectory&) = delete;

  const std::filesystem::path& target() const { return target_; }
  const std::filesystem::path& partial() const { return partial_; }
  // Moves partial() to target() (CommitDirectory). Throws hdrslam::Error naming the target on failure.
  void Commit();
  // For a caller that moved partial()'s contents into place itself: nothing is left to remove.
  void MarkCommitted() { committed_ = true; }

 private:
  std::filesystem::path target_;
  OutputLock lock_;
  std::filesystem::path partial_;
  bool committed_ = false;
};

// Whether `name` (a file name, no directory) is a partial directory of the output named `target_name`: the
// legacy "TARGET.partial" or "TARGET.partial-PID-N".
bool IsPartialDirectoryOf(const std::string& name, const std::string& target_name);

}  // namespace hdrslam
