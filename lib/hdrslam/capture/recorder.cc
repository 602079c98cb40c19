// The capture loop and the calibration captures. Each frame is committed in a fixed order: its images are
// written atomically, then one line per index file is appended and flushed (and fsync'ed), so whatever stops
// the loop leaves a sequence directory that ReadSequence accepts, one frame shorter at worst.
#include "hdrslam/capture/recorder.h"

#include <fcntl.h>
#include <unistd.h>

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <array>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <exception>
#include <limits>
#include <optional>
#include <vector>

#include "hdrslam/io/camera.h"
#include "hdrslam/io/image_io.h"
#include "hdrslam/util/check_options.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/output_paths.h"
#include "hdrslam/util/progress.h"
#include "hdrslam/util/timer.h"

namespace hdrslam {
namespace {
namespace fs = std::filesystem;

// An index file kept open for appending: every line is written with one flush and synced, so a crash loses
// at most the line being written (a torn last line, which the readers drop).
class IndexFile {
 public:
  IndexFile(fs::path path, const std::string& header) : path_(std::move(path)) {
    file_ = std::fopen(path_.c_str(), "w");
    if (file_ == nullptr) ThrowFileError(path_, fmt::format("cannot create: {}", std::strerror(errno)));
    Append(header);
  }
  ~IndexFile() {
    if (file_ != nullptr) std::fclose(file_);
  }
  IndexFile(const IndexFile&) = delete;
  IndexFile& operator=(const IndexFile&) = delete;

  void Append(const std::string& lines) {
    if (std::fputs(lines.c_str(), file_) < 0 || std::fflush(file_) != 0)
      ThrowFileError(path_, fmt::format("write failed: {}", std::strerror(errno)));
    ::fsync(::fileno(file_));  // best effort: some file systems cannot sync, which is not an error
  }

 private:
  fs::path path_;
  std::FILE* file_ = nullptr;
};

void CreateDirectory(const fs::path& directory) {
  std::error_code ec;
  if (fs::exists(directory, ec) && !fs::is_directory(directory, ec))
    ThrowFileError(directory, "exists and is not a directory");
  fs::create_directories(directory, ec);
  if (ec) ThrowFileError(directory, "cannot create the output directory: " + ec.message());
  if (::access(directory.c_str(), W_OK) != 0) ThrowFileError(directory, "output directory is not writable");
}

// The recording's directory, symlinks followed; it must neither be nor contain what the source reads.
fs::path PrepareDirectory(const fs::path& directory, const FrameSource& source) {
  const fs::path resolved = ResolveOutputDirectory(directory);
  CheckNotAnInput(resolved, source.files(), OutputKind::kDirectory);
  std::error_code ec;
  fs::create_directories(resolved.has_parent_path() ? resolved.parent_path() : fs::path("."), ec);  // for the lock
  return resolved;
}

// What a capture creates in its directory before the first frame is recorded (camera.yaml, truth/, the index
// files but rgb.txt), removed again if the capture fails before that frame, so that a failed start (a full disk,
// a source that cannot grab) leaves the directory as it found it: the directory itself (and the parents created
// with it) if it did not exist, else only the entries that were not there before; an entry that existed is never
// touched. Removal happens in the destructor during an exception's unwinding, after the index files have closed.
class StartCleanup {
 public:
  explicit StartCleanup(const fs::path& directory) : exceptions_(std::uncaught_exceptions()) {
    fs::path path = fs::absolute(directory).lexically_normal();
    if (!path.has_filename()) path = path.parent_path();  // "seq/"
    std::error_code ec;
    for (fs::path p = path; !p.empty() && !fs::exists(fs::symlink_status(p, ec)); p = p.parent_path()) {
      created_ = p;  // the topmost ancestor that does not exist yet
      if (p == p.parent_path()) break;
    }
    if (created_.empty() && fs::is_directory(path, ec)) {
      directory_ = path;
      for (const auto& entry : fs::directory_iterator(path, ec)) before_.push_back(entry.path().filename());
    }
  }
  ~StartCleanup() {
    if (recorded_ || std::uncaught_exceptions() == exceptions_) return;
    std::error_code ec;
    if (!created_.empty()) {
      fs::remove_all(created_, ec);
      return;
    }
    if (directory_.empty()) return;
    std::vector<fs::path> added;
    for (const auto& entry : fs::directory_iterator(directory_, ec))
      if (std::find(before_.begin(), before_.end(), entry.path().filename()) == before_.end())
        added.push_back(entry.path());
    for (const fs::path& path : added) fs::remove_all(path, ec);
  }
  StartCleanup(const StartCleanup&) = delete;
  StartCleanup& operator=(const StartCleanup&) = delete;

