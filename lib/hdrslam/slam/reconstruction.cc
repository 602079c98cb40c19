#include "hdrslam/slam/reconstruction.h"

#include <sys/resource.h>
#include <unistd.h>

#include <cmath>
#include <ctime>
#include <optional>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "hdrslam/io/image_io.h"
#include "hdrslam/io/trajectory.h"
#include "hdrslam/slam/surfel_ply.h"
#include "hdrslam/util/atomic_file.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/progress.h"
#include "hdrslam/util/timer.h"

namespace hdrslam {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

double PeakMemoryMib() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return static_cast<double>(usage.ru_maxrss) / 1024.0;  // Linux reports KiB
}

json FrameJson(const FrameReport& r) {
  json frame = {{"index", r.index},
                {"timestamp", r.timestamp},
                {"exposure_ms", r.exposure_ms},
                {"exposure_estimated", r.exposure_estimated},
                {"gain", r.gain},
                {"tracking",
                 {{"ok", r.tracking.ok},
                  {"failure", r.tracking.failure},
                  {"icp_inliers", r.tracking.icp_inliers},
                  {"inlier_ratio", r.tracking.inlier_ratio},
                  {"icp_rmse_m", r.tracking.icp_rmse_m},
                  {"photometric_inliers", r.tracking.photometric_inliers},
                  {"photometric_rmse_log2", r.tracking.photometric_rmse},
                  {"iterations", r.tracking.iterations}}},
                {"fused", r.fused},
                {"fusion", {{"merged", r.fusion.merged}, {"added", r.fusion.added}, {"removed", r.fusion.removed}}},
                {"surfels", r.surfels},
                {"control",
                 {{"decision", ToString(r.control.decision)},
                  {"next_exposure_ms", r.control.next_exposure_ms},
                  {"saturated_pixels", r.control.saturated_pixels},
                  {"signed_sum", r.control.signed_sum},
                  {"weight_sum", r.control.weight_sum}}},
                {"ms",
                 {{"preprocess", r.timings.preprocess},
                  {"track", r.timings.track},
                  {"fuse", r.timings.fuse},
                  {"predict", r.timings.predict},
                  {"control", r.timings.control},
                  {"total", r.timings.total}}}};
  if (r.exposure_estimated)
    frame["exposure_estimate"] = {{"ok", r.exposure_estimate.ok},
                                  {"pixels", r.exposure_estimate.pixels},
                                  {"spread_stops", r.exposure_estimate.spread}};
  return frame;
}

// OUTDIR.partial/ -> OUTDIR, replacing an existing OUTDIR only after the new one is complete.
void CommitDirectory(const fs::path& partial, const fs::path& output, bool overwrite) {
  std::error_code ec;
  if (fs::exists(output)) {
    HDRSLAM_CHECK(overwrite, "{}: exists (use --overwrite to replace it)", output.string());
    // A name of our own beside OUTDIR (never a user's directory), and the previous output restored on failure.
    fs::path old;
    for (int k = 0;; ++k) {
      old = output.string() + fmt::format(".replaced-{}-{}", static_cast<long>(getpid()), k);
      if (!fs::exists(old)) break;
    }
    fs::rename(output, old, ec);
    if (ec) ThrowFileError(output, "cannot move the previous output aside: " + ec.message());
    fs::rename(partial, output, ec);
    if (ec) {
      std::error_code restore;
      fs::rename(old, output, restore);
      ThrowFileError(output, "cannot rename " + partial.string() + " into place: " + ec.message());
    }
    fs::remove_all(old, ec);
    return;
  }
  fs::rename(partial, output, ec);
  if (ec) ThrowFileError(output, "cannot rename " + partial.string() + " into place: " + ec.message());
}

ReconstructionSummary ReconstructInto(const RgbdStream& stream, const InverseResponse& crf,
                                      const VignettingMap& vignetting, const ReconstructionOptions& options,
                                      const fs::path& output_directory, const fs::path& partial,
                                      const std::atomic<bool>* stop);

}  // namespace

const char* ToString(WorldFrame world) { return world == WorldFrame::kGroundTruth ? "groundtruth" : "first"; }

WorldFrame WorldFrameFromString(const std::string& name) {
  if (name == "first") return WorldFrame::kFirstCamera;
  if (name == "groundtruth") return WorldFrame::kGroundTruth;
  throw Error(fmt::format("unknown world frame '{}' (choose first or groundtruth)", name));
}

