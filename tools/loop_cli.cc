#include "loop_cli.h"

namespace hdrslam {

void AddLoopClosureOptions(CLI::App& app, LoopCli& cli, ReconstructionOptions& options) {
  LoopClosureOptions& o = options.loop_closure;
  app.add_option("--poses", options.poses_file,
                 "Fuse every frame at its camera-to-world pose from this TUM trajectory (timestamp tx ty tz qx qy qz "
                 "qw), without tracking: external tracking, or fusion at the ground truth; trajectory.txt then holds "
                 "these poses")
      ->check(CLI::ExistingFile);
  app.add_option("--poses-max-difference", options.poses_max_difference_s,
                 "With --poses: a frame takes the pose whose timestamp is nearest its own, within this many seconds")
      ->capture_default_str()->check(CLI::NonNegativeNumber);
  const std::string group = "Loop closure";
  app.add_option("--loop-closure", cli.loop_closure,
                 "on: keyframes are encoded by randomised ferns, revisits verified by ICP and against the pose graph, "
                 "the graph optimised (Ceres) and the sequence re-fused at the corrected poses; off: frame-to-model "
                 "tracking alone")
      ->capture_default_str()->check(CLI::IsMember({"on", "off"}))->group(group);
  app.add_option("--keyframe-interval", o.keyframe_interval, "A keyframe every this many fused frames")
      ->capture_default_str()->check(CLI::PositiveNumber)->group(group);
  app.add_option("--loop-min-frames", o.min_frames_apart,
                 "A loop joins keyframes at least this many frames apart (nearer revisits are tracking's)")
      ->capture_default_str()->check(CLI::PositiveNumber)->group(group);
  app.add_option("--loop-min-similarity", o.place.min_similarity,
                 "Fraction of ferns whose codes must agree for a place candidate")
      ->capture_default_str()->check(CLI::Range(0.0, 1.0))->group(group);
  app.add_option("--loop-min-inliers", o.min_inlier_ratio,
                 "Verification: ICP inliers against the candidate keyframe, fraction of the pixels with depth")
      ->capture_default_str()->check(CLI::Range(0.0, 1.0))->group(group);
  app.add_option("--loop-max-rmse", o.max_icp_rmse_m, "Verification: point-to-plane ICP RMSE at most, metres")
      ->capture_default_str()->check(CLI::PositiveNumber)->group(group);
  app.add_option("--loop-max-correction", o.max_correction_m,
                 "Verification: ICP may move a keyframe this far from its tracked pose, metres (the drift a loop "
                 "corrects)")
      ->capture_default_str()->check(CLI::PositiveNumber)->group(group);
  app.add_option("--odometry-sigma", o.odometry_sigma_m,
                 "Pose graph: standard deviation of tracking's translation between consecutive keyframes, metres")
      ->capture_default_str()->check(CLI::PositiveNumber)->group(group);
  app.add_option("--odometry-sigma-deg", o.odometry_sigma_deg,
                 "Pose graph: the same for rotation, degrees")
      ->capture_default_str()->check(CLI::PositiveNumber)->group(group);
  app.add_option("--loop-sigma", o.loop_sigma_m, "Pose graph: standard deviation of a loop's translation, metres")
      ->capture_default_str()->check(CLI::PositiveNumber)->group(group);
  app.add_option("--loop-sigma-deg", o.loop_sigma_deg, "Pose graph: the same for rotation, degrees")
      ->capture_default_str()->check(CLI::PositiveNumber)->group(group);
  app.add_option("--loop-loss-scale", o.graph.loop_loss_scale,
                 "Pose graph: Cauchy loss scale on a loop's whitened residual, standard deviations")
      ->capture_default_str()->check(CLI::PositiveNumber)->group(group);
  app.add_option("--loop-max-residual", o.max_loop_chi,
                 "Pose graph: a loop whose whitened residual stays above this after optimisation is rejected as "
                 "inconsistent with odometry and the other loops, standard deviations")
      ->capture_default_str()->check(CLI::PositiveNumber)->group(group);
}

void FinishLoopClosureOptions(const LoopCli& cli, ReconstructionOptions& options) {
  options.loop_closure.enabled = cli.loop_closure == "on" && !options.poses_file;
}

}  // namespace hdrslam
