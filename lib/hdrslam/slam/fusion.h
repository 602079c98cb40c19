// Fusion of a tracked frame into the surfel map (section 4.4, after Keller et al. 2013): projective association
// through the super-sampled index map, Keller's update of position, normal, radius, confidence and timestamps,
// new surfels for unexplained pixels, removal of unstable and free-space-violating surfels, and the paper's
// four-case colour rule (hdr_colour.h) weighted by radiometric confidence x geometric weight.
#pragma once

#include <memory>
#include <string>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "hdrslam/slam/frame.h"
#include "hdrslam/slam/surfel_map.h"

namespace hdrslam {

// hdr: the paper (rectified radiance, colour state, four-case rule). ldr: ElasticFusion's colour, the paper's
// baseline: raw 8-bit RGB averaged into c2..c4 of every surfel as if it were radiance, never saturated.
enum class ColourMode { kHdr, kLdr };
const char* ToString(ColourMode mode);
ColourMode ColourModeFromString(const std::string& name);  // throws hdrslam::Error

struct FusionOptions {
  ColourMode colour = ColourMode::kHdr;
  int index_supersample = 4;           // Keller's 4x4 index map
  float max_depth_difference_m = 0.03f;  // association gate along the ray, at 1 m (scales with depth^2)
  // Association gate on the angle between the measured and the surfel's normal: Keller's 20 degrees up to
  // normal_gate_depth_m, then growing in proportion to depth, up to max_normal_angle_cap_deg. A measured normal's
  // noise grows about linearly with depth (axial depth noise ~ z^2 over a baseline ~ z): at 3 m, pairs of surfels
  // that one pixel saw on the same surface differed by a median 28 degrees, so a fixed 20-degree gate made a new
  // surfel for most measurements there, two to three layers per pixel (docs/reconstruct.md, "Normal gate").
  // normal_gate_depth_m = 0 keeps the gate fixed at max_normal_angle_deg.
  float max_normal_angle_deg = 20.0f;
  float normal_gate_depth_m = 1.5f;
  float max_normal_angle_cap_deg = 60.0f;
  float confidence_sigma = 0.6f;       // Keller's radial weight exp(-gamma^2 / 2 sigma^2)
  // c_stable: Keller's 10 (17 observations at the image centre, 40 at its corners) lets the unstable-surfel removal
  // delete surfaces a hand-held camera sees near the image border for under a second. A lower threshold keeps
  // them; with the depth-scaled normal gate each surfel gets enough observations for its colour to stay clean at
  // 2 (docs/reconstruct.md, "Normal gate" and "Status").
  float stable_weight = 2.0f;
  int unstable_max_age_frames = 30;    // unstable surfels older than this (since last update) are removed
  float max_radius_m = 0.05f;          // new surfels' radius cap (grazing views)
  int num_threads = 0;
  bool Check() const;
  // Raises max_normal_angle_cap_deg to max_normal_angle_deg where it is below it: a gate widened past the
  // default cap means that gate (the tools and the benchmark call it after setting the gate).
  void RaiseNormalGateCapToGate() {
    if (max_normal_angle_cap_deg < max_normal_angle_deg) max_normal_angle_cap_deg = max_normal_angle_deg;
  }
};

// The normal gate at `depth_m` metres, degrees (FusionOptions::max_normal_angle_deg and what follows it).
float NormalGateDeg(const FusionOptions& options, float depth_m);

struct FusionStats {
  int merged = 0;   // pixels fused into an existing surfel
  int added = 0;    // new surfels
  int removed = 0;  // unstable or free-space violations
  std::string BriefReport() const;
};

namespace internal {
struct IndexCandidates;  // surfel_projection.h
}  // namespace internal

// The fusion stage of Fig. 3 (section 4.4, eq. 4): holds its checked options and the buffers of its steps
// (index map, associate, free-space violations, merge, add, remove), so a frame allocates nothing once warm.
class Fuser {
 public:
  explicit Fuser(const FusionOptions& options);  // throws hdrslam::Error naming a bad field
  ~Fuser();
  Fuser(Fuser&&) noexcept;
  Fuser& operator=(Fuser&&) noexcept;

  // Fuses `frame` seen from `world_from_camera` as frame number `frame_index` (as FuseFrame). `candidates`, where
  // given, are a ViewPredictor's of this same map, unchanged since: the index map then projects only them when
  // they cover this view (IndexCandidates, surfel_projection.h), with the same result.
  FusionStats Fuse(const Frame& frame, const Eigen::Isometry3d& world_from_camera, int frame_index, SurfelMap* map,
                   const internal::IndexCandidates* candidates = nullptr);
  const FusionOptions& options() const { return options_; }

  struct Workspace;  // the steps' buffers (fusion.cc)

 private:
  FusionOptions options_;
  std::unique_ptr<Workspace> workspace_;
};

// Fuses `frame` seen from `world_from_camera` as frame number `frame_index` (a Fuser made for the call: checks
// the options, allocates its buffers).
FusionStats FuseFrame(const Frame& frame, const Eigen::Isometry3d& world_from_camera, int frame_index,
                      const FusionOptions& options, SurfelMap* map);

}  // namespace hdrslam
