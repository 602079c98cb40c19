#include "hdrslam/slam/reconstruction.h"

#include <sys/resource.h>

#include <cmath>
#include <ctime>
#include <functional>
#include <memory>
#include <optional>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "hdrslam/io/image_io.h"
#include "hdrslam/io/trajectory.h"
#include "hdrslam/slam/surfel_ply.h"
#include "hdrslam/util/atomic_file.h"
#include "hdrslam/util/check_options.h"
#include "hdrslam/util/enum_names.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/output_paths.h"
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

json FrameJson(const FrameReport& r, bool lost, bool relocalised) {
  json frame = {{"index", r.index},
                {"timestamp", r.timestamp},
                {"skipped", false},
                {"lost", lost},
                {"relocalised", relocalised},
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

json LossJson(const TrackingLoss& loss) {
  return {{"first_frame", loss.first_frame},         {"last_frame", loss.last_frame},
          {"frames", loss.frames},                   {"last_good_frame", loss.last_good_frame},
          {"recovered", loss.recovered},             {"cause", loss.cause}};
}

// Follows tracking losses frame by frame (ReconstructionOptions::max_lost_frames, TrackingLoss) and says so in
// the log: a warning when tracking is lost, when it relocalises, and when the run ends lost.
class LossMonitor {
 public:
  // Frame `index` was not fused; true if it is lost (tracking had started before it).
  bool Lose(int index, const std::string& cause) {
    if (last_good_ < 0) return false;
    if (!open_) {
      open_ = TrackingLoss{index, index, 0, last_good_, false, cause};
      spdlog::warn("tracking lost at frame {} ({}); nothing is fused until a frame relocalises against the model "
                   "at frame {}'s pose",
                   index, cause, last_good_);
    }
    open_->last_frame = index;
    ++open_->frames;
    return true;
  }
  // Frame `index` was fused; true if it ended a loss (relocalised).
  bool Fused(int index, std::vector<TrackingLoss>* losses) {
    last_good_ = index;
    if (!open_) return false;
    open_->recovered = true;
    spdlog::warn("tracking recovered at frame {}: relocalised against the model after {} lost frames ({}-{})", index,
                 open_->frames, open_->first_frame, open_->last_frame);
    losses->push_back(*open_);
    open_.reset();
    return true;
  }
  int open_frames() const { return open_ ? open_->frames : 0; }
  bool tracking_started() const { return last_good_ >= 0; }
  // The run ended: a loss still open is recorded as not recovered.
  void Finish(std::vector<TrackingLoss>* losses) {
    if (!open_) return;
    spdlog::warn("tracking still lost at the end: frames {}-{} ({}) were not fused", open_->first_frame,
                 open_->last_frame, open_->frames);
    losses->push_back(*open_);
    open_.reset();
  }

 private:
  int last_good_ = -1;  // the latest fused frame; -1: tracking has not started
  std::optional<TrackingLoss> open_;
};

ReconstructionSummary ReconstructInto(const RgbdStream& stream, const InverseResponse& crf,
                                      const VignettingMap& vignetting, const ReconstructionOptions& options,
                                      StagedDirectory& staged, const std::atomic<bool>* stop);

json LoopClosureJson(bool enabled, const ReconstructionSummary& summary) {
  json loops = json::array();
  for (const LoopCandidate& loop : summary.loops)
    loops.push_back({{"frame", loop.frame},
                     {"keyframe_frame", loop.keyframe_frame},
                     {"similarity", loop.similarity},
                     {"icp_ok", loop.icp_ok},
                     {"icp_failure", loop.icp_failure},
                     {"inlier_ratio", loop.inlier_ratio},
                     {"icp_rmse_m", loop.icp_rmse_m},
                     {"correction_m", loop.correction_m},
                     {"correction_deg", loop.correction_deg},
                     {"residual_sigma", loop.chi},
                     {"accepted", loop.accepted},
                     {"verdict", loop.verdict}});
  return {{"enabled", enabled},
          {"keyframes", summary.keyframes},
          {"candidates", summary.loop_candidates},
          {"accepted", summary.loops_accepted},
          {"refusion_pass", summary.refusion_pass},
          {"loop_closure_seconds", summary.loop_closure_seconds},
          {"refusion_seconds", summary.refusion_seconds},
          {"total_seconds", summary.total_seconds},
          {"loops", loops}};
}

using FrameReader = std::function<StreamFrame(int index, std::string* problem)>;

// The end of loop closure: injected loops, the pose graph's final optimisation, and, when a loop was accepted,
// the re-fusion pass: a new map from every fused frame at its corrected pose. The tracking pass's map is freed
// first, so the peak memory stays that of one map.
void CloseLoops(const RgbdStream& stream, const InverseResponse& crf, const VignettingMap& vignetting,
                const ReconstructionOptions& options, const FrameReader& read_frame, LoopCloser& closer,
                std::unique_ptr<DenseSlam>* slam, std::vector<StampedPose>* trajectory,
                ReconstructionSummary* summary) {
  const Timer timer;
  for (const ReconstructionOptions::InjectedLoop& loop : options.inject_loops)
    closer.InjectLoop(loop.keyframe_frame, loop.frame, loop.keyframe_from_frame);
  const LoopClosureResult result = closer.Finish();
  summary->keyframes = result.keyframes;
  summary->loops = closer.candidates();
  summary->loop_candidates = static_cast<int>(summary->loops.size());
  summary->loops_accepted = result.loops_accepted;
  summary->loop_closure_seconds = timer.ElapsedSeconds();
  spdlog::info("loop closure: {} keyframes, {} candidates, {} loops accepted; {}", result.keyframes,
               summary->loop_candidates, result.loops_accepted, result.graph.BriefReport());
  if (result.loops_accepted == 0) return;
  const Timer refusion;
  slam->reset();
  *slam = std::make_unique<DenseSlam>(stream.camera(), crf, vignetting, options.slam);
  trajectory->clear();
  Progress progress("re-fusing at the corrected poses", result.corrected.size(), "frames");
  for (const auto& [index, pose] : result.corrected) {
    std::string problem;
    const StreamFrame frame = read_frame(index, &problem);
    HDRSLAM_CHECK(problem.empty(), "re-fusion: frame {} can no longer be used: {}", index, problem);
    (*slam)->ProcessFrameAt(frame.input, pose);
    trajectory->push_back({frame.input.timestamp, pose});
    progress.Step();
  }
  summary->refusion_pass = true;
  summary->refusion_seconds = refusion.ElapsedSeconds();
}

// Global relocalisation of a frame tracking rejected: the ferns' candidates anywhere in the map, verified by ICP
// (LoopCloser::Relocalise); the first that passes is where the frame is tracked from again against the model.
void Relocalise(const LoopCloser& closer, const RgbdInput& input, DenseSlam& slam, FrameReport* report,
                ReconstructionSummary* summary) {
  Relocalisation attempt = closer.Relocalise(slam.last_frame());
  if (attempt.ok) {
    FrameReport again = slam.ProcessFrameFrom(input, attempt.world_from_camera);
    if (again.fused) {
      *report = again;
    } else {
      attempt.ok = false;
      attempt.verdict = "verified, but tracking against the model failed: " + again.tracking.failure;
    }
  }
  if (attempt.ok)
    spdlog::warn("frame {}: relocalised globally at keyframe {} (similarity {:.2f}, ICP inliers {:.2f})",
                 attempt.frame, attempt.keyframe_frame, attempt.similarity, attempt.inlier_ratio);
  summary->relocalisations.push_back(attempt);
}

json RelocalisationsJson(const std::vector<Relocalisation>& attempts) {
  json out = json::array();
  for (const Relocalisation& r : attempts)
    out.push_back({{"frame", r.frame},
                   {"ok", r.ok},
                   {"keyframe_frame", r.keyframe_frame},
                   {"candidates", r.candidates},
                   {"similarity", r.similarity},
                   {"inlier_ratio", r.inlier_ratio},
                   {"icp_rmse_m", r.icp_rmse_m},
                   {"verdict", r.verdict}});
  return out;
}

// max_lost_frames reached: the run stops, with a warning.
bool StopLost(const LossMonitor& monitor, const ReconstructionOptions& options) {
  if (options.max_lost_frames == 0 || monitor.open_frames() < options.max_lost_frames) return false;
  spdlog::warn("stopping: tracking has been lost for {} frames (--max-lost-frames); writing the outputs of the "
               "frames done",
               monitor.open_frames());
  return true;
}

}  // namespace

constexpr EnumName<WorldFrame> kWorldFrameNames[] = {{WorldFrame::kFirstCamera, "first"},
                                                      {WorldFrame::kGroundTruth, "groundtruth"}};

const char* ToString(WorldFrame world) { return ToName(world, kWorldFrameNames); }

WorldFrame WorldFrameFromString(const std::string& name) {
  return FromName(name, kWorldFrameNames, "world frame", {"choose ", " or "});
}

bool ReconstructionOptions::Check() const {
  slam.Check();
  loop_closure.Check();
  HDRSLAM_CHECK_OPTION_FINITE_GE(ReconstructionOptions, poses_max_difference_s, 0);
  HDRSLAM_CHECK_OPTION_GE(ReconstructionOptions, max_frames, 0);
  HDRSLAM_CHECK_OPTION_GE(ReconstructionOptions, max_lost_frames, 0);
  return true;
}

std::string ReconstructionSummary::BriefReport() const {
  return fmt::format(
      "{} frames ({} fused, {} rejected, {} skipped; {} tracking losses, {} frames lost{}) in {:.1f} s = {:.2f} "
      "frames/s; {} surfels ({} written, {:.1f}% valid colour), {:.1f} + {:.2f} bytes/surfel, peak memory {:.0f} MiB",
      frames, frames_fused, frames_rejected, frames_skipped, losses.size(), frames_lost,
      interrupted ? ", interrupted" : stopped_lost ? ", stopped: tracking lost" : "", seconds,
      frames_per_second, surfels, surfels_written, 100.0 * valid_colour_fraction, bytes_per_surfel,
      bookkeeping_bytes_per_surfel, peak_memory_mib) +
         (keyframes == 0 ? std::string()
                         : fmt::format("; loop closure: {} keyframes, {} candidates, {} accepted{}", keyframes,
                                       loop_candidates, loops_accepted,
                                       refusion_pass ? fmt::format(", re-fused in {:.1f} s", refusion_seconds) : ""));
}

ReconstructionSummary Reconstruct(const RgbdStream& stream, const InverseResponse& crf, const VignettingMap& vignetting,
                                  const ReconstructionOptions& options, const fs::path& output_directory,
                                  const std::atomic<bool>* stop) {
  options.Check();
  // Before any work: OUTDIR replaces a whole directory, so it must neither be nor contain what this run reads.
  std::vector<fs::path> inputs = stream.files();
  inputs.insert(inputs.end(), options.inputs.begin(), options.inputs.end());
  if (options.poses_file) inputs.push_back(*options.poses_file);
  CheckNotAnInput(output_directory, inputs, OutputKind::kDirectory);
  StagedDirectory staged(output_directory);  // OUTDIR.lock held until the commit; this run's own partial directory
  return ReconstructInto(stream, crf, vignetting, options, staged, stop);
}

namespace {

ReconstructionSummary ReconstructInto(const RgbdStream& stream, const InverseResponse& crf,
                                      const VignettingMap& vignetting, const ReconstructionOptions& options,
                                      StagedDirectory& staged, const std::atomic<bool>* stop) {
  const fs::path& output_directory = staged.target();
  const fs::path& partial = staged.partial();
  CheckOverwrite(output_directory, options.overwrite);
  const int total = options.max_frames > 0 ? std::min(options.max_frames, stream.size()) : stream.size();

  // Given poses are read (and their file's errors reported) before any work.
  std::vector<StampedPose> given_poses;
  if (options.poses_file) {
    given_poses = ReadTumTrajectory(*options.poses_file);
    HDRSLAM_CHECK(!given_poses.empty(), "{}: no poses", options.poses_file->string());
  }
  auto slam = std::make_unique<DenseSlam>(stream.camera(), crf, vignetting, options.slam);
  const bool loop_closure = options.loop_closure.enabled && !options.poses_file;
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

  if (options.write_predictions) fs::create_directories(partial / "predictions");
  // Frame i, from memory (copied when loop closure reads frames again) or the stream; `problem` as Read.
  const FrameReader read_frame = [&](int i, std::string* problem) {
    if (!options.preload) return stream.Read(i, problem);
    StreamFrame frame = loop_closure ? preloaded[i] : std::move(preloaded[i]);
    if (!frame.name.empty() && frame.name[0] == '!') *problem = frame.name.substr(1);
    return frame;
  };
  std::unique_ptr<LoopCloser> closer;
  if (loop_closure)
    closer = std::make_unique<LoopCloser>(options.loop_closure, options.slam.tracking, [&](int i) -> std::optional<Frame> {
      std::string problem;
      const StreamFrame frame = read_frame(i, &problem);
      if (!problem.empty()) return std::nullopt;
      return slam->preprocessor().Process(frame.input);
    });

  ReconstructionSummary summary;
  json frames = json::array();
  std::vector<StampedPose> trajectory;
  std::vector<std::string> skipped;
  LossMonitor monitor;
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
      StreamFrame frame = read_frame(i, &problem);
      if (problem.empty() && cv::countNonZero(frame.input.depth) == 0)
        problem = fmt::format("frame {} ({}): the depth image is empty (all zero)", i, frame.name);
      if (!problem.empty()) {
        // Never fused (a blacked-out frame lands here); a loss if tracking had started.
        spdlog::warn("skipping frame {}: {}", i, problem);
        skipped.push_back(problem);
        ++summary.frames_skipped;
        const bool lost = monitor.Lose(i, "skipped: " + problem);
        frames.push_back({{"index", i},
                          {"timestamp", frame.input.timestamp},
                          {"skipped", true},
                          {"problem", problem},
                          {"lost", lost},
                          {"fused", false}});
        progress.Step();
        if (StopLost(monitor, options)) {
          summary.stopped_lost = true;
          break;
        }
        continue;
      }
      std::optional<Eigen::Isometry3d> given_pose;
      if (options.poses_file) {
        const std::optional<StampedPose> pose =
            NearestPose(given_poses, frame.input.timestamp, options.poses_max_difference_s);
        if (!pose)
          throw Error(fmt::format("{}: no pose within {} s of frame {}'s timestamp {:.6f} ({})",
                                  options.poses_file->string(), options.poses_max_difference_s, i,
                                  frame.input.timestamp, frame.name));
        given_pose = pose->world_from_camera;
      } else if (slam->frames_processed() == 0 && options.world == WorldFrame::kGroundTruth) {
        if (!frame.groundtruth)
          throw Error(fmt::format("--world groundtruth: groundtruth.txt has no pose for the first frame ({})",
                                  frame.name));
        slam->SetFirstPose(*frame.groundtruth);
      }
      const Timer timer;
      const std::clock_t cpu_start = std::clock();  // CPU time of the process, all threads
      FrameReport report =
          given_pose ? slam->ProcessFrameAt(frame.input, *given_pose) : slam->ProcessFrame(frame.input);
      if (!report.fused && closer && options.loop_closure.relocalise && monitor.tracking_started())
        Relocalise(*closer, frame.input, *slam, &report, &summary);
      if (closer && report.fused) closer->AddFrame(slam->last_frame(), report.tracking.world_from_camera);
      processing_s += timer.ElapsedSeconds();
      processing_cpu_s += static_cast<double>(std::clock() - cpu_start) / CLOCKS_PER_SEC;
      spdlog::debug("{}", report.BriefReport());
      if (!report.tracking.ok) spdlog::warn("frame {}: tracking rejected ({}); not fused", i, report.tracking.failure);
      ++summary.frames;
      bool lost = false, relocalised = false;
      if (report.fused) {
        ++summary.frames_fused;
        trajectory.push_back({report.timestamp, report.tracking.world_from_camera});
        relocalised = monitor.Fused(i, &summary.losses);
      } else {
        ++summary.frames_rejected;
        lost = monitor.Lose(i, "tracking rejected: " + report.tracking.failure);
      }
      sum += report.timings;
      frames.push_back(FrameJson(report, lost, relocalised));
      if (options.write_predictions) {
        WriteImage(partial / "predictions" / fmt::format("saturation_{:06d}.exr", i), slam->prediction().saturation);
        WriteImage(partial / "predictions" / fmt::format("radiance_{:06d}.exr", i), slam->prediction().radiance);
      }
      progress.Step();
      if (StopLost(monitor, options)) {
        summary.stopped_lost = true;
        break;
      }
    }
  }
  monitor.Finish(&summary.losses);
  for (const TrackingLoss& loss : summary.losses) summary.frames_lost += loss.frames;
  HDRSLAM_CHECK(summary.frames > 0 || summary.interrupted, "{}: no frame could be processed ({} skipped)",
                stream.description(), summary.frames_skipped);
  if (closer) CloseLoops(stream, crf, vignetting, options, read_frame, *closer, &slam, &trajectory, &summary);
  summary.total_seconds = processing_s + summary.loop_closure_seconds + summary.refusion_seconds;

  const SurfelMap& map = slam->map();
  summary.seconds = processing_s;
  summary.cpu_seconds = processing_cpu_s;
  summary.frames_per_second = processing_s > 0 ? summary.frames / processing_s : 0.0;
  summary.surfels = map.live();
  // Allocated, per live surfel: the arrays (48 payload, growth slack and tombstones), and the block table.
  summary.bytes_per_surfel = static_cast<double>(map.capacity_bytes()) / static_cast<double>(std::max<std::size_t>(map.live(), 1));
  summary.bookkeeping_bytes_per_surfel =
      static_cast<double>(map.bookkeeping_bytes()) / static_cast<double>(std::max<std::size_t>(map.live(), 1));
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

  json losses = json::array();
  for (const TrackingLoss& loss : summary.losses) losses.push_back(LossJson(loss));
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
        {"tracking_losses", summary.losses.size()},
        {"frames_lost", summary.frames_lost},
        {"losses", losses},
        {"interrupted", summary.interrupted},
        {"stopped_lost", summary.stopped_lost},
        {"seconds", summary.seconds},
        {"cpu_seconds", summary.cpu_seconds},
        {"frames_per_second", summary.frames_per_second},
        {"surfels", summary.surfels},
        {"surfels_written", summary.surfels_written},
        {"bytes_per_surfel", summary.bytes_per_surfel},
        {"bookkeeping_bytes_per_surfel", summary.bookkeeping_bytes_per_surfel},
        {"map_bytes", map.bytes()},
        {"peak_memory_mib", summary.peak_memory_mib},
        {"valid_colour_fraction", summary.valid_colour_fraction},
        {"poses", options.poses_file ? json(options.poses_file->string()) : json(nullptr)},
        {"loop_closure", LoopClosureJson(loop_closure, summary)},
        {"relocalisations", RelocalisationsJson(summary.relocalisations)},
        {"mean_ms",
         {{"preprocess", summary.mean_ms.preprocess},
          {"track", summary.mean_ms.track},
          {"fuse", summary.mean_ms.fuse},
          {"predict", summary.mean_ms.predict},
          {"control", summary.mean_ms.control},
          {"total", summary.mean_ms.total}}}}},
      {"frames", frames}};
  WriteTextFileAtomic(partial / "report.json", report.dump(1) + "\n");  // last: its presence marks completion
  CheckOverwrite(output_directory, options.overwrite);  // created by someone else (not through hdrslam) while we ran
  staged.Commit();
  return summary;
}

}  // namespace
StreamOptions StreamOptionsForCamera(const std::string& camera) {
  StreamOptions stream_options;
  if (camera == "fr1" || camera == "fr2" || camera == "fr3")
    stream_options.camera_preset = camera;
  else if (!camera.empty())
    stream_options.camera_yaml = std::filesystem::path(camera);
  return stream_options;
}

