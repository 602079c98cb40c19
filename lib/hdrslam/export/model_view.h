// Renders of a surfel model for export: the view prediction of section 4.5 (PredictView's splatting, the same
// discs the SLAM loop predicts) with every surfel drawn, plus the per-pixel colour confidence and state of the
// surfel that won the pixel; camera poses from a file or an automatic orbit; and the multi-channel EXR.
#pragma once

#include <filesystem>
#include <vector>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "hdrslam/geometry/intrinsics.h"
#include "hdrslam/slam/prediction.h"
#include "hdrslam/slam/surfel_map.h"

namespace hdrslam {

// Pixel states of a rendered view: the SurfelPlyColourState values, and kEmptyPixel where no surfel is seen.
inline constexpr std::uint8_t kEmptyPixel = 255;

struct ModelView {
  Eigen::Isometry3d world_from_camera = Eigen::Isometry3d::Identity();
  cv::Mat radiance;    // CV_32FC3 linear RGB, map scale; 0 where the colour is not valid or nothing is seen
  cv::Mat depth;       // CV_32F metres along the optical axis (EXR Z); 0 where empty
  cv::Mat normal;      // CV_32FC3 world-frame unit normal; 0 where empty
  cv::Mat confidence;  // CV_32F colour confidence c1; 0 where invalid or empty
  cv::Mat saturation;  // CV_32F eq. (5): +shortest exposure ms (over), -longest (under), 0 valid or empty
  cv::Mat state;       // CV_8U SurfelPlyColourState, kEmptyPixel where empty
};

struct ModelRenderOptions {
  float max_depth_m = 1000.0f;               // surfels farther along the optical axis are not drawn
  float same_surface_depth_fraction = 0.01f; // PredictionOptions::same_surface_depth_fraction
  int num_threads = 0;                       // 0 = all cores
  bool Check() const;
};

// Renders every surfel of `map` (no stability rule: the model is already filtered) into `intrinsics` at
// `world_from_camera`. `scratch` keeps PredictView's buffers between calls (may be null).
ModelView RenderModelView(const SurfelMap& map, const Eigen::Isometry3d& world_from_camera,
                          const Intrinsics& intrinsics, const ModelRenderOptions& options,
                          ModelPrediction* scratch = nullptr);

struct OrbitOptions {
  int views = 8;                       // poses on the circle, >= 1
  double elevation_deg = 30.0;         // above the horizontal plane through the centre, (-90, 90)
  double distance_factor = 1.0;        // x the distance at which the model's bounding sphere fills the view
  Eigen::Vector3d up{0.0, 0.0, 1.0};   // world up (the simulator's and a --world groundtruth model's: +z)
  bool Check() const;
};

// Cameras on a circle around the model's centre (the middle of its 1st-99th percentile box per axis), all
// looking at it, the first on the -y side of it (for up = +z; in general the side of -(up x x)).
std::vector<Eigen::Isometry3d> OrbitPoses(const SurfelMap& map, const Intrinsics& intrinsics,
                                          const OrbitOptions& options);

enum class ExrPixelType { kHalf, kFloat };

// One OpenEXR with channels R, G, B, Z, normal.X, normal.Y, normal.Z, confidence, saturation (docs/formats.md
// "Export renders"); with kHalf every channel but Z and confidence is half (Z stays float: half's 11-bit
// mantissa would step 4 mm at 4 m; confidence often exceeds half's largest value, 65504). A half channel with
// a value beyond 65504 is stored as float (WriteExrChannels), so no channel holds Inf. The camera pose and
// intrinsics are written as header attributes. Atomic.
void WriteModelViewExr(const std::filesystem::path& path, const ModelView& view, const Intrinsics& intrinsics,
                       ExrPixelType type);

// The channel names in file order.
std::vector<std::string> ModelViewExrChannels();

}  // namespace hdrslam