  void FrameRecorded() { recorded_ = true; }

 private:
  int exceptions_;
  fs::path created_;              // removed whole
  fs::path directory_;            // existed: only the entries not in before_ are removed
  std::vector<fs::path> before_;  // its entries' names at the start
  bool recorded_ = false;
};

// Running statistics of the exposures actually used.
struct ExposureStats {
  int frames = 0;
  double sum_ms = 0.0;
  double min_ms = std::numeric_limits<double>::infinity();
  double max_ms = 0.0;
  void Add(double exposure_ms) {
    ++frames;
    sum_ms += exposure_ms;
    min_ms = std::min(min_ms, exposure_ms);
    max_ms = std::max(max_ms, exposure_ms);
  }
};

// Writes one sequence directory frame by frame (docs/formats.md, "Sequence directory" and "Capture log").
class SequenceWriter {
 public:
  SequenceWriter(const fs::path& directory, const FrameSource& source, bool write_depth)
      : cleanup_(directory),
        directory_(PrepareDirectory(directory, source)),
        lock_(directory_),
        depth_(source.info().has_depth && write_depth),
        poses_(source.info().has_poses) {
    const SourceInfo& info = source.info();
    CreateDirectory(directory_);
    const fs::path rgb_index = directory_ / "rgb.txt";
    std::error_code ec;
    if (fs::exists(rgb_index, ec))
      ThrowFileError(rgb_index, "a recording already exists here; refusing to overwrite it (choose a new directory)");
    // The source's ground truth (synthetic: scene, true CRF and vignetting) first, so camera.yaml can point at it.
    WriteCameraYaml(directory_ / "camera.yaml", source.WriteGroundTruth(directory_).value_or(info.camera));
    for (const char* sub : {"rgb", "depth"}) {
      if (std::string(sub) == "depth" && !depth_) continue;
      fs::create_directories(directory_ / sub, ec);
      if (ec) ThrowFileError(directory_ / sub, "cannot create directory: " + ec.message());
    }
    const std::string provenance = "# recorded by hdrslam from " + info.description + "\n";
    depth_index_.emplace(directory_ / "depth.txt", "# depth images\n" + provenance + "# timestamp filename\n");
    exposure_index_.emplace(directory_ / "exposure.txt", "# timestamp exposure_ms gain\n");
    if (poses_)
      groundtruth_index_.emplace(directory_ / "groundtruth.txt",
                                 "# timestamp tx ty tz qx qy qz qw\n"
                                 "# camera-to-world, camera axes x right, y down, z forward\n");
    log_index_.emplace(directory_ / "capture_log.txt",
                       "# exposure requested by the controller vs used by the camera; clamped: 1 if the request "
                       "was outside the source's limits\n# timestamp requested_ms requested_gain used_ms used_gain "
                       "clamped\n");
    rgb_header_ = "# color images\n" + provenance + "# timestamp filename\n";
  }

