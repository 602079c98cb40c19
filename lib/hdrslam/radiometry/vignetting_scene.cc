// The vignetting calibration from a scene (radiometry/vignetting_calibration.h): surface points seen at many
// image positions.
#include "hdrslam/radiometry/vignetting_calibration.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include <opencv2/imgproc.hpp>
#include <spdlog/fmt/fmt.h>
#include <spdlog/spdlog.h>

#include "hdrslam/geometry/pinhole.h"
#include "hdrslam/io/image_io.h"
#include "hdrslam/io/sequence.h"
#include "hdrslam/radiometry/vignetting.h"
#include "hdrslam/radiometry/vignetting_calibration_internal.h"
#include "hdrslam/radiometry/vignetting_costs.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/input_file.h"
#include "hdrslam/util/parallel.h"
#include "hdrslam/util/progress.h"
#include "hdrslam/util/timer.h"

namespace hdrslam {
namespace fs = std::filesystem;
using namespace vignetting_internal;

// ---------------------------------------------------------------------------------------------- loading
std::vector<SceneFrame> LoadSceneFrames(const fs::path& directory, CameraInfo* camera, int frame_stride) {
  HDRSLAM_CHECK(frame_stride >= 1, "frame stride {} must be >= 1", frame_stride);
  if (!fs::is_directory(directory)) ThrowFileError(directory, "not a sequence directory");
  SequenceReadOptions read_options;
  read_options.require_depth = true;
  const Sequence sequence = ReadSequence(directory, read_options);
  if (!sequence.has_exposures)
    ThrowFileError(directory / "exposure.txt", "missing: scene mode needs the exposure time of every frame");
  if (!sequence.has_groundtruth)
    ThrowFileError(directory / "groundtruth.txt", "missing: scene mode needs the camera pose of every frame");
  const CameraInfo& info = sequence.camera;
  std::vector<const SequenceFrame*> selected;
  for (std::size_t k = 0; k < sequence.frames.size(); k += frame_stride) {
    const SequenceFrame& frame = sequence.frames[k];
    if (!frame.exposure || !(frame.exposure->exposure_ms > 0.0))
      ThrowFileError(frame.rgb, "no positive exposure time in exposure.txt for this frame");
    if (!frame.world_from_camera) ThrowFileError(frame.rgb, "no pose in groundtruth.txt for this frame");
    if (!frame.depth) ThrowFileError(frame.rgb, "no depth image for this frame");
    const ImageInfo rgb = ReadImageInfo(frame.rgb);
    if (rgb.width != info.width || rgb.height != info.height || rgb.bits != 8)
      ThrowFileError(frame.rgb, fmt::format("image is {}x{} with {} bits; the camera is {}x{} with 8", rgb.width,
                                            rgb.height, rgb.bits, info.width, info.height));
    const ImageInfo depth = ReadImageInfo(*frame.depth);
    if (depth.width != info.width || depth.height != info.height || depth.channels != 1 ||
        (depth.bits != 16 && depth.bits != 32))
      ThrowFileError(*frame.depth, fmt::format("depth is {}x{}, {} channel(s), {} bits; expected {}x{}, one 16-bit "
                                               "or float channel", depth.width, depth.height, depth.channels,
                                               depth.bits, info.width, info.height));
    selected.push_back(&frame);
  }
  if (selected.size() < 2) ThrowFileError(directory, "scene mode needs at least 2 frames");
  std::vector<SceneFrame> frames;
  Progress progress("reading scene frames", selected.size());
  for (const SequenceFrame* frame : selected) {
    SceneFrame out;
    out.rgb = ReadRgb8(frame->rgb);
    const cv::Mat depth = ReadImage(*frame->depth);
    if (depth.depth() == CV_16U)
      depth.convertTo(out.depth_m, CV_32F, 1.0 / info.depth_scale);
    else
      depth.convertTo(out.depth_m, CV_32F);
    out.exposure_ms = frame->exposure->exposure_ms;
    out.gain = frame->exposure->gain;
    out.world_from_camera = *frame->world_from_camera;
    out.source = frame->rgb.string();
    frames.push_back(std::move(out));
    progress.Step();
  }
  if (camera) *camera = info;
  return frames;
}

// ------------------------------------------------------------------------------------------------ scene
namespace {

struct SceneObservation {
  float u, v;                 // pixel position
  std::array<float, 3> value; // U(I) / (t gain), bilinear; kInvalid where a neighbour is not valid
};

struct ScenePoint {
  std::vector<SceneObservation> observations;
};

// Bilinear sample of a linearised image (CV_32FC3, kInvalid marks invalid) per channel.
std::array<float, 3> SampleBilinear(const cv::Mat& linear, float u, float v) {
  const int x0 = static_cast<int>(std::floor(u)), y0 = static_cast<int>(std::floor(v));
  const float fx = u - x0, fy = v - y0;
  std::array<float, 3> out{};
  const cv::Vec3f& a = linear.at<cv::Vec3f>(y0, x0);
  const cv::Vec3f& b = linear.at<cv::Vec3f>(y0, x0 + 1);
  const cv::Vec3f& c = linear.at<cv::Vec3f>(y0 + 1, x0);
  const cv::Vec3f& d = linear.at<cv::Vec3f>(y0 + 1, x0 + 1);
  for (int ch = 0; ch < 3; ++ch) {
    if (a[ch] <= 0 || b[ch] <= 0 || c[ch] <= 0 || d[ch] <= 0) {
      out[ch] = kInvalid;
      continue;
    }
    out[ch] = (1 - fx) * (1 - fy) * a[ch] + fx * (1 - fy) * b[ch] + (1 - fx) * fy * c[ch] + fx * fy * d[ch];
  }
  return out;
}

}  // namespace

VignettingCalibrationResult CalibrateVignettingFromScene(const std::vector<SceneFrame>& frames,
                                                         const CameraInfo& camera, const InverseResponse& crf,
                                                         const SceneCalibrationOptions& options) {
  options.Check();
  camera.Check();
  Timer total_timer;
  VignettingCalibrationResult result;
  result.mode = "scene";
  result.gauge = "V has maximum 1 (the centre node is held at log V = 0 during the fit, then the map is rescaled); "
                 "the scene is static and Lambertian, exposures and gains are known";
  HDRSLAM_CHECK(frames.size() >= 2, "scene mode: {} frames given, at least 2 needed", frames.size());
  const int width = camera.width, height = camera.height;
  for (const SceneFrame& frame : frames) {
    HDRSLAM_CHECK(frame.rgb.type() == CV_8UC3 && frame.rgb.cols == width && frame.rgb.rows == height,
                  "{}: expected an 8-bit RGB image of the camera's size {}x{}", frame.source, width, height);
    HDRSLAM_CHECK(frame.depth_m.type() == CV_32F && frame.depth_m.size() == frame.rgb.size(),
                  "{}: depth must be CV_32F metres of the image's size", frame.source);
    HDRSLAM_CHECK(std::isfinite(frame.exposure_ms) && frame.exposure_ms > 0.0 && frame.gain > 0.0,
                  "{}: exposure {} ms and gain {} must be > 0", frame.source, frame.exposure_ms, frame.gain);
  }
  const int num_frames = static_cast<int>(frames.size());

  // Linearised frames, eq. (2) without V: U(I) / (t gain).
  const LinearTable lut = MakeLinearTable(crf);
  std::vector<cv::Mat> linear(num_frames);
  std::vector<Eigen::Isometry3d> camera_from_world(num_frames);
  ParallelFor(0, num_frames, [&](std::size_t k) {
    linear[k] = cv::Mat(height, width, CV_32FC3);
    const double scale = 1.0 / (frames[k].exposure_ms * frames[k].gain);
    for (int y = 0; y < height; ++y)
      for (int x = 0; x < width; ++x)
        for (int c = 0; c < 3; ++c) {
          const float u = lut[c][frames[k].rgb.at<cv::Vec3b>(y, x)[c]];
          linear[k].at<cv::Vec3f>(y, x)[c] = u > 0.0f ? static_cast<float>(u * scale) : kInvalid;
        }
    camera_from_world[k] = frames[k].world_from_camera.inverse();
  });

  // Surface points from keyframes and their observations in all frames (occlusion by depth consistency).
  const PinholeCamera lens(camera.fx, camera.fy, camera.cx, camera.cy, camera.distortion);
  std::vector<ScenePoint> points;
  const int border = options.border_px;
  // Long sequences: keyframes are sampled more sparsely so that about twice max_points candidates are made in
  // all (they are thinned to max_points below), and each point is looked up in every frame_step-th frame only.
  const int num_keyframes = (num_frames + options.keyframe_stride - 1) / options.keyframe_stride;
  const double per_keyframe = 2.0 * options.max_points / num_keyframes;
  const int step = std::max(options.sample_step_px,
                            static_cast<int>(std::ceil(std::sqrt(static_cast<double>(width) * height / per_keyframe))));
  const int frame_step = std::max(1, (num_frames + options.max_observations_per_point - 1) /
                                         options.max_observations_per_point);
  for (int kf = 0; kf < num_frames; kf += options.keyframe_stride) {
    std::vector<std::vector<ScenePoint>> rows((height - 2 * border) / step + 1);
    ParallelFor(0, rows.size(), [&](std::size_t r) {
      const int y = border + static_cast<int>(r) * step;
      if (y >= height - border) return;
      for (int x = border; x < width - border; x += step) {
        const float z = frames[kf].depth_m.at<float>(y, x);
        const cv::Vec3f& centre = linear[kf].at<cv::Vec3f>(y, x);
        if (!(z > 0.0f) || centre[1] <= 0.0f) continue;
        const cv::Vec3f &l = linear[kf].at<cv::Vec3f>(y, x - 1), &rr = linear[kf].at<cv::Vec3f>(y, x + 1);
        const cv::Vec3f &up = linear[kf].at<cv::Vec3f>(y - 1, x), &dn = linear[kf].at<cv::Vec3f>(y + 1, x);
        if (l[1] <= 0 || rr[1] <= 0 || up[1] <= 0 || dn[1] <= 0) continue;
        const double gradient = 0.5 * std::hypot(rr[1] - l[1], dn[1] - up[1]) / centre[1];
        if (gradient > options.max_relative_gradient) continue;
        const Eigen::Vector3d world = frames[kf].world_from_camera * lens.Backproject(x, y, z);
        ScenePoint point;
        float min_u = 1e9f, max_u = -1e9f, min_v = 1e9f, max_v = -1e9f;
        for (int k = kf % frame_step; k < num_frames; k += frame_step) {  // the keyframe itself included
          const Eigen::Vector3d p = camera_from_world[k] * world;
          if (p.z() <= 0.0) continue;
          const Eigen::Vector2d pixel = lens.Project(p);  // raw pixel: V is a property of the sensor
          const double u = pixel.x(), v = pixel.y();
          if (u < border || v < border || u > width - 1 - border || v > height - 1 - border) continue;
          const float measured = frames[k].depth_m.at<float>(static_cast<int>(std::lround(v)), static_cast<int>(std::lround(u)));
          if (!(measured > 0.0f) || std::abs(measured - p.z()) > options.depth_tolerance * p.z()) continue;
          SceneObservation observation{static_cast<float>(u), static_cast<float>(v),
                                       SampleBilinear(linear[k], static_cast<float>(u), static_cast<float>(v))};
          point.observations.push_back(observation);
          min_u = std::min(min_u, observation.u), max_u = std::max(max_u, observation.u);
          min_v = std::min(min_v, observation.v), max_v = std::max(max_v, observation.v);
        }
        if (static_cast<int>(point.observations.size()) < options.min_observations) continue;
        if (std::hypot(max_u - min_u, max_v - min_v) < options.min_position_spread_px) continue;
        rows[r].push_back(std::move(point));
      }
    });
    for (auto& row : rows)
      for (auto& point : row) points.push_back(std::move(point));
  }
  if (static_cast<int>(points.size()) > options.max_points) {
    std::vector<ScenePoint> thinned;
    const double step = static_cast<double>(points.size()) / options.max_points;
    for (int i = 0; i < options.max_points; ++i) thinned.push_back(std::move(points[static_cast<std::size_t>(i * step)]));
    points = std::move(thinned);
  }
  result.num_frames = num_frames;
  result.num_cells_or_points = static_cast<int>(points.size());
  if (points.size() < 10) {
    result.message = fmt::format("only {} surface points were seen at different image positions; move the camera "
                                 "more (or check poses and depth)", points.size());
    return result;
  }

  // Joint fit per channel: log L per point (Schur-eliminated) and log V on the node grid.
  const int spacing = options.grid_spacing_px;
  const int gnx = (width - 1 + spacing - 1) / spacing + 1, gny = (height - 1 + spacing - 1) / spacing + 1;
  const double h = static_cast<double>(spacing) / std::max(width, height);
  std::vector<cv::Mat> planes(3);
  Timer solve_timer;
  Progress progress("scene vignetting fit (3 channels)", 3);
  for (int c = 0; c < 3; ++c, progress.Step()) {
    std::vector<double> nodes(static_cast<std::size_t>(gnx) * gny, 0.0);
    std::vector<double> log_radiance(points.size(), 0.0);
    ceres::Problem problem;
    auto ordering = std::make_shared<ceres::ParameterBlockOrdering>();
    std::vector<ceres::ResidualBlockId> ids;
    for (std::size_t p = 0; p < points.size(); ++p) {
      double sum = 0.0;
      int n = 0;
      for (const auto& o : points[p].observations)
        if (o.value[c] > 0.0f) sum += std::log(o.value[c]), ++n;
      if (n < options.min_observations) continue;
      log_radiance[p] = sum / n;
      for (const auto& o : points[p].observations) {
        if (o.value[c] <= 0.0f) continue;
        const double gx = o.u / spacing, gy = o.v / spacing;
        const int i0 = std::clamp(static_cast<int>(gx), 0, gnx - 2), j0 = std::clamp(static_cast<int>(gy), 0, gny - 2);
        double* n00 = &nodes[j0 * gnx + i0];
        ids.push_back(problem.AddResidualBlock(
            SceneObservationCost::Create(std::log(o.value[c]), gx - i0, gy - j0, 1.0 / options.noise_sigma),
            new ceres::CauchyLoss(options.loss_scale), &log_radiance[p], n00, n00 + 1, n00 + gnx, n00 + gnx + 1));
      }
      ordering->AddElementToGroup(&log_radiance[p], 0);
    }
    if (ids.empty()) {
      result.message = fmt::format("channel {}: no valid observations", ChannelName(c));
      return result;
    }
    // Second-difference prior along rows and columns; nodes untouched by data are fixed by it alone.
    const double inv_sigma = 1.0 / (options.curvature_sigma * h * h);
    for (int j = 0; j < gny; ++j)
      for (int i = 0; i < gnx; ++i) {
        double* node = &nodes[j * gnx + i];
        if (i > 0 && i < gnx - 1)
          problem.AddResidualBlock(SecondDifferenceCost::Create(inv_sigma), nullptr, node - 1, node, node + 1);
        if (j > 0 && j < gny - 1)
          problem.AddResidualBlock(SecondDifferenceCost::Create(inv_sigma), nullptr, node - gnx, node, node + gnx);
      }
    for (double& node : nodes)
      if (problem.HasParameterBlock(&node)) ordering->AddElementToGroup(&node, 1);
    double* centre = &nodes[(gny / 2) * gnx + gnx / 2];
    if (problem.HasParameterBlock(centre)) problem.SetParameterBlockConstant(centre);
    const std::string failure =
        SolveChannel(problem, options.solver, ordering, ids, options.noise_sigma, "scene", c, result.channels[c]);
    if (!failure.empty()) {
      result.message = failure;
      return result;
    }
    // Per-pixel map: the node grid interpolated bilinearly (in log V).
    planes[c] = cv::Mat(height, width, CV_32F);
    for (int y = 0; y < height; ++y)
      for (int x = 0; x < width; ++x) {
        const double gx = static_cast<double>(x) / spacing, gy = static_cast<double>(y) / spacing;
        const int i0 = std::clamp(static_cast<int>(gx), 0, gnx - 2), j0 = std::clamp(static_cast<int>(gy), 0, gny - 2);
        const double fx = gx - i0, fy = gy - j0;
        const double* n00 = &nodes[j0 * gnx + i0];
        const double log_v = (1 - fx) * (1 - fy) * n00[0] + fx * (1 - fy) * n00[1] + (1 - fx) * fy * n00[gnx] +
                             fx * fy * n00[gnx + 1];
        planes[c].at<float>(y, x) = static_cast<float>(std::exp(log_v));
      }
  }
  result.solve_seconds = solve_timer.ElapsedSeconds();
  result.map = NormalizeMap(planes, 0.0);
  Summarise(result.map, result.channels);
  FitRadialModels(result.map, options.radial, result.channels);
  result.ok = true;
  result.total_seconds = total_timer.ElapsedSeconds();
  return result;
}

}  // namespace hdrslam
