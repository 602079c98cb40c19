// Fusion on simulator frames fused at their true poses: surfels converge onto the true surface as the injected
// noise averages out, association keeps the map from growing on repeated views, the paper's four colour cases,
// the LDR baseline, unstable and free-space removal, and determinism whatever the thread count.
#include "hdrslam/slam/fusion.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <random>

#include "hdrslam/geometry/rigid.h"
#include "hdrslam/sim/camera_path.h"
#include "hdrslam/sim/render.h"
#include "hdrslam/sim/scene.h"
#include "hdrslam/slam/prediction.h"
#include "hdrslam/slam/surfel_projection.h"
#include "slam/surfel_test_frames.h"
#include "support/test_support.h"

namespace hdrslam {
namespace {

using testing::FrameFromView;
using testing::FrameNoise;
using testing::SmallCamera;

constexpr double kPi = 3.14159265358979;
const double kQuant = LogCode16::MaxRelativeError();

double AngleDeg(const Eigen::Vector3f& a, const Eigen::Vector3f& b) {
  return std::acos(std::clamp(static_cast<double>(a.normalized().dot(b.normalized())), -1.0, 1.0)) * 180.0 / kPi;
}

// Pixels of a frame that fusion can use (a vertex and a normal).
int UsablePixels(const Frame& frame) {
  int n = 0;
  for (int v = 0; v < frame.levels[0].normal.rows; ++v)
    for (int u = 0; u < frame.levels[0].normal.cols; ++u) n += frame.levels[0].normal.at<cv::Vec3f>(v, u)[2] != 0;
  return n;
}

// The pixel a camera-frame point projects to.
cv::Point PixelOf(const Eigen::Vector3f& p, const CameraInfo& camera) {
  return {static_cast<int>(std::lround(camera.fx * p.x() / p.z() + camera.cx)),
          static_cast<int>(std::lround(camera.fy * p.y() / p.z() + camera.cy))};
}

TEST(FuseFrame, RepeatedViewsOfAPlaneConvergeOntoItAndDoNotGrowTheMap) {
  const double distance = 1.0, tilt_deg = 30.0;
  const Scene scene(testing::PlaneScene(distance, tilt_deg), testing::CoarseSceneOptions());
  const CameraInfo camera = SmallCamera(160, 120);
  const RenderedView view = ViewRenderer(camera).Render(scene, Eigen::Isometry3d::Identity());
  const double sigma_depth = 0.001, sigma_radiance = 0.02;
  const int frames = 8;
  FusionOptions options;
  SurfelMap map;
  double frame_normal_error = 0.0;
  int usable = 0;
  for (int f = 0; f < frames; ++f) {
    const Frame frame = FrameFromView(view, camera, {sigma_depth, sigma_radiance, 100u + f}, 10.0, f);
    if (f == 0) usable = UsablePixels(frame);
    const Eigen::Vector3f truth_normal(static_cast<float>(-std::sin(tilt_deg * kPi / 180)), 0.0f,
                                       static_cast<float>(-std::cos(tilt_deg * kPi / 180)));
    for (int v = 0; v < camera.height; ++v)
      for (int u = 0; u < camera.width; ++u) {
        const cv::Vec3f n = frame.levels[0].normal.at<cv::Vec3f>(v, u);
        if (n[2] != 0) frame_normal_error += AngleDeg({n[0], n[1], n[2]}, truth_normal) / (usable * frames);
      }
    const FusionStats stats = FuseFrame(frame, Eigen::Isometry3d::Identity(), f, options, &map);
    SCOPED_TRACE(stats.BriefReport());
    if (f == 0) {
      EXPECT_EQ(stats.added, usable);
      EXPECT_EQ(stats.merged, 0);
    } else {  // every pixel finds the surfel it made on its own ray (but for the odd noisy normal beyond the gate)
      EXPECT_EQ(stats.added, 0);
      EXPECT_GE(stats.merged, 0.998 * usable);
    }
    EXPECT_EQ(stats.removed, 0);
  }
  ASSERT_EQ(static_cast<int>(map.size()), usable);

  // Each surfel averages `frames` measurements along its pixel's ray: the error shrinks by sqrt(frames).
  const Eigen::Vector3f plane_normal(static_cast<float>(std::sin(tilt_deg * kPi / 180)), 0.0f,
                                     static_cast<float>(std::cos(tilt_deg * kPi / 180)));
  const double position_sigma = sigma_depth / std::sqrt(frames);
  const double radiance_sigma = sigma_radiance / std::sqrt(frames);
  double sum2 = 0.0, worst = 0.0, normal_error = 0.0, radiance_sum2 = 0.0, radiance_worst = 0.0;
  for (std::size_t i = 0; i < map.size(); ++i) {
    const Surfel s = map.Get(i);
    const double distance_to_plane = plane_normal.dot(s.position - Eigen::Vector3f(0, 0, distance));
    sum2 += distance_to_plane * distance_to_plane;
    worst = std::max(worst, std::abs(distance_to_plane));
    normal_error += AngleDeg(s.normal, -plane_normal) / map.size();
    EXPECT_EQ(s.created, 0u);
    EXPECT_EQ(s.last_seen, static_cast<std::uint32_t>(frames - 1));
    EXPECT_GT(s.weight, 0.2f * frames);  // alpha >= exp(-1 / (2 0.6^2)) = 0.25 inside the image
    EXPECT_LE(s.weight, frames * 1.0001f);
    // Keller's radius sqrt(2) z / (f n_z), n_z the slant towards the pixel's ray, the minimum over the
    // measurements: at least the fronto-parallel one, and at most the true slant's but for the noise of the
    // measured normals (cos 33 / cos 30 = 0.968).
    const double fronto_radius = std::sqrt(2.0) * s.position.z() / camera.fx;
    const double slant = std::abs(plane_normal.dot(s.position.normalized()));
    EXPECT_LE(s.radius, 1.04 * fronto_radius / slant);
    EXPECT_GE(s.radius, 0.99 * fronto_radius);
    ASSERT_TRUE(s.colour.valid());
    const cv::Point px = PixelOf(s.position, camera);
    const cv::Vec3f truth = view.radiance.at<cv::Vec3f>(px);
    for (int c = 0; c < 3; ++c) {
      const double relative = s.colour.radiance()[c] / truth[c] - 1.0;
      radiance_sum2 += relative * relative / (3.0 * map.size());
      radiance_worst = std::max(radiance_worst, std::abs(relative));
    }
  }
  const double rms = std::sqrt(sum2 / map.size());
  EXPECT_LT(rms, 1.2 * position_sigma);
  EXPECT_GT(rms, 0.5 * position_sigma);  // the noise was really there
  EXPECT_LT(worst, 5.0 * position_sigma);
  EXPECT_LT(normal_error, 1.5 * frame_normal_error / std::sqrt(frames));
  EXPECT_LT(std::sqrt(radiance_sum2), 1.2 * radiance_sigma + kQuant);
  EXPECT_LT(radiance_worst, 5.0 * radiance_sigma + kQuant);
}

// Surfels scattered at random over a fronto-parallel plane, one per pixel on average (a map whose surfels were
// averaged from many views no longer sits on any pixel grid): a Poisson layout leaves 37% of the pixel blocks
// empty and puts two or more surfels into 26%, so a pixel's own block alone updates only the 63% of surfels that
// are their block's best. The claims of the empty blocks' pixels on their neighbours' unmatched surfels update
// most of the rest; no pixel adds a surfel (but at the image border, which the surfels leave free), each surfel
// is updated at most once.
TEST(FuseFrame, PixelsWithoutASurfelInTheirBlockUpdateTheirNeighboursUnmatchedOnes) {
  const double distance = 1.0;
  const Scene scene(testing::PlaneScene(distance, 0.0), testing::CoarseSceneOptions());
  const CameraInfo camera = SmallCamera(160, 120);
  SurfelMap map;
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u_of(2.0, camera.width - 3.0), v_of(2.0, camera.height - 3.0);
  const int count = static_cast<int>((camera.width - 5.0) * (camera.height - 5.0));
  for (int i = 0; i < count; ++i) {
    Surfel surfel;
    surfel.position = Eigen::Vector3f(static_cast<float>((u_of(rng) - camera.cx) / camera.fx * distance),
                                      static_cast<float>((v_of(rng) - camera.cy) / camera.fy * distance),
                                      static_cast<float>(distance));
    surfel.normal = {0.0f, 0.0f, -1.0f};
    surfel.radius = static_cast<float>(1.5 * distance / camera.fx);
    surfel.weight = 1.0f;
    map.Add(surfel);
  }
  const Frame frame = FrameFromView(ViewRenderer(camera).Render(scene, Eigen::Isometry3d::Identity()), camera);
  const FusionStats stats = FuseFrame(frame, Eigen::Isometry3d::Identity(), 1, FusionOptions(), &map);
  // Own blocks alone: 1 - 1/e = 63.2% (measured 63.2%); with the claims, measured 84.4%.
  EXPECT_GT(stats.merged, 0.8 * count) << stats.BriefReport();
  EXPECT_LT(stats.added, 2 * (camera.width + camera.height)) << stats.BriefReport();
  for (std::size_t i = 0; i < map.size(); ++i) ASSERT_LE(map.weight[i], 2.0f);  // at most one update per frame
}

// A few poses of the office's default path, 1 cm and a fraction of a degree apart.
std::vector<Eigen::Isometry3d> OfficePoses(const SceneDescription& description, int count) {
  std::vector<Eigen::Isometry3d> poses;
  for (int i = 0; i < count; ++i) {
    const Eigen::Vector3d position = description.path.start + Eigen::Vector3d(0.01 * i, 0.005 * i, 0.0);
    poses.push_back(LookAt(position, description.path.look_at + Eigen::Vector3d(0.0, 0.0, 0.01 * i),
                           description.path.up));
  }
  return poses;
}

struct OfficeRun {
  SurfelMap map;
  std::vector<FusionStats> stats;
};

OfficeRun FuseOffice(const Scene& scene, const CameraInfo& camera, int frames, int num_threads) {
  const std::vector<Eigen::Isometry3d> poses = OfficePoses(scene.description(), frames);
  const ViewRenderer renderer(camera);
  FusionOptions options;
  options.num_threads = num_threads;
  OfficeRun run;
  for (int f = 0; f < frames; ++f) {
    const RenderedView view = renderer.Render(scene, poses[f]);
    const Frame frame = FrameFromView(view, camera, {0.001, 0.01, 7u + f}, 10.0, f);
    run.stats.push_back(FuseFrame(frame, poses[f], f, options, &run.map));
  }
  return run;
}

TEST(FuseFrame, AMovingCameraInTheOfficeKeepsSurfelsOnTheSurfaceAndRemovesNothing) {
  const Scene scene(BuiltinScene("office"), testing::CoarseSceneOptions());
  const CameraInfo camera = SmallCamera(160, 120);
  const int frames = 6;
  const OfficeRun run = FuseOffice(scene, camera, frames, 0);
  const int pixels = camera.width * camera.height;
  for (int f = 0; f < frames; ++f) {
    SCOPED_TRACE(run.stats[f].BriefReport());
    EXPECT_EQ(run.stats[f].removed, 0);  // a static scene at true poses: no free-space violations
    if (f > 0) {
      EXPECT_LT(run.stats[f].added, 0.1 * pixels);  // only what comes into view: no duplicate layers
      EXPECT_GT(run.stats[f].merged, 0.6 * pixels);
    }
  }
  // Every surfel averages noisy measurements (sigma 1 mm) of the true surface: within a few sigma of it, except
  // where a merge straddled a step shallower than the association gate (0.03 m x depth^2).
  std::vector<Eigen::Vector3d> points;
  for (std::size_t i = 0; i < run.map.size(); ++i) points.push_back(run.map.Get(i).position.cast<double>());
  const std::vector<Eigen::Vector3d> near = scene.RadianceAt(points, 0.004);
  const Eigen::Isometry3d camera_from_world = OfficePoses(scene.description(), 1)[0].inverse();
  int within = 0;
  for (std::size_t i = 0; i < points.size(); ++i) {
    if (std::isfinite(near[i].x())) {
      ++within;
      continue;
    }
    const double depth = (camera_from_world * points[i]).z();
    EXPECT_TRUE(scene.RadianceAt(points[i], FusionOptions{}.max_depth_difference_m * depth * depth).has_value())
        << "surfel " << i << " at depth " << depth << " m";
  }
  EXPECT_GT(within, 0.98 * points.size());
}

TEST(FuseFrame, IsIdenticalWhateverTheThreadCount) {
  const Scene scene(BuiltinScene("office"), testing::CoarseSceneOptions());
  const CameraInfo camera = SmallCamera(160, 120);
  const OfficeRun one = FuseOffice(scene, camera, 4, 1);
  for (const int threads : {2, 3}) {
    const OfficeRun many = FuseOffice(scene, camera, 4, threads);
    ASSERT_EQ(one.map.size(), many.map.size());
    const std::size_t n = one.map.size();
    EXPECT_EQ(std::memcmp(one.map.x.data(), many.map.x.data(), n * sizeof(float)), 0);
    EXPECT_EQ(std::memcmp(one.map.nz.data(), many.map.nz.data(), n * sizeof(float)), 0);
    EXPECT_EQ(std::memcmp(one.map.radius.data(), many.map.radius.data(), n * sizeof(float)), 0);
    EXPECT_EQ(std::memcmp(one.map.weight.data(), many.map.weight.data(), n * sizeof(float)), 0);
    EXPECT_EQ(std::memcmp(one.map.colour.data(), many.map.colour.data(), n * sizeof(HdrColour)), 0);
    for (std::size_t f = 0; f < one.stats.size(); ++f) EXPECT_EQ(one.stats[f].merged, many.stats[f].merged);
  }
}

// Issue 22, item 2: a Fuser whose index map comes from the candidates a ViewPredictor kept at the previous
// frame's pose (as DenseSlam runs them) makes the same map, bit for bit, as FuseFrame over the whole map.
TEST(Fuser, IndexCandidatesOfThePreviousPredictionGiveTheSameMap) {
  const Scene scene(BuiltinScene("office"), testing::CoarseSceneOptions());
  const CameraInfo camera = SmallCamera(160, 120);
  const int frames = 5;
  const OfficeRun whole = FuseOffice(scene, camera, frames, 0);
  const std::vector<Eigen::Isometry3d> poses = OfficePoses(scene.description(), frames);
  const ViewRenderer renderer(camera);
  Fuser fuser{FusionOptions{}};
  ViewPredictor predictor(PredictionOptions{}, /*keep_index_candidates=*/true);
  SurfelMap map;
  map.SetChunked(false);  // candidates are kept of maps without a block table (a chunked map culls its blocks)
  ModelPrediction prediction;
  int covered = 0;
  for (int f = 0; f < frames; ++f) {
    const Frame frame = FrameFromView(renderer.Render(scene, poses[f]), camera, {0.001, 0.01, 7u + f}, 10.0, f);
    const internal::IndexCandidates* candidates = predictor.index_candidates();
    covered += candidates != nullptr && internal::CandidatesCover(*candidates, map, poses[f], frame.intrinsics());
    const FusionStats stats = fuser.Fuse(frame, poses[f], f, &map, candidates);
    EXPECT_EQ(stats.merged, whole.stats[f].merged);
    EXPECT_EQ(stats.added, whole.stats[f].added);
    predictor.Predict(map, poses[f], frame.intrinsics(), f, &prediction);
  }
  EXPECT_EQ(covered, frames - 1);  // every frame after the first used them
  ASSERT_EQ(map.size(), whole.map.size());
  const std::size_t n = map.size();
  for (const auto& [ours, theirs] : {std::pair{&map.x, &whole.map.x}, {&map.y, &whole.map.y}, {&map.z, &whole.map.z},
                                     {&map.nx, &whole.map.nx}, {&map.radius, &whole.map.radius},
                                     {&map.weight, &whole.map.weight}})
    EXPECT_EQ(std::memcmp(ours->data(), theirs->data(), n * sizeof(float)), 0);
  EXPECT_EQ(std::memcmp(map.colour.data(), whole.map.colour.data(), n * sizeof(HdrColour)), 0);
  EXPECT_TRUE(map.last_seen == whole.map.last_seen);
}

// The stages check their options once, at construction, naming the field.
TEST(Fuser, ConstructionChecksTheOptions) {
  FusionOptions fusion;
  fusion.confidence_sigma = 0;
  EXPECT_NE(testing::ErrorOf([&] { Fuser{fusion}; }).find("confidence_sigma"), std::string::npos);
  PredictionOptions prediction;
  prediction.recent_frames = -1;
  EXPECT_NE(testing::ErrorOf([&] { ViewPredictor{prediction}; }).find("recent_frames"), std::string::npos);
}

// A fronto-parallel plane, fused from the identity pose; `edit` changes the left half's colour per frame.
class PlaneFrames : public ::testing::Test {
 protected:
  PlaneFrames()
      : scene_(testing::PlaneScene(1.0, 0.0), testing::CoarseSceneOptions()),
        camera_(SmallCamera(80, 60)),
        view_(ViewRenderer(camera_).Render(scene_, Eigen::Isometry3d::Identity())) {}