  // `requested` is the controller's request (before clamping); the frame carries what was used.
  void Write(const CapturedFrame& frame, const ExposureRequest& requested, bool clamped) {
    const std::string stamp = fmt::format("{:.6f}", frame.timestamp);
    const double written = std::stod(stamp);
    if (!std::isfinite(frame.timestamp) || (last_stamp_ && !(written > *last_stamp_)))
      throw Error(fmt::format("{}: the source returned timestamp {} after {:.6f}; timestamps must increase (1 us "
                              "resolution)", directory_.string(), stamp, last_stamp_.value_or(0.0)));
    HDRSLAM_CHECK(frame.rgb.type() == CV_8UC3, "{}: frame {} is not an 8-bit RGB image", directory_.string(), stamp);
    HDRSLAM_CHECK(std::isfinite(frame.exposure_ms) && frame.exposure_ms > 0.0 && std::isfinite(frame.gain) &&
                      frame.gain > 0.0,
                  "{}: frame {} has exposure {} ms and gain {}; both must be > 0", directory_.string(), stamp,
                  frame.exposure_ms, frame.gain);
    const std::string rgb_name = "rgb/" + stamp + ".png";
    WriteImage(directory_ / rgb_name, frame.rgb);
    const bool with_depth = depth_ && !frame.depth.empty();
    const std::string depth_name = "depth/" + stamp + ".png";
    if (with_depth) {
      HDRSLAM_CHECK(frame.depth.type() == CV_16UC1, "{}: depth of frame {} is not 16-bit single-channel",
                    directory_.string(), stamp);
      WriteImage(directory_ / depth_name, frame.depth);
    }
    // Images are in place; now the index lines, rgb.txt first as in the directory's layout. rgb.txt is created
    // with the first frame: a start that fails before it leaves no "recording" in the way of a retry.
    if (!rgb_index_) rgb_index_.emplace(directory_ / "rgb.txt", rgb_header_);
    rgb_index_->Append(stamp + " " + rgb_name + "\n");
    if (with_depth) depth_index_->Append(stamp + " " + depth_name + "\n");
    exposure_index_->Append(fmt::format("{} {:.9g} {:.9g}\n", stamp, frame.exposure_ms, frame.gain));
    if (poses_ && frame.world_from_camera) {
      const Eigen::Vector3d t = frame.world_from_camera->translation();
      const Eigen::Quaterniond q(frame.world_from_camera->linear());
      groundtruth_index_->Append(fmt::format("{} {:.9g} {:.9g} {:.9g} {:.9g} {:.9g} {:.9g} {:.9g}\n", stamp, t.x(),
                                             t.y(), t.z(), q.x(), q.y(), q.z(), q.w()));
    }
    log_index_->Append(fmt::format("{} {:.9g} {:.9g} {:.9g} {:.9g} {}\n", stamp, requested.exposure_ms,
                                   requested.gain, frame.exposure_ms, frame.gain, clamped ? 1 : 0));
    last_stamp_ = written;
    stats_.Add(frame.exposure_ms);
    cleanup_.FrameRecorded();
  }

  const ExposureStats& stats() const { return stats_; }

