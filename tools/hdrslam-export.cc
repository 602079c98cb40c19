// hdrslam-export: a surfel model (model.ply of hdrslam-reconstruct) -> a tonemapped PLY for other tools, EXR
// renders with HDR radiance, depth, normals, confidence and saturation, and PNG previews (docs/export.md).
#include <spdlog/spdlog.h>

#include "hdrslam/export/hdr_merge.h"
#include "hdrslam/io/sequence.h"
#include "hdrslam/util/atomic_file.h"
#include "hdrslam/util/output_paths.h"
#include "hdrslam/export/model_export.h"
#include "hdrslam/io/camera.h"
#include "hdrslam/util/interrupt.h"
#include "tool_common.h"

int main(int argc, char** argv) {
  using namespace hdrslam;
  namespace fs = std::filesystem;
  CLI::App app{"Export an HDR surfel model (model.ply of hdrslam-reconstruct, docs/formats.md \"Surfel PLY\"):\n"
               "  hdrslam-export MODEL.ply -o OUTDIR [--poses TUM.txt | --pose ... | --orbit N] [--ply] [--exr] "
               "[--preview] [--tonemap OP]\n"
               "OUTDIR receives model.ply (tonemapped red green blue + linear radiance), views.txt (the render "
               "poses, TUM), view_NNN.exr (R G B linear radiance, Z metres, normal.X/Y/Z world frame, confidence, "
               "saturation eq. 5) and view_NNN_{OP,saturation,confidence}.png previews (docs/export.md). With none "
               "of --ply, --exr, --preview all are written. All files appear together at the end, or none."};
  ToolContext context;
  AddCommonOptions(app, context);
  fs::path model, output, camera;
  ExportOptions options;
  bool ply = false, exr = false, preview = false, ascii = false, exr_float = false;
  std::string tonemap = "exposure";
  std::vector<std::string> states;
  std::vector<float> box;
  std::vector<double> pose, up;
  app.add_option("MODEL", model, "Surfel PLY written by hdrslam-reconstruct (required without a subcommand)")
      ->check(CLI::ExistingFile);
  app.add_option("-o,--output", output, "Output directory, created if missing (required without a subcommand)");
  app.add_flag("--ply", ply, "Write OUTDIR/model.ply");
  app.add_flag("--exr", exr, "Write the EXR renders");
  app.add_flag("--preview", preview, "Write the PNG previews");
  app.add_flag("--overwrite", options.overwrite, "Replace output files that exist (otherwise each is an error)");
  app.add_option("--tonemap", tonemap,
                 "Tonemap of the PLY colours and previews: exposure (the --percentile luminance is white, sRGB), "
                 "reinhard (Reinhard 2002 global) or local (Durand-Dorsey 2002; the PLY then uses reinhard)")
      ->capture_default_str()->check(CLI::IsMember({"exposure", "reinhard", "local"}));
  app.add_option("--percentile", options.tonemap.percentile,
                 "Luminance percentile that is white (exposure), L_white (reinhard), the base range's top (local)")
      ->capture_default_str()->check(CLI::Range(0.001, 100.0));
  app.add_option("--exposure-stops", options.tonemap.exposure_stops, "Extra exposure after the automatic scale, EV")
      ->capture_default_str()->check(CLI::Range(-64.0, 64.0));
  app.add_option("--local-contrast", options.tonemap.local_contrast,
                 "local: the base layer is compressed to this brightest/darkest ratio")
      ->capture_default_str()->check(CLI::Range(1.001, 1e9));
  app.add_flag("--ascii", ascii, "Write model.ply as ascii (default: binary little endian)");
  app.add_flag("--float", exr_float, "EXR channels as 32-bit float (default: half; Z is always float)");
  app.add_option("--min-weight", options.filter.min_weight, "Keep surfels with weight (Keller confidence) >= this")
      ->capture_default_str()->check(CLI::NonNegativeNumber);
  app.add_option("--min-confidence", options.filter.min_confidence,
                 "Keep surfels with colour confidence >= this (> 0 drops every invalid colour)")
      ->capture_default_str()->check(CLI::NonNegativeNumber);
  app.add_option("--states", states, "Colour states kept: any of valid, under, over [default: all]")
      ->check(CLI::IsMember({"valid", "under", "over"}))->delimiter(',');
  app.add_option("--box", box, "Crop box XMIN YMIN ZMIN XMAX YMAX ZMAX, world frame, metres")->expected(6);
  auto* poses_opt = app.add_option("--poses", options.poses_file, "Render at the poses of a TUM trajectory "
                                   "(camera-to-world)")->check(CLI::ExistingFile);
  auto* pose_opt = app.add_option("--pose", pose, "Render at one pose TX TY TZ QX QY QZ QW (camera-to-world, TUM)")
                       ->expected(7)->excludes(poses_opt);
  app.add_option("--orbit", options.orbit.views, "Render N views on a circle around the model")
      ->capture_default_str()->check(CLI::Range(1, 100000))->excludes(poses_opt)->excludes(pose_opt);
  app.add_option("--elevation", options.orbit.elevation_deg, "Orbit: camera elevation above the centre, degrees")
      ->capture_default_str()->check(CLI::Range(-89.0, 89.0));
  app.add_option("--distance", options.orbit.distance_factor,
                 "Orbit: distance as a multiple of the one at which the model's bounding sphere fills the view")
      ->capture_default_str()->check(CLI::PositiveNumber);
  app.add_option("--up", up, "Orbit: world up X Y Z [default: 0 0 1; a --world first model: usually 0 -1 0]")
      ->expected(3);
  app.add_option("--camera", camera, "Render intrinsics from a camera.yaml (distortion ignored) [default: 640x480, "
                 "f 525 px]")->check(CLI::ExistingFile);
  app.add_option("--compare", options.compare_model,
                 "A second model of the scene (e.g. --color ldr): view_NNN_ldr_hdr.png shows it beside MODEL")
      ->check(CLI::ExistingFile);

  app.require_subcommand(0, 1);
  CLI::App* merge = app.add_subcommand(
      "merge", "HDR merge of a static exposure stack (eq. 3) with fusion's radiometric weights into one EXR: "
               "R G B (linear radiance, map scale), confidence (sum of weights), saturation (eq. 5 where never valid)");
  fs::path merge_list, merge_crf, merge_vignetting, merge_output;
  merge->add_option("LIST", merge_list, "Exposure stack: list file ('path exposure_ms' lines) or sequence directory")
      ->required();
  merge->add_option("--crf", merge_crf, "Inverse response (CRF) file of hdrslam-calibrate-crf")->required()
      ->check(CLI::ExistingFile);
  merge->add_option("--vignetting", merge_vignetting, "Vignetting map (EXR) [default: none]")->check(CLI::ExistingFile);
  merge->add_option("-o,--output", merge_output, "Output EXR (refused if it exists, unless --overwrite)")->required();
  merge->add_flag("--overwrite", options.overwrite, "Replace an existing output");

  auto check_options = [&] {  // the options from the flags, before the camera file is read
    if (ply || exr || preview) options.write_ply = ply, options.write_exr = exr, options.write_previews = preview;
    options.tonemap.op = TonemapOperatorFromString(tonemap);
    options.ply_encoding = ascii ? PlyEncoding::kAscii : PlyEncoding::kBinaryLittleEndian;
    options.exr_type = exr_float ? ExrPixelType::kFloat : ExrPixelType::kHalf;
    if (!states.empty()) {
      auto has = [&](const char* s) { return std::find(states.begin(), states.end(), s) != states.end(); };
      options.filter.keep_valid = has("valid"), options.filter.keep_underexposed = has("under");
      options.filter.keep_overexposed = has("over");
    }
    options.filter.box.reset();
    if (box.size() == 6)
      options.filter.box = {{Eigen::Vector3f(box[0], box[1], box[2]), Eigen::Vector3f(box[3], box[4], box[5])}};
    options.poses.clear();
    if (pose.size() == 7) {
      const Eigen::Quaterniond q(pose[6], pose[3], pose[4], pose[5]);
      if (!Eigen::Vector4d(pose.data() + 3).allFinite() || !Eigen::Vector3d(pose.data()).allFinite() ||
          std::abs(q.norm() - 1.0) > 1e-3)
        throw CLI::ValidationError("--pose", "needs 7 finite numbers with a unit quaternion QX QY QZ QW");
      options.poses.push_back(Eigen::Translation3d(pose[0], pose[1], pose[2]) * q.normalized());
    }
    if (up.size() == 3) options.orbit.up = Eigen::Vector3d(up[0], up[1], up[2]);
    options.Check();
  };
  return RunTool(app, context, argc, argv, check_options, [&] {
    if (merge->parsed()) {
      std::vector<fs::path> inputs = {merge_list, merge_crf, merge_vignetting};
      for (const StackImage& image : ReadExposureStack(merge_list).images) inputs.push_back(image.path);
      CheckOutputPath(merge_output);  // first: a device or FIFO is named as such, with or without --overwrite
      CheckNotAnInput(merge_output, inputs, OutputKind::kFile);
      CheckOverwrite(merge_output, options.overwrite);
      const HdrMergeResult result = MergeExposureStackFiles(merge_list, merge_crf, merge_vignetting);
      WriteHdrMergeExr(merge_output, result);
      spdlog::info("{}; wrote {}", result.BriefReport(), merge_output.string());
      return 0;
    }
    if (model.empty()) throw CLI::RequiredError("MODEL");
    if (output.empty()) throw CLI::RequiredError("--output");
    if (!camera.empty()) {
      const CameraInfo info = ReadCameraYaml(camera);
      options.intrinsics = {info.width, info.height, static_cast<float>(info.fx), static_cast<float>(info.fy),
                            static_cast<float>(info.cx), static_cast<float>(info.cy)};
    }
    options.stop = InstallInterruptFlag();  // Ctrl-C: stop at the next view, remove the partial output, exit 130
    // Its errors name their files; an allocation failure (a huge --camera) names the model.
    const ExportResult result =
        RethrowNamingFile(model, [&] { return ExportModel(model, output, options); }, FileNaming::kAllocationFailures);
    spdlog::info("{}", result.BriefReport());
    spdlog::info("wrote {}", output.string());
    return 0;
  });
}
