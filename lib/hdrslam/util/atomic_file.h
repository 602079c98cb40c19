// Crash-safe outputs: write to a hidden temporary name beside the target, rename over it at the end.
// An output is either the previous complete file or the new complete one, never a torn file.
#pragma once

#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace hdrslam {

class AtomicFile {
 public:
  // The temporary keeps the target's extension, so writers that choose a format by extension still work. A
  // symlinked target is followed (the link's target is replaced, the link kept); a target that exists and is no
  // regular file (a device, FIFO, socket, directory) is an error naming it (util/output_paths.h).
  explicit AtomicFile(const std::filesystem::path& target);
  ~AtomicFile();  // removes the temporary unless Commit() succeeded
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;

  const std::filesystem::path& temp_path() const { return temp_; }
  const std::filesystem::path& target() const { return target_; }  // the symlink-resolved target
  void Commit();  // renames temp -> target; throws hdrslam::Error naming the target on failure

 private:
  std::filesystem::path requested_;  // as the caller named it, for messages
  std::filesystem::path target_;
  std::filesystem::path temp_;
  bool committed_ = false;
};

// Several outputs of one run: each is written to its own temporary, and all are renamed into place only
// after every one was written, so a failure half-way leaves none of them (and no temporaries).
// A tool's outputs follow util/output_paths.h: each must not be one of the run's `inputs` (--overwrite never
// overrides that), and an existing one is refused unless `overwrite`.
class AtomicOutputs {
 public:
  AtomicOutputs() = default;  // existing regular files are replaced; no inputs known
  AtomicOutputs(bool overwrite, std::vector<std::filesystem::path> inputs)
      : overwrite_(overwrite), inputs_(std::move(inputs)) {}
  // Checks the target (its directory, its type, the rules above) and returns the temporary path to write it to.
  // An empty target (an optional output not asked for) is returned as is and not registered.
  std::filesystem::path Add(const std::filesystem::path& target);
  void CommitAll();

 private:
  bool overwrite_ = true;
  std::vector<std::filesystem::path> inputs_;
  std::vector<std::unique_ptr<AtomicFile>> files_;
};

// The output whose temporary `path` is (while its AtomicFile lives; followed through nested temporaries), else
// `path`: ThrowFileError names the output a user asked for, not the hidden name it is being written under.
std::filesystem::path OutputNamed(const std::filesystem::path& path);

// Writes `contents` to `path` atomically.
void WriteTextFileAtomic(const std::filesystem::path& path, const std::string& contents);

// Calls write(temp_path) and commits; the temporary is removed if write throws.
void WriteFileAtomic(const std::filesystem::path& path, const std::function<void(const std::filesystem::path&)>& write);

// Throws hdrslam::Error naming `path` if its directory does not exist or is not writable, or if `path` exists
// and is not a regular file (after following symlinks; util/output_paths.h).
void CheckOutputPath(const std::filesystem::path& path);

// `directory` without trailing separators ("out/" -> "out"), so that OUTDIR.partial lies beside it, not inside.
std::filesystem::path WithoutTrailingSeparators(const std::filesystem::path& directory);
// Moves the complete directory `staged` to `target`. An existing `target` is swapped with it in one atomic step
// (renameat2 RENAME_EXCHANGE) and the old contents, now under `staged`, are removed: at every instant `target`
// names a complete directory, the old or the new one, and a kill at any point leaves at worst a stale `staged`
// (removed by the next run). Where the file system cannot exchange, the old `target` is renamed aside to
// TARGET.replaced-PID-N first; a kill between the two renames then leaves the previous output complete under that
// name (rename it back). Throws hdrslam::Error naming `target` on failure, the previous `target` untouched.
void CommitDirectory(const std::filesystem::path& staged, const std::filesystem::path& target);

}  // namespace hdrslam