 private:
  StartCleanup cleanup_;  // first: constructed before anything is created, destroyed after the index files close
  fs::path directory_;
  OutputLock lock_;  // one recording into a directory at a time; released after the index files are closed
  bool depth_, poses_;
  std::optional<IndexFile> rgb_index_, depth_index_, exposure_index_, groundtruth_index_, log_index_;
  std::string rgb_header_;
  std::optional<double> last_stamp_;
  ExposureStats stats_;
};

bool Stopped(const std::atomic<bool>* stop) { return stop != nullptr && stop->load(); }

// Counts the recorded frames whose request was clamped, and warns once per run.
struct ClampCounter {
  int count = 0;
  void Count(const ExposureRequest& request, const SourceInfo& info) {
    const ExposureRequest result = ClampRequest(request, info);
    if (count == 0)
      spdlog::warn("{}: exposure requests outside the limits [{}, {}] ms x [{}, {}] are clamped (first: {} ms x {})",
                   info.description, info.min_exposure_ms, info.max_exposure_ms, info.min_gain, info.max_gain,
                   request.exposure_ms, request.gain);
    spdlog::debug("clamped request {} ms x {} to {} ms x {}", request.exposure_ms, request.gain, result.exposure_ms,
                  result.gain);
    ++count;
  }
};

RecordResult MakeResult(const SequenceWriter& writer, int clamped, bool interrupted, const Timer& timer) {
  RecordResult result;
  const ExposureStats& stats = writer.stats();
  result.frames = stats.frames;
  result.clamped_requests = clamped;
  result.interrupted = interrupted;
  if (stats.frames > 0) {
    result.mean_exposure_ms = stats.sum_ms / stats.frames;
    result.min_exposure_ms = stats.min_ms;
    result.max_exposure_ms = stats.max_ms;
  }
  result.seconds = timer.ElapsedSeconds();
  return result;
}

// The level that `fraction` of the green values do not exceed.
double GreenPercentile(const cv::Mat& rgb, double fraction) {
  std::array<std::uint64_t, 256> histogram{};
  for (int y = 0; y < rgb.rows; ++y) {
    const cv::Vec3b* row = rgb.ptr<cv::Vec3b>(y);
    for (int x = 0; x < rgb.cols; ++x) ++histogram[row[x][1]];
  }
  const double wanted = fraction * static_cast<double>(rgb.total());
  std::uint64_t cumulative = 0;
  for (int level = 0; level < 256; ++level) {
    cumulative += histogram[level];
    if (static_cast<double>(cumulative) >= wanted) return level;
  }
  return 255.0;
}

}  // namespace

bool RecordOptions::Check() const {
  HDRSLAM_CHECK_OPTION_GE(RecordOptions, max_frames, 0);
  return true;
}

bool StackCaptureOptions::Check() const {
  HDRSLAM_CHECK_OPTION_FINITE_GT(StackCaptureOptions, min_exposure_ms, 0);
  HDRSLAM_CHECK_OPTION_FINITE_GT(StackCaptureOptions, max_exposure_ms, min_exposure_ms);
  HDRSLAM_CHECK_OPTION_GE(StackCaptureOptions, steps, 2);
  HDRSLAM_CHECK_OPTION_GE(StackCaptureOptions, frames_per_step, 1);
  HDRSLAM_CHECK_OPTION_GE(StackCaptureOptions, settle_frames, 0);
  HDRSLAM_CHECK_OPTION_IN(StackCaptureOptions, flat_target_level, 16, 250);
  return true;
}

double StackCaptureOptions::DurationS(double frame_rate_hz) const {
  if (kind == StackKind::kCrf) {
    const int frames = steps * (settle_frames + frames_per_step);
    return (frames + 1) / frame_rate_hz;
  }
  return (16 * (settle_frames + 1) + frames_per_step) / frame_rate_hz;
}

std::string RecordResult::BriefReport() const {
  std::string report = fmt::format("{} frame(s) in {:.1f} s", frames, seconds);
  if (frames > 0)
    report += fmt::format(", exposure mean {:.3g} ms (min {:.3g}, max {:.3g})", mean_exposure_ms, min_exposure_ms,
                          max_exposure_ms);
  if (clamped_requests > 0) report += fmt::format(", {} request(s) clamped to the source's limits", clamped_requests);
  if (interrupted) report += ", interrupted";
  return report;
}

RecordResult RecordSequence(FrameSource& source, ExposureController& controller, const fs::path& directory,
                            const RecordOptions& options) {
  options.Check();
  const SourceInfo& info = source.info();
  Timer timer;
  SequenceWriter writer(directory, source, options.write_depth);
  std::optional<int> total;
  if (options.max_frames > 0) total = options.max_frames;
  if (info.num_frames) total = total ? std::min(*total, *info.num_frames) : *info.num_frames;
  std::optional<Progress> progress;
  if (total) progress.emplace("recording " + directory.filename().string(), static_cast<std::size_t>(*total));

  ClampCounter clamps;
  bool interrupted = false;
  ExposureRequest request = controller.Initial(info);
  CapturedFrame frame;
  while (options.max_frames == 0 || writer.stats().frames < options.max_frames) {
    if (Stopped(options.stop)) {
      interrupted = true;
      break;
    }
    bool clamped = false;
    const ExposureRequest asked = ClampRequest(request, info, &clamped);
    if (!source.Grab(asked, &frame)) break;
    frame.requested = request;
    writer.Write(frame, request, clamped);
    if (clamped) clamps.Count(request, info);
    if (progress) progress->Step();
    request = controller.Next(frame, info);
  }
  if (!interrupted && Stopped(options.stop)) interrupted = true;
  if (progress) progress->Done();
  RecordResult result = MakeResult(writer, clamps.count, interrupted, timer);
  spdlog::info("{}: {}", directory.string(), result.BriefReport());
  return result;
}

RecordResult RecordStack(FrameSource& source, const fs::path& directory, const StackCaptureOptions& options) {
  options.Check();
  const SourceInfo& info = source.info();
  Timer timer;
  SequenceWriter writer(directory, source, true);
  ClampCounter clamps;
  bool interrupted = false;
  CapturedFrame frame;

  // Asks for `request`, drops `settle_frames` frames; false when the source ended or the stop flag is set.
  auto settle = [&](const ExposureRequest& request, bool* clamped) {
    const ExposureRequest asked = ClampRequest(request, info, clamped);
    for (int i = 0; i < options.settle_frames; ++i)
      if (Stopped(options.stop) || !source.Grab(asked, &frame)) return std::optional<ExposureRequest>();
    return std::optional<ExposureRequest>(asked);
  };
  // Records `count` frames at `request`; false when the source ended or the stop flag is set.
  auto record = [&](const ExposureRequest& request, const ExposureRequest& asked, bool clamped, int count) {
    for (int i = 0; i < count; ++i) {
      if (Stopped(options.stop) || !source.Grab(asked, &frame)) return false;
      frame.requested = request;
      writer.Write(frame, request, clamped);
      if (clamped) clamps.Count(request, info);
    }
    return true;
  };

  if (options.kind == StackKind::kCrf) {
    const double low = std::clamp(options.min_exposure_ms, info.min_exposure_ms, info.max_exposure_ms);
    const double high = std::clamp(options.max_exposure_ms, info.min_exposure_ms, info.max_exposure_ms);
    if (low != options.min_exposure_ms || high != options.max_exposure_ms)
      spdlog::warn("{}: the sweep {}..{} ms is clamped to the camera's limits: {}..{} ms", info.description,
                   options.min_exposure_ms, options.max_exposure_ms, low, high);
    if (!(high > low))
      throw Error(fmt::format("{}: the exposure sweep {}..{} ms is empty within the camera's limits [{}, {}] ms",
                              info.description, options.min_exposure_ms, options.max_exposure_ms,
                              info.min_exposure_ms, info.max_exposure_ms));
    Progress progress("exposure stack", static_cast<std::size_t>(options.steps));
    for (int step = 0; step < options.steps; ++step) {
      const double t = static_cast<double>(step) / (options.steps - 1);
      const ExposureRequest request{low * std::pow(high / low, t), info.min_gain};
      bool clamped = false;
      const auto asked = settle(request, &clamped);
      if (!asked || !record(request, *asked, clamped, options.frames_per_step)) break;
      progress.Step();
    }
  } else {
    // Flat field: proportional steps on the 99th percentile of green until it is near the target.
    constexpr int kMaxIterations = 12;
    constexpr double kTolerance = 0.03;  // relative
    ExposureRequest request{std::clamp(std::sqrt(info.min_exposure_ms * info.max_exposure_ms), info.min_exposure_ms,
                                       info.max_exposure_ms),
                            info.min_gain};
    bool ok = true;
    for (int iteration = 0; iteration < kMaxIterations && ok; ++iteration) {
      bool clamped = false;
      const auto asked = settle(request, &clamped);
      if (!asked || Stopped(options.stop) || !source.Grab(*asked, &frame)) {
        ok = false;
        break;
      }
      const double p99 = std::max(1.0, GreenPercentile(frame.rgb, 0.99));
      spdlog::debug("flat field: {:.4g} ms -> 99th percentile of green {}", frame.exposure_ms, p99);
      if (std::abs(p99 - options.flat_target_level) <= kTolerance * options.flat_target_level) break;
      double factor = options.flat_target_level / p99;
      if (p99 >= 254.0) factor = std::min(factor, 0.5);  // saturated: the true level is unknown
      const ExposureRequest next = ClampRequest({frame.exposure_ms * factor, info.min_gain}, info);
      if (next.exposure_ms == request.exposure_ms) break;  // at a limit
      request = next;
    }
    if (ok) {
      bool clamped = false;
      if (const auto asked = settle(request, &clamped)) record(request, *asked, clamped, options.frames_per_step);
    }
  }
  interrupted = Stopped(options.stop);
  const int expected = options.kind == StackKind::kCrf ? options.steps * options.frames_per_step
                                                       : options.frames_per_step;
  if (!interrupted && writer.stats().frames < expected)
    spdlog::warn("{}: the source ended after {} of {} frames; the capture is incomplete", directory.string(),
                 writer.stats().frames, expected);
  RecordResult result = MakeResult(writer, clamps.count, interrupted, timer);
  spdlog::info("{}: {}", directory.string(), result.BriefReport());
  return result;
}

}  // namespace hdrslam
