#include "hdrslam/export/model_export.h"

#include <spdlog/spdlog.h>

#include "hdrslam/export/previews.h"
#include "hdrslam/io/image_io.h"
#include "hdrslam/io/trajectory.h"
#include "hdrslam/radiometry/display.h"
#include "hdrslam/slam/surfel_ply.h"
#include "hdrslam/util/atomic_file.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/progress.h"

namespace hdrslam {
namespace fs = std::filesystem;
namespace {

// "model_ldr/model.ply": a title that tells two model.ply files apart.
std::string Title(const fs::path& path) { return (path.parent_path().filename() / path.filename()).string(); }

// The colour-confidence range of the figure-7 view: the 1st to 99th percentile of the valid surfels, so one
// colour scale holds for every view of the model.
std::pair<double, double> ConfidenceRange(const SurfelPlyData& data) {
  std::vector<double> values;
  for (std::size_t i = 0; i < data.size(); ++i)
    if (data.color_state[i] == static_cast<std::uint8_t>(SurfelPlyColourState::kValid) && data.color_confidence[i] > 0)
      values.push_back(data.color_confidence[i]);
  if (values.empty()) return {1.0, 1.0};
  const double lo = Percentile(values, 1.0), hi = Percentile(values, 99.0);
  return {lo, std::max(hi, lo)};
}

SurfelMap ReadModel(const fs::path& path, const SurfelFilter& filter) {
  SurfelPlyData data = ReadSurfelPly(path);
  FilterSurfels(filter, &data);
  return ToSurfelMap(data);
}

}  // namespace

bool ExportOptions::Check() const {
  HDRSLAM_CHECK(write_ply || write_exr || write_previews, "ExportOptions: no output asked for");
  filter.Check();
  tonemap.Check();
  render.Check();
  if (poses_file.empty() && poses.empty()) orbit.Check();
  HDRSLAM_CHECK(intrinsics.width > 0 && intrinsics.height > 0 && intrinsics.width <= 16384 &&
                    intrinsics.height <= 16384,
                "ExportOptions.intrinsics: the image size must be in [1, 16384], got {}x{}", intrinsics.width,
                intrinsics.height);
  HDRSLAM_CHECK(intrinsics.fx > 0 && intrinsics.fy > 0 && std::isfinite(intrinsics.cx) && std::isfinite(intrinsics.cy),
                "ExportOptions.intrinsics: need fx, fy > 0 and finite cx, cy");
  for (const Eigen::Isometry3d& pose : poses)
    HDRSLAM_CHECK(pose.matrix().allFinite(), "ExportOptions.poses: a pose is not finite");
  return true;
}

std::string ExportResult::BriefReport() const {
  return fmt::format("{} of {} surfels kept; {} views; {} files written", surfels_kept, surfels_read, views,
                     written.size());
}

std::string ViewFileName(int view, const std::string& suffix) { return fmt::format("view_{:03d}{}", view, suffix); }

ExportResult ExportModel(const fs::path& model, const fs::path& output_dir, const ExportOptions& options) {
  options.Check();
  // Views first (a bad pose file fails before the model is read), then the targets.
  std::vector<StampedPose> views;
  const bool render = options.write_exr || options.write_previews;
  if (render) {
    if (!options.poses_file.empty()) {
      views = ReadTumTrajectory(options.poses_file);
      if (views.empty()) ThrowFileError(options.poses_file, "no poses");
    } else {
      for (std::size_t k = 0; k < options.poses.size(); ++k) views.push_back({static_cast<double>(k), options.poses[k]});
    }
  }
  const int view_count = !render ? 0 : views.empty() ? options.orbit.views : static_cast<int>(views.size());
  const std::string tonemap_name = ToString(options.tonemap.op);
  std::vector<fs::path> targets;
  if (options.write_ply) targets.push_back(output_dir / "model.ply");
  if (render) targets.push_back(output_dir / "views.txt");
  for (int k = 0; k < view_count; ++k) {
    if (options.write_exr) targets.push_back(output_dir / ViewFileName(k, ".exr"));
    if (!options.write_previews) continue;
    for (const std::string& suffix : {"_" + tonemap_name, std::string("_saturation"), std::string("_confidence")})
      targets.push_back(output_dir / ViewFileName(k, suffix + ".png"));
    if (!options.compare_model.empty()) targets.push_back(output_dir / ViewFileName(k, "_ldr_hdr.png"));
  }
  if (!options.overwrite)
    for (const fs::path& target : targets)
      if (fs::exists(target)) ThrowFileError(target, "exists (use --overwrite to replace it)");
  std::error_code ec;
  fs::create_directories(output_dir, ec);
  if (ec || !fs::is_directory(output_dir)) ThrowFileError(output_dir, "cannot create the output directory");

  ExportResult result;
  AtomicOutputs outputs;  // all or nothing
  auto add = [&](const fs::path& target) {
    result.written.push_back(target);
    return outputs.Add(target);
  };

  SurfelPlyData data = ReadSurfelPly(model);
  result.surfels_read = data.size();
  FilterSurfels(options.filter, &data);
  result.surfels_kept = data.size();
  spdlog::info("{}: {} surfels, {} kept by the filter", model.string(), result.surfels_read, result.surfels_kept);
  if (result.surfels_kept == 0 && result.surfels_read > 0)
    spdlog::warn("{}: the filter keeps no surfel (check --box, --states, --min-confidence, --min-weight)",
                 model.string());
  if (options.write_ply) {
    PlyExportOptions ply_options;
    ply_options.tonemap = options.tonemap;
    ply_options.encoding = options.ply_encoding;
    if (options.tonemap.op == TonemapOperator::kLocal)
      spdlog::warn("the local tonemap works on images: model.ply is coloured with reinhard");
    result.ply = WriteExportPly(add(output_dir / "model.ply"), data, ply_options);
    spdlog::info("model.ply: {}", result.ply->BriefReport());
  }
  if (!render) {
    outputs.CommitAll();
    return result;
  }

  const auto [min_confidence, max_confidence] = ConfidenceRange(data);
  const SurfelMap map = ToSurfelMap(data);
  data = SurfelPlyData();  // the renders need only the map
  if (views.empty())
    for (const Eigen::Isometry3d& pose : OrbitPoses(map, options.intrinsics, options.orbit))
      views.push_back({static_cast<double>(views.size()), pose});
  SurfelMap compare;
  if (!options.compare_model.empty()) compare = ReadModel(options.compare_model, options.filter);
  WriteTumTrajectory(add(output_dir / "views.txt"), views);

  Progress progress("render", views.size(), "views");
  ModelPrediction scratch;
  for (int k = 0; k < static_cast<int>(views.size()); ++k) {
    const ModelView view = RenderModelView(map, views[k].world_from_camera, options.intrinsics, options.render, &scratch);
    if (options.write_exr) WriteModelViewExr(add(output_dir / ViewFileName(k, ".exr")), view, options.intrinsics, options.exr_type);
    if (options.write_previews) {
      const cv::Mat tonemapped = TonemappedPreview(view, options.tonemap);
      WriteImage(add(output_dir / ViewFileName(k, "_" + tonemap_name + ".png")), tonemapped);
      WriteImage(add(output_dir / ViewFileName(k, "_saturation.png")), SaturationPreview(view));
      WriteImage(add(output_dir / ViewFileName(k, "_confidence.png")),
                 ConfidencePreview(view, min_confidence, max_confidence));
      if (!options.compare_model.empty()) {
        const ModelView other =
            RenderModelView(compare, views[k].world_from_camera, options.intrinsics, options.render, &scratch);
        WriteImage(add(output_dir / ViewFileName(k, "_ldr_hdr.png")),
                   SideBySide(TonemappedPreview(other, options.tonemap), Title(options.compare_model), tonemapped,
                              Title(model)));
      }
    }
    progress.Step();
  }
  progress.Done();
  result.views = static_cast<int>(views.size());
  outputs.CommitAll();
  return result;
}

}  // namespace hdrslam