bool ReconstructionOptions::Check() const {
  slam.Check();
  HDRSLAM_CHECK(max_frames >= 0, "reconstruction options: max_frames must be >= 0 (got {})", max_frames);
  return true;
}

std::string ReconstructionSummary::BriefReport() const {
  return fmt::format(
      "{} frames ({} fused, {} rejected, {} skipped{}) in {:.1f} s = {:.2f} frames/s; {} surfels ({} written, {:.1f}% "
      "valid colour), {:.0f} bytes/surfel, peak memory {:.0f} MiB",
      frames, frames_fused, frames_rejected, frames_skipped, interrupted ? ", interrupted" : "", seconds,
      frames_per_second, surfels, surfels_written, 100.0 * valid_colour_fraction, bytes_per_surfel, peak_memory_mib);
}

ReconstructionSummary Reconstruct(const RgbdStream& stream, const InverseResponse& crf, const VignettingMap& vignetting,
                                  const ReconstructionOptions& options, const fs::path& output_directory,
                                  const std::atomic<bool>* stop) {
  // "model/" names the directory "model": without the trailing separator, or OUTDIR.partial would be model/.partial,
  // inside the output, which then exists when it is committed.
  // Only trailing separators are stripped (lexical normalisation would also fold "link/.." where link is a symlink).
  fs::path output = output_directory;
  while (!output.has_filename() && output.has_relative_path()) output = output.parent_path();
  const fs::path partial = output.string() + ".partial";
  try {
    return ReconstructInto(stream, crf, vignetting, options, output, partial, stop);
  } catch (...) {
    std::error_code ec;
    fs::remove_all(partial, ec);  // never leave a half-written output behind
    throw;
  }
}

