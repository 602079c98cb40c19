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
  // The temporary keeps the target's extension, so writers that choose a format by extension still work.
  explicit AtomicFile(std::filesystem::path target);
  ~AtomicFile();  // removes the temporary unless Commit() succeeded
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;

  const std::filesystem::path& temp_path() const { return temp_; }
  const std::filesystem::path& target() const { return target_; }
  void Commit();  // renames temp -> target; throws hdrslam::Error naming the target on failure

 private:
  std::filesystem::path target_;
  std::filesystem::path temp_;
  bool committed_ = false;
};

// Several outputs of one run: each is written to its own temporary, and all are renamed into place only
// after every one was written, so a failure half-way leaves none of them (and no temporaries).
class AtomicOutputs {
 public:
  // Checks the target's directory and returns the temporary path to write it to. An empty target (an
  // optional output not asked for) is returned as is and not registered.
  std::filesystem::path Add(const std::filesystem::path& target);
  void CommitAll();

 private:
  std::vector<std::unique_ptr<AtomicFile>> files_;
};

// Writes `contents` to `path` atomically.
void WriteTextFileAtomic(const std::filesystem::path& path, const std::string& contents);

// Calls write(temp_path) and commits; the temporary is removed if write throws.
void WriteFileAtomic(const std::filesystem::path& path, const std::function<void(const std::filesystem::path&)>& write);

// Throws hdrslam::Error naming `path` if its directory does not exist or is not writable.
void CheckOutputPath(const std::filesystem::path& path);

}  // namespace hdrslam
