// View prediction (section 4.5): the surfel map splatted into a camera as discs at their radii, giving the
// depth, vertex, normal, radiance and saturation (eq. 5) maps that tracking aligns the next frame to and the
// exposure controller (eq. 6) reads; and the super-sampled index map fusion associates pixels with surfels by.
#pragma once

#include <array>
#include <cstdint>
#include <memory>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "hdrslam/geometry/intrinsics.h"
#include "hdrslam/slam/frame.h"
#include "hdrslam/slam/surfel_map.h"

namespace hdrslam {

struct PredictedLevel {
  Intrinsics intrinsics;
  cv::Mat vertex;     // CV_32FC3 camera-frame points of the prediction; z = 0 where empty
  cv::Mat normal;     // CV_32FC3 camera-frame unit normals; 0 where empty
  cv::Mat intensity;  // CV_32F log2 luminance of valid radiance; NaN where empty or not valid (as FrameLevel)
};

struct ModelPrediction {
  Eigen::Isometry3d world_from_camera = Eigen::Isometry3d::Identity();  // the pose it was predicted at
  std::array<PredictedLevel, kPyramidLevels> levels;  // level 0 full resolution, then halved
  cv::Mat depth;       // CV_32F metres; 0 where empty
  cv::Mat radiance;    // CV_32FC3 linear map scale (c2..c4 of valid surfels); 0 elsewhere
  cv::Mat saturation;  // CV_32F eq. (5): 0 valid/empty, +shortest exposure ms (over), -longest (under)
  cv::Mat surfel;      // CV_32S index of the surfel that won the pixel; -1 where empty
  int surfels_in_view = 0;
};

struct PredictionOptions {
  // Surfels take part in the prediction once stable (weight >= stable_weight) or recently updated (Keller's and
  // ElasticFusion's rule, so tracking works from the first frames).
  float stable_weight = 2.0f;  // FusionOptions::stable_weight
  int recent_frames = 5;
  float max_depth_m = 10.0f;
  // Discs whose depths at a pixel differ by at most this fraction of the depth are taken as the same surface:
  // of those, the disc whose projected centre is nearest to the pixel wins, so overlapping discs of one surface
  // tile it like a Voronoi diagram of the surfels and every pixel shows the colour of the surfel it sees, not of
  // whichever neighbour happens to lie a hair in front. 0: the nearest disc always wins.
  float same_surface_depth_fraction = 0.01f;
  int num_threads = 0;  // 0 = all cores
  bool Check() const;
};

namespace internal {
struct IndexCandidates;  // surfel_projection.h
}  // namespace internal

// The view prediction stage of Fig. 3 (section 4.5, eq. 5): holds its checked options and the buffers of its
// steps (cull, splat, fill, saturation), so a frame allocates nothing once warm. Predict gives PredictView's
// result. With keep_index_candidates, each Predict also notes the surfels near the view for the next frame's
// fusion index map (IndexCandidates, surfel_projection.h), in the same pass over the map.
class ViewPredictor {
 public:
  explicit ViewPredictor(const PredictionOptions& options, bool keep_index_candidates = false);  // throws
  ~ViewPredictor();
  ViewPredictor(ViewPredictor&&) noexcept;
  ViewPredictor& operator=(ViewPredictor&&) noexcept;

  // As PredictView.
  void Predict(const SurfelMap& map, const Eigen::Isometry3d& world_from_camera, const Intrinsics& intrinsics,
               int current_frame, ModelPrediction* prediction);
  // The candidates of the latest Predict (nullptr without keep_index_candidates, before the first Predict, or
  // when that map was chunked: SurfelMap::chunked); they describe the map as it was then.
  const internal::IndexCandidates* index_candidates() const;
  const PredictionOptions& options() const { return options_; }

  struct Workspace;  // the steps' buffers (prediction.cc)

 private:
  PredictionOptions options_;
  bool keep_index_candidates_ = false;
  std::unique_ptr<Workspace> workspace_;
};

// Splats the map at `world_from_camera` (z-buffered discs; the nearest disc wins a pixel) and fills `prediction`,
// reusing its buffers (a ViewPredictor made for the call: checks the options, allocates its buffers).
// `current_frame` is the index of the frame being processed (for the recency rule).
// Each surfel is a disc of its radius in its plane: a pixel takes the depth where its ray meets that plane, so a
// fused plane is predicted as a plane, not as steps. Surfels whose normal faces away from the camera are not
// drawn (the back of a surface seen from behind). surfels_in_view counts the drawn surfels: passing the
// stable/recent rule, in front of the camera within max_depth_m, facing it, and with a disc that overlaps the
// image.
void PredictView(const SurfelMap& map, const Eigen::Isometry3d& world_from_camera, const Intrinsics& intrinsics,
                 int current_frame, const PredictionOptions& options, ModelPrediction* prediction);

// Fills levels 1.. of `prediction` from level 0 (vertex, normal, intensity): 2x2 blocks, averaging the valid
// pixels of a block whose depths agree with its first valid pixel (within 5%), else taking that pixel alone.
// PredictView calls it; tests that build a prediction by hand (e.g. from a rendered view) call it too.
void BuildPredictionPyramid(ModelPrediction* prediction);

// The index map of fusion (Keller et al. 2013, section 4.1): every surfel projected as a single point into a
// `supersample` x finer image, the nearest surfel per cell. CV_32S, -1 = empty. All surfels take part.
void RenderIndexMap(const SurfelMap& map, const Eigen::Isometry3d& world_from_camera, const Intrinsics& intrinsics,
                    int supersample, float max_depth_m, cv::Mat* index_map);

}  // namespace hdrslam
