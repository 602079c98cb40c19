// A whole reconstruction run, as hdrslam-reconstruct does it: every frame of a stream through DenseSlam, then
// OUTDIR with model.ply (surfels), trajectory.txt (TUM, camera-to-world) and report.json, written into
// OUTDIR.partial/ and renamed into place when complete, so OUTDIR is never half-written.
#pragma once

#include <atomic>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "hdrslam/io/trajectory.h"
#include "hdrslam/slam/loop_closure.h"
#include "hdrslam/slam/pipeline.h"
#include "hdrslam/slam/rgbd_stream.h"

namespace hdrslam {

enum class WorldFrame { kFirstCamera, kGroundTruth };
const char* ToString(WorldFrame world);
WorldFrame WorldFrameFromString(const std::string& name);  // "first" | "groundtruth"

struct ReconstructionOptions {
  SlamOptions slam;
  WorldFrame world = WorldFrame::kFirstCamera;
  bool all_surfels = false;         // model.ply: every surfel, not only those whose weight reaches stable_weight
  bool write_predictions = false;   // OUTDIR/predictions/: per-frame predicted saturation (EXR) and radiance (EXR)
  bool overwrite = false;           // replace an existing OUTDIR
  // Files the run reads besides the stream's own (CRF, vignetting map, camera.yaml): OUTDIR is replaced whole, so
  // it must neither be nor contain one of them, nor one of the stream's files (util/output_paths.h).
  std::vector<std::filesystem::path> inputs;
  bool preload = false;             // read every frame before the first is processed (benchmarks)
  int max_frames = 0;               // 0 = all
  // Stop (cleanly: the outputs hold the frames done) once this many consecutive frames were lost, i.e. not
  // fused after tracking had started (rejected or skipped); 0 = never stop, keep trying to relocalise.
  int max_lost_frames = 0;
  // Fusion at given poses (--poses): every frame is fused at the camera-to-world pose of this TUM trajectory
  // whose timestamp is nearest its own (within poses_max_difference_s), without tracking; a frame without one is
  // an error naming the file. trajectory.txt then holds the given poses.
  std::optional<std::filesystem::path> poses_file;
  double poses_max_difference_s = 0.001;
  // Loop closure (loop_closure.h) during tracking, then a second pass that re-fuses every fused frame at its
  // corrected pose when a loop was accepted. Not with given poses.
  LoopClosureOptions loop_closure;
  // Benchmarks: loop edges added unverified before the graph's final optimisation (a wrong loop for the robust
  // loss to absorb), between the keyframes nearest the frames given (LoopCloser::InjectLoop).
  struct InjectedLoop {
    int keyframe_frame = 0, frame = 0;
    Eigen::Isometry3d keyframe_from_frame = Eigen::Isometry3d::Identity();
  };
  std::vector<InjectedLoop> inject_loops;
  bool Check() const;
};

// A tracking loss: consecutive frames, after the first fused one, that were not fused (tracking rejected or
// input unusable). Frames in a loss are tracked against the model's prediction at the last good pose, so the
// first accepted frame relocalises the camera; until then nothing is fused.
struct TrackingLoss {
  int first_frame = 0, last_frame = 0;  // frame indices, inclusive
  int frames = 0;
  int last_good_frame = 0;              // the fused frame before the loss (its pose is the relocalisation prior)
  bool recovered = false;               // a later frame was tracked and fused again
  std::string cause;                    // why its first frame was not fused
};

struct ReconstructionSummary {
  int frames = 0;           // processed
  int frames_fused = 0;
  int frames_rejected = 0;  // tracking failed: not fused
  int frames_skipped = 0;   // unusable input (reported with a warning)
  int frames_lost = 0;      // frames inside tracking losses (rejected or skipped after tracking had started)
  std::vector<TrackingLoss> losses;
  bool interrupted = false;
  bool stopped_lost = false;  // stopped by max_lost_frames
  double seconds = 0.0;     // processing only (no reading when preloaded)
  double cpu_seconds = 0.0; // CPU time of the same processing, all threads (robust to other work on the machine)
  double frames_per_second = 0.0;  // of the tracking pass (loop detection and verification included)
  // Loop closure: keyframes, candidates verified, loops accepted; the pose graph's final optimisation and the
  // re-fusion pass (not in `seconds`); total = seconds + both.
  int keyframes = 0, loop_candidates = 0, loops_accepted = 0;
  bool refusion_pass = false;  // the map and trajectory are the re-fusion pass's
  double loop_closure_seconds = 0.0, refusion_seconds = 0.0, total_seconds = 0.0;
  std::vector<LoopCandidate> loops;
  std::vector<Relocalisation> relocalisations;  // global relocalisation attempts (loop closure on), in frame order
  std::size_t surfels = 0, surfels_written = 0;
  double bytes_per_surfel = 0.0;              // the map's arrays' allocated bytes / live surfels (48 payload)
  double bookkeeping_bytes_per_surfel = 0.0;  // its block table's and dead bitmap's
  double peak_memory_mib = 0.0;
  double valid_colour_fraction = 0.0;  // of the surfels written
  StageTimings mean_ms;
  std::string BriefReport() const;
};

// Runs `stream` and writes `output_directory`. `crf` / `vignetting` are the sequence's calibration (the caller
// resolves camera.yaml and command-line overrides). `stop` (may be null) ends the run early but cleanly: the
// outputs then hold the frames done. Throws hdrslam::Error for bad input (naming the file) and for an existing
// OUTDIR without `overwrite`, in which case nothing is written.
ReconstructionSummary Reconstruct(const RgbdStream& stream, const InverseResponse& crf, const VignettingMap& vignetting,
                                  const ReconstructionOptions& options, const std::filesystem::path& output_directory,
                                  const std::atomic<bool>* stop = nullptr);

// hdrslam-reconstruct's --camera: fr1, fr2 or fr3 are TUM presets, anything else a camera.yaml, empty the
// sequence's own camera.yaml.
StreamOptions StreamOptionsForCamera(const std::string& camera);

// hdrslam-reconstruct's one call. Checks `output_directory` first (a file or device there is named as such; an
// existing one is refused unless options.overwrite), then opens `sequence` and resolves its calibration: the
// given files, else camera.yaml's, else sRGB (LoadStreamCalibration). The LDR baseline averages raw levels, so it
// neither needs nor reads a CRF or vignetting map. Logs the stream and calibration, adds the calibration files to
// options.inputs, and runs Reconstruct.
ReconstructionSummary ReconstructSequence(const std::filesystem::path& sequence, const StreamOptions& stream_options,
                                          const std::optional<std::filesystem::path>& crf_file,
                                          const std::optional<std::filesystem::path>& vignetting_file,
                                          ReconstructionOptions options, const std::filesystem::path& output_directory,
                                          const std::atomic<bool>* stop = nullptr);

}  // namespace hdrslam
