#include "hdrslam/export/model_view.h"

#include <algorithm>
#include <cmath>

#include "hdrslam/geometry/rigid.h"
#include "hdrslam/io/image_io.h"
#include "hdrslam/radiometry/display.h"
#include "hdrslam/slam/surfel_ply.h"
#include "hdrslam/util/check_options.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/parallel.h"
#include "hdrslam/util/statistics.h"

namespace hdrslam {
namespace {

constexpr double kPi = 3.14159265358979323846;

std::string PoseString(const Eigen::Isometry3d& pose) {
  const Eigen::Quaterniond q(pose.rotation());
  const Eigen::Vector3d t = pose.translation();
  return fmt::format("{:.9g} {:.9g} {:.9g} {:.9g} {:.9g} {:.9g} {:.9g}", t.x(), t.y(), t.z(), q.x(), q.y(), q.z(),
                     q.w());
}

}  // namespace

bool ModelRenderOptions::Check() const {
  HDRSLAM_CHECK_OPTION_FINITE_GT(ModelRenderOptions, max_depth_m, 0);
  HDRSLAM_CHECK_OPTION_IN_CLOSED_OPEN(ModelRenderOptions, same_surface_depth_fraction, 0, 1);
  return true;
}

ModelView RenderModelView(const SurfelMap& map, const Eigen::Isometry3d& world_from_camera,
                          const Intrinsics& intrinsics, const ModelRenderOptions& options, ModelPrediction* scratch) {
  options.Check();
  HDRSLAM_CHECK(world_from_camera.matrix().allFinite(), "RenderModelView: the camera pose is not finite");
  ModelPrediction local;
  ModelPrediction& prediction = scratch ? *scratch : local;
  PredictionOptions prediction_options;
  prediction_options.stable_weight = 0.0f;  // every surfel of the (filtered) model is drawn
  prediction_options.max_depth_m = options.max_depth_m;
  prediction_options.same_surface_depth_fraction = options.same_surface_depth_fraction;
  prediction_options.num_threads = options.num_threads;
  PredictView(map, world_from_camera, intrinsics, 0, prediction_options, &prediction);

  ModelView view;
  view.world_from_camera = world_from_camera;
  view.radiance = prediction.radiance.clone();
  view.depth = prediction.depth.clone();
  view.saturation = prediction.saturation.clone();
  const cv::Size size(intrinsics.width, intrinsics.height);
  view.normal = cv::Mat(size, CV_32FC3, cv::Scalar::all(0));
  view.confidence = cv::Mat(size, CV_32F, cv::Scalar(0));
  view.state = cv::Mat(size, CV_8U, cv::Scalar(kEmptyPixel));
  const Eigen::Matrix3f world_from_camera_rotation = world_from_camera.rotation().cast<float>();
  ParallelFor(0, static_cast<std::size_t>(size.height), [&](std::size_t row) {
    const int y = static_cast<int>(row);
    const std::int32_t* surfel = prediction.surfel.ptr<std::int32_t>(y);
    const cv::Vec3f* normal = prediction.levels[0].normal.ptr<cv::Vec3f>(y);
    for (int x = 0; x < size.width; ++x) {
      if (surfel[x] < 0) continue;
      const HdrColour& colour = map.colour[static_cast<std::size_t>(surfel[x])];
      const Eigen::Vector3f n = world_from_camera_rotation * Eigen::Vector3f(normal[x][0], normal[x][1], normal[x][2]);
      view.normal.at<cv::Vec3f>(y, x) = cv::Vec3f(n.x(), n.y(), n.z());
      view.confidence.at<float>(y, x) = static_cast<float>(colour.confidence());
      view.state.at<std::uint8_t>(y, x) = static_cast<std::uint8_t>(
          colour.valid() ? SurfelPlyColourState::kValid
                         : colour.underexposed() ? SurfelPlyColourState::kUnderexposed
                                                 : SurfelPlyColourState::kOverexposed);
    }
  }, options.num_threads);
  return view;
}

bool OrbitOptions::Check() const {
  HDRSLAM_CHECK_OPTION_IN(OrbitOptions, views, 1, 100000);
  HDRSLAM_CHECK_OPTION_IN_OPEN(OrbitOptions, elevation_deg, -90, 90);
  HDRSLAM_CHECK_OPTION_FINITE_GT(OrbitOptions, distance_factor, 0);
  HDRSLAM_CHECK(up.allFinite() && up.norm() > 1e-9, "OrbitOptions.up must be a non-zero vector");
  return true;
}

std::vector<Eigen::Isometry3d> OrbitPoses(const SurfelMap& map, const Intrinsics& intrinsics,
                                          const OrbitOptions& options) {
  options.Check();
  HDRSLAM_CHECK(!map.empty(), "OrbitPoses: the model has no surfels (after filtering)");
  Eigen::Vector3d lo, hi;
  for (int axis = 0; axis < 3; ++axis) {
    const std::vector<float>& coordinate = axis == 0 ? map.x : axis == 1 ? map.y : map.z;
    std::vector<double> values(coordinate.begin(), coordinate.end());
    lo[axis] = Percentile(values, 1.0);
    hi[axis] = Percentile(values, 99.0);
  }
  const Eigen::Vector3d centre = 0.5 * (lo + hi);
  const double radius = std::max(0.5 * (hi - lo).norm(), 0.05);
  const double half_fov = std::min(std::atan2(0.5 * intrinsics.width, intrinsics.fx),
                                   std::atan2(0.5 * intrinsics.height, intrinsics.fy));
  const double distance = options.distance_factor * radius / std::sin(half_fov);
  const Eigen::Vector3d up = options.up.normalized();
  Eigen::Vector3d e1 = Eigen::Vector3d::UnitX() - up.x() * up;
  if (e1.norm() < 1e-6) e1 = Eigen::Vector3d::UnitY() - up.y() * up;
  e1.normalize();
  const Eigen::Vector3d e2 = up.cross(e1);
  const double elevation = options.elevation_deg * kPi / 180.0;
  std::vector<Eigen::Isometry3d> poses;
  for (int k = 0; k < options.views; ++k) {
    const double azimuth = 2.0 * kPi * k / options.views;
    const Eigen::Vector3d horizontal = -std::cos(azimuth) * e2 + std::sin(azimuth) * e1;
    const Eigen::Vector3d position =
        centre + distance * (std::cos(elevation) * horizontal + std::sin(elevation) * up);
    poses.push_back(LookAt(position, centre, up));
  }
  return poses;
}

std::vector<std::string> ModelViewExrChannels() {
  return {"R", "G", "B", "Z", "normal.X", "normal.Y", "normal.Z", "confidence", "saturation"};
}

void WriteModelViewExr(const std::filesystem::path& path, const ModelView& view, const Intrinsics& intrinsics,
                       ExrPixelType type) {
  HDRSLAM_CHECK(!view.depth.empty(), "{}: refusing to write an empty render", path.string());
  const bool half = type == ExrPixelType::kHalf;
  std::vector<cv::Mat> radiance, normal;
  cv::split(view.radiance, radiance);
  cv::split(view.normal, normal);
  const std::vector<std::string> names = ModelViewExrChannels();
  const std::vector<cv::Mat> planes = {radiance[0], radiance[1], radiance[2], view.depth, normal[0],
                                       normal[1],   normal[2],   view.confidence, view.saturation};
  std::vector<ExrChannel> channels;
  // Z and confidence are float either way: half steps 4 mm at 4 m, and confidence passes half's 65504 in an
  // ordinary model (117-195 Inf pixels per 160x120 view of a 21-frame one).
  for (std::size_t c = 0; c < names.size(); ++c)
    channels.push_back({names[c], planes[c], half && names[c] != "Z" && names[c] != "confidence"});
  WriteExrChannels(path, channels,
                   {{"hdrslam:world_from_camera", PoseString(view.world_from_camera)},
                    {"hdrslam:intrinsics", fmt::format("{} {} {:.9g} {:.9g} {:.9g} {:.9g}", intrinsics.width,
                                                       intrinsics.height, intrinsics.fx, intrinsics.fy, intrinsics.cx,
                                                       intrinsics.cy)}});
}

}  // namespace hdrslam