namespace {

ReconstructionSummary ReconstructInto(const RgbdStream& stream, const InverseResponse& crf,
                                      const VignettingMap& vignetting, const ReconstructionOptions& options,
                                      const fs::path& output_directory, const fs::path& partial,
                                      const std::atomic<bool>* stop) {
  options.Check();
  if (fs::exists(output_directory) && !options.overwrite)
    ThrowFileError(output_directory, "exists (use --overwrite to replace it)");
  const int total = options.max_frames > 0 ? std::min(options.max_frames, stream.size()) : stream.size();

  DenseSlam slam(stream.camera(), crf, vignetting, options.slam);
  std::vector<StreamFrame> preloaded;
  if (options.preload) {
    Progress reading("reading frames", static_cast<std::size_t>(total));
    for (int i = 0; i < total; ++i) {
      std::string problem;
      preloaded.push_back(stream.Read(i, &problem));
      if (!problem.empty()) preloaded.back().name = "!" + problem;  // marks the frame unusable
      reading.Step();
    }
  }

  std::error_code ec;
  fs::remove_all(partial, ec);
  fs::create_directories(partial, ec);
  if (ec) ThrowFileError(partial, "cannot create the output directory: " + ec.message());
  if (options.write_predictions) fs::create_directories(partial / "predictions");

  ReconstructionSummary summary;
  json frames = json::array();
  std::vector<StampedPose> trajectory;
  std::vector<std::string> skipped;
  double processing_s = 0.0, processing_cpu_s = 0.0;
  StageTimings sum;
  {
    Progress progress("reconstructing", static_cast<std::size_t>(total), "frames");
    for (int i = 0; i < total; ++i) {
      if (stop && stop->load()) {
        summary.interrupted = true;
        spdlog::warn("interrupted after {} of {} frames; writing the outputs of the frames done", i, total);
        break;
      }
      std::string problem;
      StreamFrame frame = options.preload ? std::move(preloaded[i]) : stream.Read(i, &problem);
      if (options.preload && !frame.name.empty() && frame.name[0] == '!') problem = frame.name.substr(1);
      if (problem.empty() && cv::countNonZero(frame.input.depth) == 0)
        problem = fmt::format("frame {} ({}): the depth image is empty (all zero)", i, frame.name);
      if (!problem.empty()) {
        spdlog::warn("skipping frame {}: {}", i, problem);
        skipped.push_back(problem);
        ++summary.frames_skipped;
        progress.Step();
        continue;
      }
      if (slam.frames_processed() == 0 && options.world == WorldFrame::kGroundTruth) {
        if (!frame.groundtruth)
          throw Error(fmt::format("--world groundtruth: groundtruth.txt has no pose for the first frame ({})",
                                  frame.name));
        slam.SetFirstPose(*frame.groundtruth);
      }
      const Timer timer;
      const std::clock_t cpu_start = std::clock();  // CPU time of the process, all threads
      const FrameReport report = slam.ProcessFrame(frame.input);
      processing_s += timer.ElapsedSeconds();
      processing_cpu_s += static_cast<double>(std::clock() - cpu_start) / CLOCKS_PER_SEC;
      spdlog::debug("{}", report.BriefReport());
      if (!report.tracking.ok) spdlog::warn("frame {}: tracking rejected ({}); not fused", i, report.tracking.failure);
      ++summary.frames;
      if (report.fused) {
        ++summary.frames_fused;
        trajectory.push_back({report.timestamp, report.tracking.world_from_camera});
      } else {
        ++summary.frames_rejected;
      }
      sum.preprocess += report.timings.preprocess;
      sum.track += report.timings.track;
      sum.fuse += report.timings.fuse;
      sum.predict += report.timings.predict;
      sum.control += report.timings.control;
      sum.total += report.timings.total;
      frames.push_back(FrameJson(report));
      if (options.write_predictions) {
        WriteImage(partial / "predictions" / fmt::format("saturation_{:06d}.exr", i), slam.prediction().saturation);
        WriteImage(partial / "predictions" / fmt::format("radiance_{:06d}.exr", i), slam.prediction().radiance);
      }
      progress.Step();
    }
  }
  HDRSLAM_CHECK(summary.frames > 0 || summary.interrupted, "{}: no frame could be processed ({} skipped)",
                stream.description(), summary.frames_skipped);

  const SurfelMap& map = slam.map();
  summary.seconds = processing_s;
  summary.cpu_seconds = processing_cpu_s;
  summary.frames_per_second = processing_s > 0 ? summary.frames / processing_s : 0.0;
  summary.surfels = map.size();
  summary.bytes_per_surfel = static_cast<double>(SurfelMap::kBytesPerSurfel);
  const double n = std::max(summary.frames, 1);
  summary.mean_ms = {sum.preprocess / n, sum.track / n, sum.fuse / n, sum.predict / n, sum.control / n, sum.total / n};

  SurfelPlyOptions ply;
  ply.all = options.all_surfels;
  ply.min_weight = options.slam.fusion.stable_weight;
  const SurfelPlyWriteResult written = WriteSurfelPly(partial / "model.ply", map, ply);
  summary.surfels_written = written.written;
  summary.valid_colour_fraction = written.valid_fraction();
  WriteTumTrajectory(partial / "trajectory.txt", trajectory);
  summary.peak_memory_mib = PeakMemoryMib();

  const json report = {
      {"input", stream.description()},
      {"colour", ToString(options.slam.fusion.colour)},
      {"world", ToString(options.world)},
      {"summary",
       {{"frames", summary.frames},
        {"frames_fused", summary.frames_fused},
        {"frames_rejected", summary.frames_rejected},
        {"frames_skipped", summary.frames_skipped},
        {"skipped", skipped},
        {"interrupted", summary.interrupted},
        {"seconds", summary.seconds},
        {"cpu_seconds", summary.cpu_seconds},
        {"frames_per_second", summary.frames_per_second},
        {"surfels", summary.surfels},
        {"surfels_written", summary.surfels_written},
        {"bytes_per_surfel", summary.bytes_per_surfel},
        {"map_bytes", map.bytes()},
        {"peak_memory_mib", summary.peak_memory_mib},
        {"valid_colour_fraction", summary.valid_colour_fraction},
        {"mean_ms",
         {{"preprocess", summary.mean_ms.preprocess},
          {"track", summary.mean_ms.track},
          {"fuse", summary.mean_ms.fuse},
          {"predict", summary.mean_ms.predict},
          {"control", summary.mean_ms.control},
          {"total", summary.mean_ms.total}}}}},
      {"frames", frames}};
  WriteTextFileAtomic(partial / "report.json", report.dump(1) + "\n");  // last: its presence marks completion
  CommitDirectory(partial, output_directory, options.overwrite);
  return summary;
}

}  // namespace
}  // namespace hdrslam
