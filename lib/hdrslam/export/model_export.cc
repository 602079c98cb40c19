#include "hdrslam/export/model_export.h"

#include <algorithm>

#include <spdlog/spdlog.h>

#include "hdrslam/export/previews.h"
#include "hdrslam/io/image_io.h"
#include "hdrslam/io/trajectory.h"
#include "hdrslam/radiometry/display.h"
#include "hdrslam/slam/surfel_ply.h"
#include "hdrslam/util/atomic_file.h"
#include "hdrslam/util/check_options.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/interrupt.h"
#include "hdrslam/util/output_paths.h"
#include "hdrslam/util/progress.h"
#include "hdrslam/util/statistics.h"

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

// A hidden temporary of AtomicFile (".NAME.tmpPID-N.EXT"), e.g. of an older build killed while writing.
bool IsTemporary(const std::string& name) { return name.rfind('.', 0) == 0 && name.find(".tmp") != std::string::npos; }

ExportResult ExportInto(const fs::path& model, const fs::path& output_dir, const fs::path& partial,
                        const std::vector<std::string>& names, std::vector<StampedPose> views,
                        const ExportOptions& options);

}  // namespace

bool ExportOptions::Check() const {
  HDRSLAM_CHECK(write_ply || write_exr || write_previews, "ExportOptions: no output asked for");
  filter.Check();
  tonemap.Check();
  render.Check();
  if (poses_file.empty() && poses.empty()) orbit.Check();
  HDRSLAM_CHECK_OPTION_IN(ExportOptions, intrinsics.width, 1, 16384);
  HDRSLAM_CHECK_OPTION_IN(ExportOptions, intrinsics.height, 1, 16384);
  HDRSLAM_CHECK_OPTION_GT(ExportOptions, intrinsics.fx, 0);
  HDRSLAM_CHECK_OPTION_GT(ExportOptions, intrinsics.fy, 0);
  HDRSLAM_CHECK_OPTION_FINITE(ExportOptions, intrinsics.cx);
  HDRSLAM_CHECK_OPTION_FINITE(ExportOptions, intrinsics.cy);
  for (const Eigen::Isometry3d& pose : poses)
    HDRSLAM_CHECK(pose.matrix().allFinite(), "ExportOptions.poses: a pose is not finite");
  return true;
}

std::string ExportResult::BriefReport() const {
  return fmt::format("{} of {} surfels kept; {} views; {} files written", surfels_kept, surfels_read, views,
                     written.size());
}

std::string ViewFileName(int view, const std::string& suffix) { return fmt::format("view_{:03d}{}", view, suffix); }

// Moves the complete files of `partial` into `output`, all at once where the file system allows: the other files
// OUTDIR holds (not this export's) are hard-linked into `partial`, which then replaces OUTDIR in one atomic exchange
// (CommitDirectory), so OUTDIR shows either every previous file or every new one. Where that cannot work (OUTDIR
// holds a directory, a file system without hard links, OUTDIR "." or a mount point), each file is renamed into
// place on its own: each is still the previous or the new complete file, but a kill part-way leaves a mix.
void CommitExportFiles(const fs::path& partial, const fs::path& output, const std::vector<std::string>& names) {
  std::error_code ec;
  bool whole = output.has_filename() && output.filename() != "." && output.filename() != "..";
  if (whole && fs::exists(output, ec)) {
    for (const auto& entry : fs::directory_iterator(output, ec)) {
      const std::string name = entry.path().filename().string();
      if (fs::exists(partial / name) || IsTemporary(name)) continue;  // replaced by ours, or a stale temporary
      if (entry.symlink_status(ec).type() == fs::file_type::directory) {
        whole = false;
        break;
      }
      fs::create_hard_link(entry.path(), partial / name, ec);
      if (ec) {
        whole = false;
        break;
      }
    }
    if (ec) whole = false;
  }
  if (whole) {
    CommitDirectory(partial, output);
    return;
  }
  fs::create_directories(output, ec);
  for (const std::string& name : names) {
    fs::rename(partial / name, output / name, ec);
    if (ec) ThrowFileError(output / name, "cannot move the output into place: " + ec.message());
  }
  fs::remove_all(partial, ec);
}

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
  std::vector<std::string> names;
  if (options.write_ply) names.push_back("model.ply");
  if (render) names.push_back("views.txt");
  for (int k = 0; k < view_count; ++k) {
    if (options.write_exr) names.push_back(ViewFileName(k, ".exr"));
    if (!options.write_previews) continue;
    for (const std::string& suffix : {"_" + tonemap_name, std::string("_saturation"), std::string("_confidence")})
      names.push_back(ViewFileName(k, suffix + ".png"));
    if (!options.compare_model.empty()) names.push_back(ViewFileName(k, "_ldr_hdr.png"));
  }
  const fs::path output = WithoutTrailingSeparators(output_dir);
  std::error_code ec;
  if (fs::exists(output, ec) && !fs::is_directory(output, ec)) ThrowFileError(output, "exists and is not a directory");
  // OUTDIR keeps the files that are not this export's, so only the files written must not be inputs.
  const std::vector<fs::path> inputs = {model, options.compare_model, options.poses_file};
  for (const std::string& name : names) {
    ResolveOutputFile(output / name);  // a regular file or nothing (not a device or a directory)
    CheckNotAnInput(output / name, inputs, OutputKind::kFile);
    CheckOverwrite(output / name, options.overwrite);
  }
  // Everything is written into this run's partial directory, under OUTDIR's lock, and moved into OUTDIR at the end
  // (CommitExport), all files at once.
  StagedDirectory staged(output);
  ExportResult result = ExportInto(model, output, staged.partial(), names, views, options);
  CommitExportFiles(staged.partial(), staged.target(), names);
  staged.MarkCommitted();
  return result;
}

