// Offline loop closure for a tracked sequence (issue 23): keyframes (every keyframe_interval-th fused frame)
// enter a pose graph with odometry edges from tracking and a fern database (place_recognition.h). Each new
// keyframe queries the database for keyframes at least min_frames_apart older; the best candidate is verified
// geometrically (point-to-plane ICP of the keyframe against the candidate's own frame, re-read through the
// loader, with inlier-ratio and RMSE tests), then against the pose graph: optimised with the loop edge (Cauchy
// loss), a loop whose whitened residual stays above max_loop_chi is inconsistent with odometry and the other
// loops, and is rejected. Finish re-checks every accepted loop jointly and gives each fused frame its corrected
// pose: a keyframe its optimised pose, a frame between two keyframes the blend (slerp, lerp by frame index) of
// its pose carried rigidly from either. The caller re-fuses the sequence at those poses (reconstruction.cc).
#pragma once

#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "hdrslam/slam/frame.h"
#include "hdrslam/slam/place_recognition.h"
#include "hdrslam/slam/pose_graph.h"
#include "hdrslam/slam/tracking.h"

namespace hdrslam {

struct LoopClosureOptions {
  bool enabled = true;
  int keyframe_interval = 10;    // fused frames between keyframes
  int min_frames_apart = 150;    // a candidate keyframe is at least this many frames older than the query
  PlaceRecognitionOptions place;
  // Geometric verification: ICP (geometry only) of the query keyframe against the candidate's frame.
  std::array<int, kPyramidLevels> icp_iterations = {6, 8, 10};  // fine to coarse
  double min_inlier_ratio = 0.5;     // ICP inliers over the query's pixels with depth
  double max_icp_rmse_m = 0.01;      // point-to-plane
  double max_correction_m = 0.3;     // ICP may move the query this far from its tracked pose relative to the
  double max_correction_deg = 15.0;  // candidate (the drift a loop can correct)
  // Pose-graph edges: standard deviations per odometry edge (drift between consecutive keyframes) and per loop.
  double odometry_sigma_m = 0.005, odometry_sigma_deg = 0.25;
  double loop_sigma_m = 0.005, loop_sigma_deg = 0.25;
  double max_loop_chi = 5.0;  // whitened loop residual (standard deviations) after optimisation; above: rejected
  // Global relocalisation (Relocalise): after a tracking loss, the keyframes most similar to the lost frame,
  // anywhere in the map, each verified by the same ICP test from the keyframe's pose.
  bool relocalise = true;
  int relocalisation_candidates = 3;
  PoseGraphOptions graph;
  bool Check() const;         // throws hdrslam::Error naming the field
};

// One loop candidate (an entry of report.json's "loops").
struct LoopCandidate {
  int frame = 0;            // the query keyframe's frame index
  int keyframe_frame = 0;   // the candidate keyframe's frame index
  double similarity = 0.0;  // fern similarity
  bool icp_ok = false;
  std::string icp_failure;  // empty when the ICP test passed
  double inlier_ratio = 0.0, icp_rmse_m = 0.0;
  double correction_m = 0.0, correction_deg = 0.0;  // the loop's measurement against the tracked poses
  Eigen::Isometry3d keyframe_from_frame = Eigen::Isometry3d::Identity();  // measured by ICP (when icp_ok)
  double chi = 0.0;         // whitened loop residual after optimisation (standard deviations)
  bool accepted = false;
  std::string verdict;      // "accepted", or why not
};

// A relocalisation attempt (report.json's "relocalisations").
struct Relocalisation {
  int frame = 0;              // the lost frame
  bool ok = false;            // a candidate passed the ICP test: world_from_camera is the frame's pose
  int keyframe_frame = -1;    // the keyframe that placed it (or the best candidate tried)
  int candidates = 0;         // keyframes tried
  double similarity = 0.0, inlier_ratio = 0.0, icp_rmse_m = 0.0;
  double photometric_spread_stops = 0.0;  // CompareRadiance against the keyframe's frame at the ICP pose
  Eigen::Isometry3d world_from_camera = Eigen::Isometry3d::Identity();
  std::string verdict;        // "relocalised", or why not
};

struct LoopClosureResult {
  std::map<int, Eigen::Isometry3d> corrected;  // frame index -> corrected world_from_camera (every added frame)
  int keyframes = 0, loops_accepted = 0;
  PoseGraphResult graph;
};

class LoopCloser {
 public:
  // Gives the preprocessed frame `index` (nullopt if it cannot be read: the candidate is then rejected).
  using FrameLoader = std::function<std::optional<Frame>(int index)>;
  LoopCloser(const LoopClosureOptions& options, const TrackingOptions& tracking, FrameLoader loader);

