#include "slam_cli.h"

namespace hdrslam {

void AddSlamOptions(CLI::App& app, SlamCli& cli) {
  SlamOptions& o = cli.options;
  app.add_option("--color", cli.colour,
                 "hdr: the paper (radiance by eq. 2, saturated pixels flagged, four-case fusion); ldr: ElasticFusion's "
                 "colour (raw 8-bit RGB averaged), the paper's baseline")
      ->capture_default_str()->check(CLI::IsMember({"hdr", "ldr"}));
  app.add_option("--crf", cli.crf, "Inverse response (CRF) file; default: camera.yaml's 'crf', else sRGB assumed")
      ->check(CLI::ExistingFile);
  app.add_option("--vignetting", cli.vignetting, "Vignetting map (EXR, .vgn, vignette.png); default: camera.yaml's")
      ->check(CLI::ExistingFile);
  const std::string tracking = "Tracking";
  app.add_option("--iterations", cli.iterations,
                 "Gauss-Newton iterations at most per pyramid level, fine to coarse (ElasticFusion: 10 5 4)")
      ->expected(3)->capture_default_str()->check(CLI::Range(0, 100))->group(tracking);
  app.add_flag("--no-photometric", cli.no_photometric, "Track by ICP only (no photometric term)")->group(tracking);
  app.add_option("--icp-weight", o.tracking.icp_weight, "Weight of ICP against the photometric term (ElasticFusion: 10)")
      ->capture_default_str()->check(CLI::PositiveNumber)->group(tracking);
  app.add_option("--max-translation", o.tracking.max_translation_m,
                 "Reject a frame whose pose moves more than this from the previous one, metres")
      ->capture_default_str()->check(CLI::PositiveNumber)->group(tracking);
  app.add_option("--max-rotation", o.tracking.max_rotation_deg, "Reject a frame rotating more than this, degrees")
      ->capture_default_str()->check(CLI::PositiveNumber)->group(tracking);
  app.add_option("--min-inliers", o.tracking.min_inlier_ratio,
                 "Reject a frame whose ICP inliers are fewer than this fraction of its pixels with depth")
      ->capture_default_str()->check(CLI::Range(0.0, 1.0))->group(tracking);
  const std::string fusion = "Fusion";
  app.add_option("--min-depth", o.preprocess.min_depth_m, "Depth below this is dropped, metres")
      ->capture_default_str()->check(CLI::PositiveNumber)->group(fusion);
  app.add_option("--max-depth", o.preprocess.max_depth_m, "Depth beyond this is dropped, metres")
      ->capture_default_str()->check(CLI::PositiveNumber)->group(fusion);
  app.add_option("--stable-weight", o.fusion.stable_weight,
                 "Confidence a surfel needs to be stable (predicted, exported; Keller's c_stable)")
      ->capture_default_str()->check(CLI::PositiveNumber)->group(fusion);
  app.add_option("--depth-gate", o.fusion.max_depth_difference_m,
                 "Association gate along the ray at 1 m depth, metres (scales with depth squared, as sensor noise)")
      ->capture_default_str()->check(CLI::PositiveNumber)->group(fusion);
  app.add_option("--normal-gate", o.fusion.max_normal_angle_deg,
                 "Association gate on the angle between measured and surfel normal up to --normal-gate-depth, degrees")
      ->capture_default_str()->check(CLI::Range(0.0, 180.0))->group(fusion);
  app.add_option("--normal-gate-depth", o.fusion.normal_gate_depth_m,
                 "Beyond this depth the normal gate grows in proportion to depth (noisier normals), up to "
                 "--normal-gate-cap; 0 keeps it fixed, metres")
      ->capture_default_str()->check(CLI::NonNegativeNumber)->group(fusion);
  app.add_option("--normal-gate-cap", o.fusion.max_normal_angle_cap_deg,
                 "Widest normal gate at any depth (raised to --normal-gate if below it), degrees")
      ->capture_default_str()->check(CLI::Range(0.0, 180.0))->group(fusion);
  app.add_option("--normal-baseline", o.preprocess.normal_baseline_px,
                 "Normals from depth differences over this many pixels (full resolution), pixels")
      ->capture_default_str()->check(CLI::Range(1, 8))->group(fusion);
  app.add_option("--unstable-age", o.fusion.unstable_max_age_frames,
                 "Unstable surfels not seen for this many frames are removed")
      ->capture_default_str()->check(CLI::PositiveNumber)->group(fusion);
  AddMapControlOptions(app, cli);
}

void AddMapControlOptions(CLI::App& app, SlamCli& cli) {
  SlamOptions& o = cli.options;
  const std::string control = "Map exposure controller (eq. 6)";
  app.add_option("--control-step", o.exposure_control.step, "Exposure factor per frame when changing (> 1)")
      ->capture_default_str()->group(control);
  app.add_option("--control-sigma", o.exposure_control.sigma,
                 "Width of the centre weighting, in half image diagonals")
      ->capture_default_str()->check(CLI::PositiveNumber)->group(control);
  app.add_option("--control-keep", o.exposure_control.keep_fraction,
                 "Keep the exposure when |vote| is below this share of the total weight")
      ->capture_default_str()->check(CLI::Range(0.0, 1.0))->group(control);
  app.add_option("--control-min-exposure", o.exposure_control.min_exposure_ms, "Shortest exposure requested, ms")
      ->capture_default_str()->check(CLI::PositiveNumber)->group(control);
  app.add_option("--control-max-exposure", o.exposure_control.max_exposure_ms,
                 "Longest exposure requested (bounds motion blur), ms")
      ->capture_default_str()->check(CLI::PositiveNumber)->group(control);
}

SlamOptions FinishSlamOptions(const SlamCli& cli) {
  SlamOptions options = cli.options;
  options.fusion.colour = ColourModeFromString(cli.colour);
  for (int l = 0; l < kPyramidLevels; ++l) options.tracking.iterations[l] = cli.iterations.at(l);
  options.tracking.use_photometric = !cli.no_photometric;
  options.prediction.stable_weight = options.fusion.stable_weight;
  options.fusion.RaiseNormalGateCapToGate();
  options.Check();
  return options;
}

}  // namespace hdrslam