namespace {

ExportResult ExportInto(const fs::path& model, const fs::path& output_dir, const fs::path& partial,
                        const std::vector<std::string>& names, std::vector<StampedPose> views,
                        const ExportOptions& options) {
  const bool render = options.write_exr || options.write_previews;
  const std::string tonemap_name = ToString(options.tonemap.op);
  ExportResult result;
  auto add = [&](const std::string& name) {
    HDRSLAM_CHECK(std::find(names.begin(), names.end(), name) != names.end(), "export: {} is not a target", name);
    result.written.push_back(output_dir / name);
    return partial / name;
  };

  SurfelPlyData data = ReadSurfelPly(model);
  ThrowIfInterrupted(options.stop);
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
    result.ply = WriteExportPly(add("model.ply"), data, ply_options);
    spdlog::info("model.ply: {}", result.ply->BriefReport());
  }
  if (!render) return result;

  const auto [min_confidence, max_confidence] = ConfidenceRange(data);
  const SurfelMap map = ToSurfelMap(data);
  data = SurfelPlyData();  // the renders need only the map
  if (views.empty())
    for (const Eigen::Isometry3d& pose : OrbitPoses(map, options.intrinsics, options.orbit))
      views.push_back({static_cast<double>(views.size()), pose});
  SurfelMap compare;
  if (!options.compare_model.empty()) compare = ReadModel(options.compare_model, options.filter);
  WriteTumTrajectory(add("views.txt"), views);

  Progress progress("render", views.size(), "views");
  ModelPrediction scratch;
  for (int k = 0; k < static_cast<int>(views.size()); ++k) {
    ThrowIfInterrupted(options.stop);  // between views: the partial directory goes with the StagedDirectory
    const ModelView view = RenderModelView(map, views[k].world_from_camera, options.intrinsics, options.render, &scratch);
    if (options.write_exr) WriteModelViewExr(add(ViewFileName(k, ".exr")), view, options.intrinsics, options.exr_type);
    if (options.write_previews) {
      const cv::Mat tonemapped = TonemappedPreview(view, options.tonemap);
      WriteImage(add(ViewFileName(k, "_" + tonemap_name + ".png")), tonemapped);
      WriteImage(add(ViewFileName(k, "_saturation.png")), SaturationPreview(view));
      WriteImage(add(ViewFileName(k, "_confidence.png")),
                 ConfidencePreview(view, min_confidence, max_confidence));
      if (!options.compare_model.empty()) {
        const ModelView other =
            RenderModelView(compare, views[k].world_from_camera, options.intrinsics, options.render, &scratch);
        WriteImage(add(ViewFileName(k, "_ldr_hdr.png")),
                   SideBySide(TonemappedPreview(other, options.tonemap), Title(options.compare_model), tonemapped,
                              Title(model)));
      }
    }
    spdlog::debug("view {} written ({} of {})", k, k + 1, views.size());
    progress.Step();
  }
  progress.Done();
  result.views = static_cast<int>(views.size());
  return result;
}

}  // namespace

}  // namespace hdrslam