  // A fused frame at its tracked pose, in frame order.
  void AddFrame(const Frame& frame, const Eigen::Isometry3d& world_from_camera);
  // Joint re-check of the accepted loops, then the corrected poses of every added frame.
  LoopClosureResult Finish();
  const std::vector<LoopCandidate>& candidates() const { return candidates_; }
  // Global relocalisation of a frame tracking could not place: the relocalisation_candidates keyframes the ferns
  // find most similar (any age), each verified as a loop candidate is (ICP against the keyframe's own frame with
  // the inlier, RMSE and correction tests), started from the keyframe's tracked pose. The pose is in the map's
  // frame (the keyframes' tracked poses), where tracking continues. Needs options.relocalise.
  Relocalisation Relocalise(const Frame& frame) const;

  // Benchmarks: a loop edge between the keyframes nearest the two frames, added without verification and never
  // re-checked (a wrong loop left to the robust loss alone).
  void InjectLoop(int keyframe_frame, int frame, const Eigen::Isometry3d& keyframe_from_frame);

 private:
  struct Keyframe {
    int frame = 0;
    int node = 0;
    Eigen::Isometry3d tracked;
  };
  void TryLoop(const Frame& frame, const Keyframe& query, const PlaceCandidate& candidate);
  // ICP of `frame` against keyframe `target`'s own frame, from `guess` (verify_options_); with `offset_stops`
  // (frame minus keyframe log luminance), the photometric term as well.
  TrackingResult Verify(const Frame& frame, const Frame& target, const Keyframe& keyframe,
                        const Eigen::Isometry3d& guess, std::optional<double> offset_stops = std::nullopt) const;
  int AddLoopEdge(const Keyframe& from, const Keyframe& to, const Eigen::Isometry3d& from_to);
  const Keyframe* FindKeyframe(int frame) const;

  LoopClosureOptions options_;
  TrackingOptions verify_options_;
  FrameLoader loader_;
  FernDatabase ferns_;
  PoseGraph graph_;
  std::vector<Keyframe> keyframes_;
  std::vector<std::pair<int, Eigen::Isometry3d>> frames_;  // every added frame: index, tracked pose
  std::vector<LoopCandidate> candidates_;
  std::vector<std::pair<int, int>> loop_edges_;  // (edge index, candidate index or -1 for injected)
  int fused_since_keyframe_ = 0;
};

// How well two frames' log luminance agree where the first lands on the second at `target_from_frame` (pixels
// whose depths agree within max_depth_difference_m, half resolution): the median difference (an exposure ratio,
// in stops: the frames' exposures need not be known) and the median absolute deviation around it. A pose that
// fits the geometry but not the texture (sliding along a wall) has a large spread.
struct PhotometricAgreement {
  int pairs = 0;
  double offset_stops = 0.0, spread_stops = 0.0;
};
PhotometricAgreement CompareRadiance(const Frame& frame, const Frame& target, const Eigen::Isometry3d& target_from_frame,
                                     float max_depth_difference_m);

// A prediction made of one frame's own geometry (vertex, normal and intensity pyramids) at `world_from_camera`:
// the target of frame-to-frame ICP.
void PredictionFromFrame(const Frame& frame, const Eigen::Isometry3d& world_from_camera, ModelPrediction* prediction);

}  // namespace hdrslam
