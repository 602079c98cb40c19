// hdrslam-export's flags (tools/export_cli.h).
#include "export_cli.h"

#include <algorithm>
#include <optional>

#include "hdrslam/export/tonemap.h"
#include "hdrslam/io/trajectory.h"

namespace hdrslam {

void AddExportOptions(CLI::App& app, ExportCli& cli) {
  app.add_option("MODEL", cli.model, "Surfel PLY written by hdrslam-reconstruct (required without a subcommand)")
      ->check(CLI::ExistingFile);
  app.add_option("-o,--output", cli.output, "Output directory, created if missing (required without a subcommand)");
  app.add_flag("--ply", cli.ply, "Write OUTDIR/model.ply");
  app.add_flag("--exr", cli.exr, "Write the EXR renders");
  app.add_flag("--preview", cli.preview, "Write the PNG previews");
  app.add_flag("--overwrite", cli.options.overwrite, "Replace output files that exist (otherwise each is an error)");
  app.add_option("--tonemap", cli.tonemap,
                 "Tonemap of the PLY colours and previews: exposure (the --percentile luminance is white, sRGB), "
                 "reinhard (Reinhard 2002 global) or local (Durand-Dorsey 2002; the PLY then uses reinhard)")
      ->capture_default_str()->check(CLI::IsMember({"exposure", "reinhard", "local"}));
  app.add_option("--percentile", cli.options.tonemap.percentile,
                 "Luminance percentile that is white (exposure), L_white (reinhard), the base range's top (local)")
      ->capture_default_str()->check(CLI::Range(0.001, 100.0));
  app.add_option("--exposure-stops", cli.options.tonemap.exposure_stops, "Extra exposure after the automatic scale, EV")
      ->capture_default_str()->check(CLI::Range(-64.0, 64.0));
  app.add_option("--local-contrast", cli.options.tonemap.local_contrast,
                 "local: the base layer is compressed to this brightest/darkest ratio")
      ->capture_default_str()->check(CLI::Range(1.001, 1e9));
  app.add_flag("--ascii", cli.ascii, "Write model.ply as ascii (default: binary little endian)");
  app.add_flag("--float", cli.exr_float, "EXR channels as 32-bit float (default: half; Z is always float)");
  app.add_option("--min-weight", cli.options.filter.min_weight, "Keep surfels with weight (Keller confidence) >= this")
      ->capture_default_str()->check(CLI::NonNegativeNumber);
  app.add_option("--min-confidence", cli.options.filter.min_confidence,
                 "Keep surfels with colour confidence >= this (> 0 drops every invalid colour)")
      ->capture_default_str()->check(CLI::NonNegativeNumber);
  app.add_option("--states", cli.states, "Colour states kept: any of valid, under, over [default: all]")
      ->check(CLI::IsMember({"valid", "under", "over"}))->delimiter(',');
  app.add_option("--box", cli.box, "Crop box XMIN YMIN ZMIN XMAX YMAX ZMAX, world frame, metres")->expected(6);
  auto* poses_opt = app.add_option("--poses", cli.options.poses_file, "Render at the poses of a TUM trajectory "
                                   "(camera-to-world)")->check(CLI::ExistingFile);
  auto* pose_opt = app.add_option("--pose", cli.pose, "Render at one pose TX TY TZ QX QY QZ QW (camera-to-world, TUM)")
                       ->expected(7)->excludes(poses_opt);
  app.add_option("--orbit", cli.options.orbit.views, "Render N views on a circle around the model")
      ->capture_default_str()->check(CLI::Range(1, 100000))->excludes(poses_opt)->excludes(pose_opt);
  app.add_option("--elevation", cli.options.orbit.elevation_deg, "Orbit: camera elevation above the centre, degrees")
      ->capture_default_str()->check(CLI::Range(-89.0, 89.0));
  app.add_option("--distance", cli.options.orbit.distance_factor,
                 "Orbit: distance as a multiple of the one at which the model's bounding sphere fills the view")
      ->capture_default_str()->check(CLI::PositiveNumber);
  app.add_option("--up", cli.up, "Orbit: world up X Y Z [default: 0 0 1; a --world first model: usually 0 -1 0]")
      ->expected(3);
  app.add_option("--camera", cli.camera, "Render intrinsics from a camera.yaml (distortion ignored) [default: 640x480, "
                 "f 525 px]")->check(CLI::ExistingFile);
  app.add_option("--compare", cli.options.compare_model,
                 "A second model of the scene (e.g. --color ldr): view_NNN_ldr_hdr.png shows it beside MODEL")
      ->check(CLI::ExistingFile);

  app.require_subcommand(0, 1);
  cli.merge = app.add_subcommand(
      "merge", "HDR merge of a static exposure stack (eq. 3) with fusion's radiometric weights into one EXR: "
               "R G B (linear radiance, map scale), confidence (sum of weights), saturation (eq. 5 where never valid)");
  HdrMergeFiles& merge = cli.merge_files;
  cli.merge->add_option("INPUT", merge.input.paths,
                        "Exposure stack: a list file ('path exposure_ms' lines), '-' (the list on stdin), a recorded "
                        "stack directory, a directory of images, or >= 3 images (exposure from EXIF)")->required();
  cli.merge->add_option("--exposure-unit", cli.merge_unit, "Unit of a list's exposure column: ms, or s (also 1/250)")
      ->capture_default_str()->check(CLI::IsMember({"ms", "s"}));
  cli.merge->add_flag("--align", merge.align,
                      "Register a hand-held bracket first (OpenCV AlignMTB): the EXR is in the median exposure's "
                      "frame, pixels a shift left uncovered have no observation from that image");
  cli.merge->add_option("--crf", merge.crf, "Inverse response (CRF) file of hdrslam-calibrate-crf")->required()
      ->check(CLI::ExistingFile);
  cli.merge->add_option("--vignetting", merge.vignetting, "Vignetting map (EXR) [default: none]")->check(CLI::ExistingFile);
  cli.merge->add_option("-o,--output", merge.output, "Output EXR (refused if it exists, unless --overwrite)")->required();
  cli.merge->add_flag("--overwrite", merge.overwrite, "Replace an existing output");
}

void FinishExportOptions(ExportCli& cli) {
  cli.merge_files.input.unit = FromName(cli.merge_unit, kExposureUnitNames, "exposure unit");
  ExportOptions& options = cli.options;
  if (cli.ply || cli.exr || cli.preview)
    options.write_ply = cli.ply, options.write_exr = cli.exr, options.write_previews = cli.preview;
  options.tonemap.op = TonemapOperatorFromString(cli.tonemap);
  options.ply_encoding = cli.ascii ? PlyEncoding::kAscii : PlyEncoding::kBinaryLittleEndian;
  options.exr_type = cli.exr_float ? ExrPixelType::kFloat : ExrPixelType::kHalf;
  if (!cli.states.empty()) {
    auto has = [&](const char* s) { return std::find(cli.states.begin(), cli.states.end(), s) != cli.states.end(); };
    options.filter.keep_valid = has("valid"), options.filter.keep_underexposed = has("under");
    options.filter.keep_overexposed = has("over");
  }
  options.filter.box.reset();
  if (cli.box.size() == 6)
    options.filter.box = {{Eigen::Vector3f(cli.box[0], cli.box[1], cli.box[2]),
                           Eigen::Vector3f(cli.box[3], cli.box[4], cli.box[5])}};
  options.poses.clear();
  if (cli.pose.size() == 7) {
    const std::optional<Eigen::Isometry3d> pose = TumPose(cli.pose.data());
    if (!pose) throw CLI::ValidationError("--pose", "needs 7 finite numbers with a unit quaternion QX QY QZ QW");
    options.poses.push_back(*pose);
  }
  if (cli.up.size() == 3) options.orbit.up = Eigen::Vector3d(cli.up[0], cli.up[1], cli.up[2]);
  options.Check();
}

}  // namespace hdrslam
