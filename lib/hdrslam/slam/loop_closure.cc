#include "hdrslam/slam/loop_closure.h"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "hdrslam/util/check_options.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/statistics.h"

namespace hdrslam {
namespace {

double RotationDeg(const Eigen::Isometry3d& pose) {
  return Eigen::AngleAxisd(pose.rotation()).angle() * 180.0 / M_PI;
}

Eigen::Isometry3d Blend(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b, double t) {
  const Eigen::Quaterniond qa(a.rotation()), qb(b.rotation());
  Eigen::Isometry3d out = Eigen::Isometry3d::Identity();
  out.linear() = qa.slerp(t, qb).normalized().toRotationMatrix();
  out.translation() = (1 - t) * a.translation() + t * b.translation();
  return out;
}

}  // namespace

PhotometricAgreement CompareRadiance(const Frame& frame, const Frame& target, const Eigen::Isometry3d& target_from_frame,
                                     float max_depth_difference_m) {
  PhotometricAgreement out;
  const FrameLevel& from = frame.levels[1];  // half resolution: plenty for two scalars
  const FrameLevel& to = target.levels[1];
  const Eigen::Isometry3f pose = target_from_frame.cast<float>();
  std::vector<double> differences;
  for (int y = 0; y < from.vertex.rows; ++y) {
    const cv::Vec3f* vertex = from.vertex.ptr<cv::Vec3f>(y);
    const float* intensity = from.intensity.ptr<float>(y);
    for (int x = 0; x < from.vertex.cols; ++x) {
      if (vertex[x][2] <= 0.0f || !std::isfinite(intensity[x])) continue;
      const Eigen::Vector3f p = pose * Eigen::Vector3f(vertex[x][0], vertex[x][1], vertex[x][2]);
      if (p.z() <= 0.0f) continue;
      const Eigen::Vector2f uv = to.intrinsics.Project(p);
      if (!to.intrinsics.Contains(uv.x(), uv.y())) continue;
      const int u = static_cast<int>(std::lround(uv.x())), v = static_cast<int>(std::lround(uv.y()));
      const float z = to.depth.at<float>(v, u), seen = to.intensity.at<float>(v, u);
      if (z <= 0.0f || std::abs(z - p.z()) > max_depth_difference_m || !std::isfinite(seen)) continue;
      differences.push_back(static_cast<double>(intensity[x]) - seen);
    }
  }
  out.pairs = static_cast<int>(differences.size());
  if (differences.empty()) return out;
  out.offset_stops = Median(differences);
  for (double& d : differences) d = std::abs(d - out.offset_stops);
  out.spread_stops = Median(differences);
  return out;
}

bool LoopClosureOptions::Check() const {
  HDRSLAM_CHECK_OPTION_GT(LoopClosureOptions, keyframe_interval, 0);
  HDRSLAM_CHECK_OPTION_GT(LoopClosureOptions, min_frames_apart, 0);
  place.Check();
  for (const int n : icp_iterations) HDRSLAM_CHECK(n >= 0, "LoopClosureOptions.icp_iterations must be >= 0 ({})", n);
  HDRSLAM_CHECK_OPTION_FINITE_GT(LoopClosureOptions, min_inlier_ratio, 0);
  HDRSLAM_CHECK_OPTION_LE(LoopClosureOptions, min_inlier_ratio, 1);
  HDRSLAM_CHECK_OPTION_FINITE_GT(LoopClosureOptions, max_icp_rmse_m, 0);
  HDRSLAM_CHECK_OPTION_FINITE_GT(LoopClosureOptions, max_correction_m, 0);
  HDRSLAM_CHECK_OPTION_FINITE_GT(LoopClosureOptions, max_correction_deg, 0);
  HDRSLAM_CHECK_OPTION_FINITE_GT(LoopClosureOptions, odometry_sigma_m, 0);
  HDRSLAM_CHECK_OPTION_FINITE_GT(LoopClosureOptions, odometry_sigma_deg, 0);
  HDRSLAM_CHECK_OPTION_FINITE_GT(LoopClosureOptions, loop_sigma_m, 0);
  HDRSLAM_CHECK_OPTION_FINITE_GT(LoopClosureOptions, loop_sigma_deg, 0);
  HDRSLAM_CHECK_OPTION_FINITE_GT(LoopClosureOptions, max_loop_chi, 0);
  HDRSLAM_CHECK_OPTION_GT(LoopClosureOptions, relocalisation_candidates, 0);
  graph.Check();
  return true;
}

void PredictionFromFrame(const Frame& frame, const Eigen::Isometry3d& world_from_camera, ModelPrediction* prediction) {
  prediction->world_from_camera = world_from_camera;
  for (int level = 0; level < kPyramidLevels; ++level) {
    const FrameLevel& in = frame.levels[level];
    PredictedLevel& out = prediction->levels[level];
    out.intrinsics = in.intrinsics;
    out.vertex = in.vertex;
    out.normal = in.normal;
    out.intensity = in.intensity;
  }
  prediction->depth = frame.levels[0].depth;
  prediction->radiance = frame.radiance;
}

LoopCloser::LoopCloser(const LoopClosureOptions& options, const TrackingOptions& tracking, FrameLoader loader)
    : options_(options), verify_options_(tracking), loader_(std::move(loader)), ferns_(options.place) {
  options_.Check();
  verify_options_.use_photometric = false;  // a re-read keyframe has no exposure estimate: geometry only
  verify_options_.iterations = options_.icp_iterations;
  verify_options_.min_inlier_ratio = options_.min_inlier_ratio;
  verify_options_.max_icp_rmse_m = options_.max_icp_rmse_m;
  verify_options_.max_translation_m = options_.max_correction_m;
  verify_options_.max_rotation_deg = options_.max_correction_deg;
  verify_options_.Check();
}

const LoopCloser::Keyframe* LoopCloser::FindKeyframe(int frame) const {
  const auto it = std::lower_bound(keyframes_.begin(), keyframes_.end(), frame,
                                   [](const Keyframe& k, int f) { return k.frame < f; });
  return it != keyframes_.end() && it->frame == frame ? &*it : nullptr;
}

void LoopCloser::AddFrame(const Frame& frame, const Eigen::Isometry3d& world_from_camera) {
  HDRSLAM_CHECK(frames_.empty() || frame.index > frames_.back().first, "loop closure: frame {} after frame {}",
                frame.index, frames_.empty() ? -1 : frames_.back().first);
  frames_.push_back({frame.index, world_from_camera});
  if (!keyframes_.empty() && ++fused_since_keyframe_ < options_.keyframe_interval) return;
  fused_since_keyframe_ = 0;
  Keyframe keyframe{frame.index, 0, world_from_camera};
  if (keyframes_.empty()) {
    keyframe.node = graph_.AddNode(world_from_camera);
  } else {
    const Keyframe& previous = keyframes_.back();
    const Eigen::Isometry3d odometry = previous.tracked.inverse() * world_from_camera;
    keyframe.node = graph_.AddNode(graph_.pose(previous.node) * odometry);
    graph_.AddEdge({previous.node, keyframe.node, odometry,
                    IsotropicInformation(options_.odometry_sigma_m, options_.odometry_sigma_deg), EdgeKind::kOdometry});
  }
  keyframes_.push_back(keyframe);
  const std::vector<std::uint8_t> code = ferns_.Encode(frame);
  const int newest_allowed = frame.index - options_.min_frames_apart;
  for (const PlaceCandidate& candidate : ferns_.Query(code, [&](int id) { return id <= newest_allowed; }))
    TryLoop(frame, keyframes_.back(), candidate);
  ferns_.Add(code, frame.index);
}

int LoopCloser::AddLoopEdge(const Keyframe& from, const Keyframe& to, const Eigen::Isometry3d& from_to) {
  return graph_.AddEdge(
      {from.node, to.node, from_to, IsotropicInformation(options_.loop_sigma_m, options_.loop_sigma_deg), EdgeKind::kLoop});
}

void LoopCloser::TryLoop(const Frame& frame, const Keyframe& query, const PlaceCandidate& place) {
  const Keyframe* candidate = FindKeyframe(place.id);
  HDRSLAM_CHECK(candidate != nullptr, "loop closure: no keyframe at frame {}", place.id);
  LoopCandidate loop;
  loop.frame = query.frame;
  loop.keyframe_frame = candidate->frame;
  loop.similarity = place.similarity;
  const std::optional<Frame> target = loader_(candidate->frame);
  if (!target) {
    loop.verdict = "the candidate's frame could not be read again";
    candidates_.push_back(loop);
    return;
  }
  // ICP from the tracked poses: what tracking believes of the two frames' relative pose is the initial guess.
  const TrackingResult icp = Verify(frame, *target, *candidate, query.tracked);
  loop.icp_ok = icp.ok;
  loop.icp_failure = icp.failure;
  loop.inlier_ratio = icp.inlier_ratio;
  loop.icp_rmse_m = icp.icp_rmse_m;
  const Eigen::Isometry3d correction = query.tracked.inverse() * icp.world_from_camera;
  loop.correction_m = correction.translation().norm();
  loop.correction_deg = RotationDeg(correction);
  if (!icp.ok) {
    loop.verdict = "ICP: " + icp.failure;
    candidates_.push_back(loop);
    return;
  }
  // Against the pose graph: optimised with the loop, its residual must come down to its noise.
  const std::vector<Eigen::Isometry3d> before = graph_.poses();
  loop.keyframe_from_frame = candidate->tracked.inverse() * icp.world_from_camera;
  const int edge = AddLoopEdge(*candidate, query, loop.keyframe_from_frame);
  graph_.Optimize(options_.graph);
  loop.chi = graph_.EdgeChi(edge);
  if (loop.chi > options_.max_loop_chi) {
    graph_.SetEdgeActive(edge, false);
    for (int n = 0; n < graph_.num_nodes(); ++n) graph_.set_pose(n, before[n]);
    loop.verdict = fmt::format("inconsistent with the pose graph (residual {:.1f} > {:.1f} sigma)", loop.chi,
                               options_.max_loop_chi);
  } else {
    loop.accepted = true;
    loop.verdict = "accepted";
  }
  spdlog::debug("loop {} -> {}: similarity {:.2f}, ICP inliers {:.2f}, rmse {:.4f} m, correction {:.3f} m {:.2f} deg, "
                "residual {:.2f}: {}",
                loop.frame, loop.keyframe_frame, loop.similarity, loop.inlier_ratio, loop.icp_rmse_m,
                loop.correction_m, loop.correction_deg, loop.chi, loop.verdict);
  loop_edges_.push_back({edge, static_cast<int>(candidates_.size())});
  candidates_.push_back(loop);
}

TrackingResult LoopCloser::Verify(const Frame& frame, const Frame& target, const Keyframe& keyframe,
                                  const Eigen::Isometry3d& guess, std::optional<double> offset_stops) const {
  ModelPrediction prediction;
  PredictionFromFrame(target, keyframe.tracked, &prediction);
  if (!offset_stops) return TrackFrame(frame, prediction, guess, verify_options_);
  // The photometric term too, with the keyframe's log luminance shifted by the two frames' exposure ratio.
  for (PredictedLevel& level : prediction.levels) level.intensity = level.intensity + *offset_stops;
  TrackingOptions options = verify_options_;
  options.use_photometric = true;
  return TrackFrame(frame, prediction, guess, options);
}

Relocalisation LoopCloser::Relocalise(const Frame& frame) const {
  HDRSLAM_CHECK(options_.relocalise, "loop closure: relocalisation is off (LoopClosureOptions.relocalise)");
  Relocalisation result;
  result.frame = frame.index;
  result.verdict = "no keyframe is similar enough";
  for (const PlaceCandidate& place :
       ferns_.Query(ferns_.Encode(frame), {}, options_.relocalisation_candidates)) {
    const Keyframe* keyframe = FindKeyframe(place.id);
    HDRSLAM_CHECK(keyframe != nullptr, "loop closure: no keyframe at frame {}", place.id);
    const std::optional<Frame> target = loader_(keyframe->frame);
    ++result.candidates;
    if (!target) continue;
    // Where the lost frame is, nothing but the keyframe says: its pose is the initial guess.
    TrackingResult icp = Verify(frame, *target, *keyframe, keyframe->tracked);
    PhotometricAgreement agreement;
    if (icp.ok) {
      // Geometry alone can trade a turn for a slide (a view that is mostly one far plane); the texture cannot.
      agreement = CompareRadiance(frame, *target, keyframe->tracked.inverse() * icp.world_from_camera,
                                  static_cast<float>(2 * options_.max_icp_rmse_m));
      icp = Verify(frame, *target, *keyframe, icp.world_from_camera, agreement.offset_stops);
      agreement = CompareRadiance(frame, *target, keyframe->tracked.inverse() * icp.world_from_camera,
                                  static_cast<float>(2 * options_.max_icp_rmse_m));
    }
    spdlog::debug("relocalisation {} at {}: icp {} inliers {:.2f} rmse {:.4f}, photometric {} pairs, spread {:.3f}",
                  frame.index, keyframe->frame, icp.ok, icp.inlier_ratio, icp.icp_rmse_m, agreement.pairs,
                  agreement.spread_stops);
    if (result.candidates == 1 || icp.ok) {
      result.keyframe_frame = keyframe->frame;
      result.similarity = place.similarity;
      result.inlier_ratio = icp.inlier_ratio;
      result.icp_rmse_m = icp.icp_rmse_m;
      result.photometric_spread_stops = agreement.spread_stops;
      result.verdict = icp.ok ? "relocalised" : "ICP: " + icp.failure;
    }
    if (icp.ok) {
      result.ok = true;
      result.world_from_camera = icp.world_from_camera;
      break;
    }
  }
  spdlog::debug("relocalisation of frame {}: {} (keyframe {}, {} candidates)", frame.index, result.verdict,
                result.keyframe_frame, result.candidates);
  return result;
}

void LoopCloser::InjectLoop(int keyframe_frame, int frame, const Eigen::Isometry3d& keyframe_from_frame) {
  HDRSLAM_CHECK(!keyframes_.empty(), "loop closure: no keyframe to inject a loop at");
  const auto nearest = [&](int f) {
    return &*std::min_element(keyframes_.begin(), keyframes_.end(), [&](const Keyframe& a, const Keyframe& b) {
      return std::abs(a.frame - f) < std::abs(b.frame - f);
    });
  };
  const Keyframe* from = nearest(keyframe_frame);
  const Keyframe* to = nearest(frame);
  HDRSLAM_CHECK(from != to, "loop closure: frames {} and {} have the same nearest keyframe", keyframe_frame, frame);
  const int edge = AddLoopEdge(*from, *to, keyframe_from_frame);
  LoopCandidate loop;
  loop.frame = to->frame;
  loop.keyframe_frame = from->frame;
  loop.keyframe_from_frame = keyframe_from_frame;
  loop.accepted = true;
  loop.verdict = "injected (not verified; left to the robust loss)";
  loop_edges_.push_back({edge, -1 - static_cast<int>(candidates_.size())});
  candidates_.push_back(loop);
}

LoopClosureResult LoopCloser::Finish() {
  LoopClosureResult result;
  result.keyframes = static_cast<int>(keyframes_.size());
  // Joint re-check: the worst accepted, verified loop above max_loop_chi is dropped, until none is.
  for (;;) {
    result.graph = graph_.Optimize(options_.graph);
    int worst = -1;
    double worst_chi = options_.max_loop_chi;
    for (const auto& [edge, index] : loop_edges_) {
      if (index < 0 || !graph_.edge(edge).active) continue;
      const double chi = graph_.EdgeChi(edge);
      candidates_[index].chi = chi;
      if (chi > worst_chi) worst = edge, worst_chi = chi;
    }
    if (worst < 0) break;
    graph_.SetEdgeActive(worst, false);
    for (const auto& [edge, index] : loop_edges_)
      if (edge == worst) {
        candidates_[index].accepted = false;
        candidates_[index].verdict =
            fmt::format("inconsistent with the other loops (residual {:.1f} > {:.1f} sigma)", worst_chi,
                        options_.max_loop_chi);
      }
  }
  for (const LoopCandidate& loop : candidates_) result.loops_accepted += loop.accepted;
  // Corrected poses: carried rigidly from the keyframes on either side, blended by frame index.
  std::size_t next = 0;  // the first keyframe after the frame
  for (const auto& [index, tracked] : frames_) {
    while (next < keyframes_.size() && keyframes_[next].frame <= index) ++next;
    const auto carried = [&](const Keyframe& k) { return graph_.pose(k.node) * (k.tracked.inverse() * tracked); };
    if (next == 0) {
      result.corrected[index] = tracked;  // before the first keyframe (cannot happen: the first frame is one)
    } else if (next == keyframes_.size()) {
      result.corrected[index] = carried(keyframes_[next - 1]);
    } else {
      const Keyframe& a = keyframes_[next - 1];
      const Keyframe& b = keyframes_[next];
      const double t = static_cast<double>(index - a.frame) / (b.frame - a.frame);
      result.corrected[index] = Blend(carried(a), carried(b), t);
    }
  }
  return result;
}

}  // namespace hdrslam