ReconstructionSummary ReconstructSequence(const std::filesystem::path& sequence, const StreamOptions& stream_options,
                                          const std::optional<std::filesystem::path>& crf_file,
                                          const std::optional<std::filesystem::path>& vignetting_file,
                                          ReconstructionOptions options, const std::filesystem::path& output_directory,
                                          const std::atomic<bool>* stop) {
  ResolveOutputDirectory(output_directory);  // first: a file or device there is named as such
  CheckOverwrite(output_directory, options.overwrite);
  const auto stream = OpenRgbdStream(sequence, stream_options);
  for (const auto& file : {crf_file, vignetting_file, stream_options.camera_yaml, stream->camera().crf,
                           stream->camera().vignetting})
    if (file) options.inputs.push_back(*file);
  const StreamCalibration calibration =
      options.slam.fusion.colour == ColourMode::kLdr
          ? StreamCalibration{InverseResponse::Srgb(), VignettingMap(), "none (ldr)", "none (ldr)"}
          : LoadStreamCalibration(stream->camera(), crf_file, vignetting_file);
  spdlog::info("{}; CRF {}; vignetting {}", stream->description(), calibration.crf_source,
               calibration.vignetting_source);
  return Reconstruct(*stream, calibration.crf, calibration.vignetting, options, output_directory, stop);
}

}  // namespace hdrslam