  Frame Make(int index, double exposure_ms) const { return FrameFromView(view_, camera_, {}, exposure_ms, index); }
  // Marks the left half saturated (state, no radiance, no confidence).
  static void SaturateLeft(Frame* frame, ColourState state) {
    for (int v = 0; v < frame->state.rows; ++v)
      for (int u = 0; u < frame->state.cols / 2; ++u) {
        frame->state.at<std::uint8_t>(v, u) = static_cast<std::uint8_t>(state);
        frame->radiance.at<cv::Vec3f>(v, u) = cv::Vec3f(0, 0, 0);
        frame->colour_weight.at<float>(v, u) = 0.0f;
      }
  }
  bool Left(const Surfel& s) const { return PixelOf(s.position, camera_).x < camera_.width / 2; }

  Scene scene_;
  CameraInfo camera_;
  RenderedView view_;
};

TEST_F(PlaneFrames, FourColourCasesThroughFusion) {
  SurfelMap map;
  const FusionOptions options;
  auto fuse = [&](const Frame& frame) { FuseFrame(frame, Eigen::Isometry3d::Identity(), frame.index, options, &map); };
  auto for_left = [&](auto&& check) {
    int n = 0;
    for (std::size_t i = 0; i < map.size(); ++i) {
      const Surfel s = map.Get(i);
      if (Left(s)) check(s), ++n;
    }
    EXPECT_GT(n, 100);
  };
  auto near = [](double a, double b) { return std::abs(a / b - 1.0) <= kQuant * 1.01; };
  // 0, 1: overexposed at 4 ms then 2 ms: eq. (4) keeps the bounds [2, 4] and the flag over; eq. (5) gives +2.
  Frame f0 = Make(0, 4.0);
  SaturateLeft(&f0, ColourState::kOver);
  fuse(f0);
  for_left([&](const Surfel& s) {
    ASSERT_TRUE(s.colour.overexposed());
    EXPECT_TRUE(near(s.colour.shortest_exposure_ms(), 4.0) && near(s.colour.longest_exposure_ms(), 4.0));
  });
  Frame f1 = Make(1, 2.0);
  SaturateLeft(&f1, ColourState::kOver);
  fuse(f1);
  for_left([&](const Surfel& s) {
    ASSERT_TRUE(s.colour.overexposed());
    EXPECT_TRUE(near(s.colour.shortest_exposure_ms(), 2.0) && near(s.colour.longest_exposure_ms(), 4.0));
    EXPECT_TRUE(near(Saturation(s.colour), 2.0));
  });
  // 2, 3: underexposed at 8 then 16 ms: the other flag restarts the bounds at t; eq. (5) gives -16.
  Frame f2 = Make(2, 8.0);
  SaturateLeft(&f2, ColourState::kUnder);
  fuse(f2);
  Frame f3 = Make(3, 16.0);
  SaturateLeft(&f3, ColourState::kUnder);
  fuse(f3);
  for_left([&](const Surfel& s) {
    ASSERT_TRUE(s.colour.underexposed());
    EXPECT_TRUE(near(s.colour.shortest_exposure_ms(), 8.0) && near(s.colour.longest_exposure_ms(), 16.0));
    EXPECT_TRUE(near(Saturation(s.colour), -16.0));
  });
  // 4: valid: overwrites, with confidence = radiometric weight x Keller's alpha.
  Frame f4 = Make(4, 10.0);
  f4.colour_weight.setTo(3.0f);
  fuse(f4);
  std::vector<Surfel> after_valid(map.size());
  for (std::size_t i = 0; i < map.size(); ++i) after_valid[i] = map.Get(i);
  for_left([&](const Surfel& s) {
    ASSERT_TRUE(s.colour.valid());
    const cv::Vec3f truth = view_.radiance.at<cv::Vec3f>(PixelOf(s.position, camera_));
    for (int c = 0; c < 3; ++c) EXPECT_TRUE(near(s.colour.radiance()[c], truth[c]));
    EXPECT_GT(s.colour.confidence(), 3.0 * 0.25);
    EXPECT_LT(s.colour.confidence(), 3.0 * (1 + kQuant));
  });
  // 5: overexposed again: a valid colour is kept as it was.
  Frame f5 = Make(5, 1.0);
  SaturateLeft(&f5, ColourState::kOver);
  fuse(f5);
  for (std::size_t i = 0; i < map.size(); ++i)
    if (Left(map.Get(i))) {
      EXPECT_EQ(map.colour[i].c1, after_valid[i].colour.c1);
      EXPECT_EQ(map.colour[i].c2, after_valid[i].colour.c2);
      EXPECT_EQ(map.colour[i].c4, after_valid[i].colour.c4);
    }
  // 6: valid at twice the radiance with weight 1: the per-channel average weighted 3 : 1 (alpha is the same
  // pixel's both times), confidences add.
  Frame f6 = Make(6, 10.0);
  f6.radiance *= 2.0;
  fuse(f6);
  for (std::size_t i = 0; i < map.size(); ++i) {
    const Surfel s = map.Get(i);
    const cv::Vec3f truth = view_.radiance.at<cv::Vec3f>(PixelOf(s.position, camera_));
    ASSERT_TRUE(s.colour.valid());
    if (!Left(s)) continue;
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(s.colour.radiance()[c] / truth[c], 1.25, 4 * kQuant);
    EXPECT_NEAR(s.colour.confidence() / after_valid[i].colour.confidence(), 4.0 / 3.0, 3 * kQuant);
  }
}

TEST_F(PlaneFrames, LdrModeAveragesRawLevelsAndNeverSaturates) {
  FusionOptions options;
  options.colour = ColourMode::kLdr;
  SurfelMap map;
  Frame a = Make(0, 10.0), b = Make(1, 10.0);
  a.rgb.setTo(cv::Scalar(200, 255, 0));
  b.rgb.setTo(cv::Scalar(100, 255, 0));
  for (Frame* f : {&a, &b}) {  // the LDR baseline needs no rectified colour
    f->radiance.release();
    f->state.release();
    f->colour_weight.release();
  }
  FuseFrame(a, Eigen::Isometry3d::Identity(), 0, options, &map);
  FuseFrame(b, Eigen::Isometry3d::Identity(), 1, options, &map);
  ASSERT_GT(map.size(), 0u);
  for (std::size_t i = 0; i < map.size(); ++i) {
    const HdrColour& c = map.colour[i];
    ASSERT_TRUE(c.valid());
    EXPECT_NEAR(c.radiance()[0], 150.0, 150.0 * 2 * kQuant);
    EXPECT_NEAR(c.radiance()[1], 255.0, 255.0 * 2 * kQuant);
    EXPECT_EQ(c.radiance()[2], 0.0f);
    EXPECT_NEAR(c.confidence(), map.weight[i], 2.0 * kQuant * map.weight[i]);  // both: the sum of the alphas
  }
}

TEST_F(PlaneFrames, UnstableSurfelsAreRemovedOnceTooOldStableOnesStay) {
  FusionOptions options;
  SurfelMap map;
  const int fused = 4;  // weight 4 alpha: stable (>= 3) near the centre, unstable towards the corners
  for (int f = 0; f < fused; ++f) FuseFrame(Make(f, 10.0), Eigen::Isometry3d::Identity(), f, options, &map);
  int stable = 0;
  for (float w : map.weight) stable += w >= options.stable_weight;
  const int total = static_cast<int>(map.size());
  ASSERT_GT(stable, 100);
  ASSERT_LT(stable, total - 100);
  Frame empty = Make(0, 10.0);
  empty.levels[0].vertex.setTo(cv::Scalar::all(0));
  empty.levels[0].normal.setTo(cv::Scalar::all(0));
  const int last = fused - 1;
  for (int f = fused; f <= last + options.unstable_max_age_frames; ++f) {
    const FusionStats stats = FuseFrame(empty, Eigen::Isometry3d::Identity(), f, options, &map);
    EXPECT_EQ(stats.removed, 0) << "frame " << f;
  }
  const FusionStats stats =
      FuseFrame(empty, Eigen::Isometry3d::Identity(), last + options.unstable_max_age_frames + 1, options, &map);
  EXPECT_EQ(stats.removed, total - stable);
  EXPECT_EQ(static_cast<int>(map.size()), stable);
  for (float w : map.weight) EXPECT_GE(w, options.stable_weight);
}

TEST_F(PlaneFrames, StableSurfelsInFreeSpaceAreRemoved) {
  FusionOptions options;
  SurfelMap map;
  for (int f = 0; f < 12; ++f) FuseFrame(Make(f, 10.0), Eigen::Isometry3d::Identity(), f, options, &map);
  int stable = 0;
  for (float w : map.weight) stable += w >= options.stable_weight;
  // The wall moves back by 0.5 m: the camera now sees through the stable surfels at 1 m.
  const Scene behind(testing::PlaneScene(1.5, 0.0), testing::CoarseSceneOptions());
  const Frame frame = FrameFromView(ViewRenderer(camera_).Render(behind, Eigen::Isometry3d::Identity()), camera_, {},
                                    10.0, 12);
  const std::size_t before = map.size();
  const FusionStats stats = FuseFrame(frame, Eigen::Isometry3d::Identity(), 12, options, &map);
  EXPECT_EQ(stats.removed, stable);
  EXPECT_EQ(stats.added, UsablePixels(frame));
  EXPECT_EQ(map.size(), before - stable + stats.added);
  for (std::size_t i = 0; i < map.size(); ++i)
    if (map.z[i] < 1.25f) {
      EXPECT_LT(map.weight[i], options.stable_weight);  // only unstable ones remain at 1 m
    }
}

TEST(ColourMode, NamesRoundTripAndUnknownNamesListTheChoices) {
  EXPECT_STREQ(ToString(ColourMode::kHdr), "hdr");
  EXPECT_STREQ(ToString(ColourMode::kLdr), "ldr");
  EXPECT_EQ(ColourModeFromString("hdr"), ColourMode::kHdr);
  EXPECT_EQ(ColourModeFromString("ldr"), ColourMode::kLdr);
  const std::string message = testing::ErrorOf([] { ColourModeFromString("rgb"); });
  EXPECT_NE(message.find("'rgb'"), std::string::npos);
  EXPECT_NE(message.find("hdr, ldr"), std::string::npos);
}

// A surfel on every pixel's ray at `depth_m`, facing the camera, and a frame that sees the same points with
// normals tilted by `tilt_deg`: how many pixels merge (the rest make new surfels).
FusionStats FuseTiltedNormals(double depth_m, double tilt_deg, const FusionOptions& base) {
  const CameraInfo camera = SmallCamera(16, 12);
  Frame frame;
  frame.levels[0].intrinsics = testing::IntrinsicsOf(camera);
  frame.levels[0].vertex.create(camera.height, camera.width, CV_32FC3);
  frame.levels[0].normal.create(camera.height, camera.width, CV_32FC3);
  frame.rgb = cv::Mat(camera.height, camera.width, CV_8UC3, cv::Scalar::all(100));
  const float tilt = static_cast<float>(tilt_deg * kPi / 180.0);
  SurfelMap map;
  for (int v = 0; v < camera.height; ++v)
    for (int u = 0; u < camera.width; ++u) {
      const cv::Vec3f p(static_cast<float>((u - camera.cx) / camera.fx * depth_m),
                        static_cast<float>((v - camera.cy) / camera.fy * depth_m), static_cast<float>(depth_m));
      frame.levels[0].vertex.at<cv::Vec3f>(v, u) = p;
      frame.levels[0].normal.at<cv::Vec3f>(v, u) = cv::Vec3f(std::sin(tilt), 0.0f, -std::cos(tilt));
      Surfel surfel;
      surfel.position = {p[0], p[1], p[2]};
      surfel.normal = {0.0f, 0.0f, -1.0f};
      surfel.radius = static_cast<float>(1.5 * depth_m / camera.fx);
      surfel.weight = 1.0f;
      map.Add(surfel);
    }
  FusionOptions options = base;
  options.colour = ColourMode::kLdr;
  return FuseFrame(frame, Eigen::Isometry3d::Identity(), 1, options, &map);
}

TEST(FuseFrame, TheNormalGateWidensWithDepthBeyondNormalGateDepth) {
  const FusionOptions options;  // 20 degrees to 1.5 m, then x depth / 1.5 m, at most 60
  EXPECT_FLOAT_EQ(NormalGateDeg(options, 0.5f), 20.0f);
  EXPECT_FLOAT_EQ(NormalGateDeg(options, 1.5f), 20.0f);
  EXPECT_FLOAT_EQ(NormalGateDeg(options, 3.0f), 40.0f);
  EXPECT_FLOAT_EQ(NormalGateDeg(options, 6.0f), 60.0f);
  FusionOptions fixed;
  fixed.normal_gate_depth_m = 0.0f;
  EXPECT_FLOAT_EQ(NormalGateDeg(fixed, 3.0f), 20.0f);

  const int pixels = 16 * 12;
  // 30 degrees off: beyond the gate at 1 m (a new surfel per pixel), within it at 3 m (40 degrees there).
  const FusionStats near = FuseTiltedNormals(1.0, 30.0, options);
  EXPECT_EQ(near.merged, 0) << near.BriefReport();
  EXPECT_EQ(near.added, pixels) << near.BriefReport();
  const FusionStats far = FuseTiltedNormals(3.0, 30.0, options);
  EXPECT_EQ(far.merged, pixels) << far.BriefReport();
  EXPECT_EQ(far.added, 0) << far.BriefReport();
  // A fixed gate makes new surfels at 3 m too; 45 degrees is beyond the widened gate as well.
  EXPECT_EQ(FuseTiltedNormals(3.0, 30.0, fixed).added, pixels);
  EXPECT_EQ(FuseTiltedNormals(3.0, 45.0, options).added, pixels);
  // Within 20 degrees merges at any depth.
  EXPECT_EQ(FuseTiltedNormals(1.0, 15.0, options).merged, pixels);
  // At 6 m and beyond the depth table's end (10.23 m), the cap: 55 degrees merges, 65 does not.
  for (const double depth : {6.0, 12.0}) {
    EXPECT_EQ(FuseTiltedNormals(depth, 55.0, options).merged, pixels) << depth << " m";
    EXPECT_EQ(FuseTiltedNormals(depth, 65.0, options).added, pixels) << depth << " m";
  }
}

TEST(FusionOptions, CheckNamesTheField) {
  FusionOptions options;
  EXPECT_TRUE(options.Check());
  options.index_supersample = 0;
  EXPECT_NE(testing::ErrorOf([&] { options.Check(); }).find("index_supersample"), std::string::npos);
  options = {};
  options.max_depth_difference_m = -1;
  EXPECT_NE(testing::ErrorOf([&] { options.Check(); }).find("max_depth_difference_m"), std::string::npos);
  options = {};
  options.confidence_sigma = 0;
  EXPECT_NE(testing::ErrorOf([&] { options.Check(); }).find("confidence_sigma"), std::string::npos);
  options = {};
  options.normal_gate_depth_m = -1;
  EXPECT_NE(testing::ErrorOf([&] { options.Check(); }).find("normal_gate_depth_m"), std::string::npos);
  options = {};
  options.max_normal_angle_cap_deg = 10;
  EXPECT_NE(testing::ErrorOf([&] { options.Check(); }).find("max_normal_angle_cap_deg"), std::string::npos);
  options = {};
  options.unstable_max_age_frames = -1;
  EXPECT_NE(testing::ErrorOf([&] { options.Check(); }).find("unstable_max_age_frames"), std::string::npos);
}

TEST(FuseFrame, RejectsFramesWithoutTheMapsItNeeds) {
  const CameraInfo camera = SmallCamera(16, 12);
  Frame frame;
  frame.levels[0].intrinsics = testing::IntrinsicsOf(camera);
  SurfelMap map;
  EXPECT_NE(testing::ErrorOf([&] { FuseFrame(frame, Eigen::Isometry3d::Identity(), 0, {}, &map); }).find("vertex"),
            std::string::npos);
  frame.levels[0].vertex = cv::Mat(12, 16, CV_32FC3, cv::Scalar::all(0));
  frame.levels[0].normal = cv::Mat(12, 16, CV_32FC3, cv::Scalar::all(0));
  EXPECT_NE(testing::ErrorOf([&] { FuseFrame(frame, Eigen::Isometry3d::Identity(), 0, {}, &map); }).find("radiance"),
            std::string::npos);
  FusionOptions ldr;
  ldr.colour = ColourMode::kLdr;
  EXPECT_NE(testing::ErrorOf([&] { FuseFrame(frame, Eigen::Isometry3d::Identity(), 0, ldr, &map); }).find("rgb"),
            std::string::npos);
}

}  // namespace
}  // namespace hdrslam
