// Completeness and radiance error against the simulator: a model of exact truth samples is complete with zero
// error, a hole of known area costs that area, per-channel scales are fitted away, and multiplicative noise of
// sigma gives the median of the largest of three |N(0, sigma^2)|.
#include "hdrslam/eval/reconstruction_metrics.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "hdrslam/geometry/pinhole.h"
#include "hdrslam/sim/render.h"
#include "support/test_support.h"

namespace hdrslam {
namespace {

// 4:3 cameras of the 640x480 one's field of view.
CameraInfo Camera(int width, int height) { return testing::ScaledCamera(width, height); }

// Every rendered surface point (every `step`-th pixel from `first`) of the views, with its rendered radiance
// and world normal: samples of the exact truth.
struct TruthSamples {
  ModelSamples model;
  std::vector<Eigen::Vector3f> normals;
};
TruthSamples SampleViews(const Scene& scene, const CameraInfo& camera, const std::vector<Eigen::Isometry3d>& poses,
                         int step, int first) {
  const ViewRenderer renderer(camera);
  const PinholeCamera pinhole(camera.fx, camera.fy, camera.cx, camera.cy, camera.distortion);
  TruthSamples out;
  for (const Eigen::Isometry3d& world_from_camera : poses) {
    const RenderedView view = renderer.Render(scene, world_from_camera);
    for (int v = first; v < camera.height; v += step)
      for (int u = first; u < camera.width; u += step) {
        const float z = view.depth_m.at<float>(v, u);
        if (z <= 0.0f) continue;
        const cv::Vec3f l = view.radiance.at<cv::Vec3f>(v, u);
        const cv::Vec3f n = view.normal.at<cv::Vec3f>(v, u);
        out.model.positions.push_back((world_from_camera * pinhole.Backproject(u, v, z)).cast<float>());
        out.model.radiance.emplace_back(l[0], l[1], l[2]);
        out.model.valid_colour.push_back(1);
        out.normals.push_back((world_from_camera.linear() * Eigen::Vector3d(n[0], n[1], n[2])).cast<float>());
      }
  }
  return out;
}

Scene OfficeScene() {
  SceneOptions options;
  options.cache_texel_m = 0.05;
  return Scene(BuiltinScene("office"), options);
}

TEST(Completeness, ExactTruthSamplesAreComplete) {
  const Scene scene = OfficeScene();
  const std::vector<Eigen::Isometry3d> poses = testing::ScenePathPoses(scene, 8);
  SeenSurfaceOptions options;
  options.pixel_stride = 2;  // 320x240 samples of a 640x480 camera: 7.6 mm at 2 m, under the 1 cm voxel
  const SeenSurface seen = SampleSeenSurface(scene, Camera(640, 480), poses, options);
  ASSERT_GT(seen.centroid.size(), 2000u);
  EXPECT_LT(seen.centroid.size(), seen.voxels_seen);  // some voxels were seen by fewer than 5 frames
  for (std::uint32_t f : seen.frames) ASSERT_GE(f, 5u);
  // The model: 320x240 renders of the same poses with the pixel grid shifted by half a pixel, a different
  // sampling of the surface.
  CameraInfo shifted = Camera(320, 240);
  shifted.cx += 0.5;
  shifted.cy += 0.5;
  const TruthSamples truth = SampleViews(scene, shifted, poses, 1, 0);
  const CompletenessResult full = ValidColourCompleteness(seen, truth.model);
  EXPECT_GT(full.completeness, 0.995) << full.BriefReport();
  EXPECT_EQ(full.model_valid, truth.model.size());
  // Invalid colours do not count: marking every sample invalid leaves nothing covered.
  ModelSamples invalid = truth.model;
  std::fill(invalid.valid_colour.begin(), invalid.valid_colour.end(), 0);
  EXPECT_EQ(ValidColourCompleteness(seen, invalid).completeness, 0.0);
  // Half the samples, at random, still cover the surface (coverage is "a sample within 1 cm").
  ModelSamples half = truth.model;
  std::mt19937 rng(5);
  for (auto& valid : half.valid_colour) valid = rng() % 2;
  EXPECT_GT(ValidColourCompleteness(seen, half).completeness, 0.99);
}

// A 1 m x 0.75 m plane 2 m in front of the camera, turned 30 degrees about the vertical axis.
SceneDescription TiltedWall(Eigen::Isometry3d* world_from_wall) {
  Shape wall;
  wall.name = "wall";
  wall.kind = ShapeKind::kPlane;
  wall.size = {1.0, 0.75, 0.0};
  wall.world_from_object = Eigen::Translation3d(0.0, 0.0, 2.0) * Eigen::AngleAxisd(M_PI / 6, Eigen::Vector3d::UnitY());
  *world_from_wall = wall.world_from_object;
  SceneDescription scene;
  scene.shapes.push_back(wall);
  scene.ambient = {0.2, 0.2, 0.2};
  return scene;
}

TEST(Completeness, AHoleOfKnownAreaCostsThatArea) {
  Eigen::Isometry3d world_from_wall;
  SceneOptions scene_options;
  scene_options.cache_texel_m = 0.1;
  const Scene scene(TiltedWall(&world_from_wall), scene_options);
  // 8 frames around the origin, each seeing the whole wall.
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> offset(-0.05, 0.05), angle(-0.02, 0.02);
  std::vector<Eigen::Isometry3d> poses;
  for (int i = 0; i < 8; ++i)
    poses.push_back(Eigen::Translation3d(offset(rng), offset(rng), offset(rng)) *
                    Eigen::AngleAxisd(angle(rng), Eigen::Vector3d::UnitY()) *
                    Eigen::AngleAxisd(angle(rng), Eigen::Vector3d::UnitX()));
  SeenSurfaceOptions options;
  options.pixel_stride = 1;  // 320x240: 7.6 mm pixels at 2 m (10 mm along the tilt)
  const SeenSurface seen = SampleSeenSurface(scene, Camera(320, 240), poses, options);
  // Area weighting recovers the true area (0.75 m^2) although the plane cuts the voxels obliquely; the error is
  // the Monte-Carlo noise of the footprints plus voxels the wall's border cuts (counted in fewer frames).
  EXPECT_NEAR(seen.total_area_m2(), 0.75, 0.02);
  EXPECT_GT(seen.centroid.size(), 0.75 / (0.01 * 0.01));  // more voxels than the area / voxel^2 (oblique)

  // The model: a 2.5 mm grid on the wall, with a 0.3 m x 0.3 m square hole centred at (0.1, -0.05).
  const double spacing = 0.0025, radius = 0.01;
  const Eigen::Vector2d hole_centre(0.1, -0.05);
  ModelSamples model;
  std::vector<std::uint8_t> outside_hole;
  double first_kept = 1.0;  // the grid's nearest coordinate outside the hole along x, relative to its centre
  for (int i = 0; i < 400; ++i)
    for (int j = 0; j < 300; ++j) {
      const Eigen::Vector2d p(-0.5 + (i + 0.5) * spacing, -0.375 + (j + 0.5) * spacing);
      const Eigen::Vector2d d = (p - hole_centre).cwiseAbs();
      const bool in_hole = d.x() < 0.15 && d.y() < 0.15;
      model.positions.push_back((world_from_wall * Eigen::Vector3d(p.x(), p.y(), 0.0)).cast<float>());
      model.valid_colour.push_back(1);
      outside_hole.push_back(!in_hole);
      if (!in_hole && d.y() < 0.1) first_kept = std::min(first_kept, d.x());
    }
  EXPECT_GT(ValidColourCompleteness(seen, model, radius).completeness, 0.98);  // before the hole: all but rounding
  // Uncovered: the square shrunk by the radius on each side (the grid's edge rows sit at first_kept). The hole's
  // border in the grid is within a spacing of 0.15 m, the same on both axes.
  const double uncovered_side = 2.0 * (first_kept - radius);
  const double expected = 1.0 - uncovered_side * uncovered_side / seen.total_area_m2();
  ModelSamples holed = model;
  holed.valid_colour = outside_hole;
  const CompletenessResult result = ValidColourCompleteness(seen, holed, radius);
  // Tolerance: voxel centroids near the uncovered square's border (4 x 0.28 m long) fall either way within
  // about half a voxel: +-0.28 * 4 * 0.005 m^2 = 0.0056 m^2, 0.75% of the area; and the area estimate's 2%.
  EXPECT_NEAR(result.completeness, expected, 0.01) << result.BriefReport();
  EXPECT_LT(result.completeness, 0.92);
  EXPECT_GT(result.completeness, 0.87);
}

TEST(Completeness, SurfaceTheDepthSensorCannotMeasureIsNotSeen) {
  Eigen::Isometry3d world_from_wall;
  SceneOptions scene_options;
  scene_options.cache_texel_m = 0.1;
  const Scene scene(TiltedWall(&world_from_wall), scene_options);
  const std::vector<Eigen::Isometry3d> poses(5, Eigen::Isometry3d::Identity());
  SeenSurfaceOptions options;
  options.pixel_stride = 1;
  const double full = SampleSeenSurface(scene, Camera(320, 240), poses, options).total_area_m2();
  EXPECT_NEAR(full, 0.75, 0.02);
  // The wall spans depths 2 -+ 0.5 sin(30 deg) = [1.75, 2.25] m, linearly across its width: beyond the range
  // nothing is seen; from 2 m on, the far half.
  options.max_depth_m = 1.7;
  EXPECT_EQ(SampleSeenSurface(scene, Camera(320, 240), poses, options).total_area_m2(), 0.0);
  options.max_depth_m = 10.0;
  options.min_depth_m = 2.0;
  EXPECT_NEAR(SampleSeenSurface(scene, Camera(320, 240), poses, options).total_area_m2(), 0.375, 0.02);
  // The wall's normal is 30 degrees off the optical axis, and its rays turn at most 14 degrees towards it (the
  // near edge, x = 0.43 m at z = 1.75 m), so every pixel sees it at 16 degrees or more: a 15-degree limit leaves
  // none of it, a 20-degree limit the strip x / z > tan(10 deg) (0.105 m^2 at the centre row, less off it).
  options.min_depth_m = 0.0;
  options.max_incidence_deg = 15.0;
  EXPECT_EQ(SampleSeenSurface(scene, Camera(320, 240), poses, options).total_area_m2(), 0.0);
  options.max_incidence_deg = 20.0;
  const double strip = SampleSeenSurface(scene, Camera(320, 240), poses, options).total_area_m2();
  EXPECT_GT(strip, 0.02);
  EXPECT_LT(strip, 0.11);
}

TEST(Completeness, OptionsAreChecked) {
  SeenSurfaceOptions options;
  options.voxel_m = 0.0;
  EXPECT_THAT(testing::ErrorOf([&] { options.Check(); }), ::testing::HasSubstr("voxel_m"));
  options = {};
  options.min_frames = 0;
  EXPECT_THAT(testing::ErrorOf([&] { options.Check(); }), ::testing::HasSubstr("min_frames"));
  options = {};
  options.max_depth_m = options.min_depth_m;
  EXPECT_THAT(testing::ErrorOf([&] { options.Check(); }),
              ::testing::HasSubstr("max_depth_m = 0 must be > min_depth_m = 0"));
  options = {};
  options.max_incidence_deg = 95.0;
  EXPECT_THAT(testing::ErrorOf([&] { options.Check(); }), ::testing::HasSubstr("max_incidence_deg"));
}

class RadianceErrorTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    scene_ = new Scene(OfficeScene());
    const std::vector<Eigen::Isometry3d> poses = testing::ScenePathPoses(*scene_, 3);
    samples_ = new TruthSamples(SampleViews(*scene_, Camera(160, 120), poses, 1, 0));
  }
  static void TearDownTestSuite() {
    delete scene_;
    delete samples_;
  }
  static Scene* scene_;
  static TruthSamples* samples_;
};
Scene* RadianceErrorTest::scene_ = nullptr;
TruthSamples* RadianceErrorTest::samples_ = nullptr;

TEST_F(RadianceErrorTest, KnownChannelScalesAreFittedAway) {
  ModelSamples model = samples_->model;
  ASSERT_GT(model.size(), 30000u);
  const Eigen::Vector3f scale(2.0f, 0.5f, 4.0f);  // estimate = scale x truth
  for (auto& l : model.radiance) l = l.cwiseProduct(scale);
  const RadianceErrorResult result = RadianceError(*scene_, model);
  EXPECT_EQ(result.evaluated + result.black, model.size());
  EXPECT_EQ(result.no_surface, 0u);
  EXPECT_NEAR(result.channel_scale.x(), 0.5, 0.5 * 1e-5);
  EXPECT_NEAR(result.channel_scale.y(), 2.0, 2.0 * 1e-5);
  EXPECT_NEAR(result.channel_scale.z(), 0.25, 0.25 * 1e-5);
  // Rendered and looked-up truths are the same surface point up to float depth; pixels on edges between
  // surfaces may find the neighbour (render_test allows 0.2% of them).
  EXPECT_LT(result.median, 1e-5) << result.BriefReport();
  EXPECT_LT(result.p90, 1e-4) << result.BriefReport();
}

TEST_F(RadianceErrorTest, SurfelsOffTheSurfaceFindTheirTruth) {
  ModelSamples model = samples_->model;
  for (std::size_t i = 0; i < model.size(); ++i) model.positions[i] += 0.005f * samples_->normals[i];
  const RadianceErrorResult near = RadianceError(*scene_, model);
  EXPECT_LT(near.median, 1e-4) << near.BriefReport();
  EXPECT_LT(near.no_surface, model.size() / 100);
  // 3 cm off with a 2 cm tolerance: no truth, counted apart; invalid colours are not evaluated.
  for (std::size_t i = 0; i < model.size(); ++i) model.positions[i] += 0.025f * samples_->normals[i];
  model.valid_colour[0] = 0;
  const RadianceErrorResult far = RadianceError(*scene_, model);
  EXPECT_GT(far.no_surface, model.size() * 9 / 10);
  EXPECT_EQ(far.no_surface + far.evaluated + far.black, model.size() - 1);
}

TEST_F(RadianceErrorTest, MultiplicativeNoiseGivesTheExpectedMedian) {
  ModelSamples model = samples_->model;
  const double sigma = 0.05;
  std::mt19937 rng(21);
  std::normal_distribution<float> z(0.0f, 1.0f);
  for (auto& l : model.radiance)
    for (int c = 0; c < 3; ++c) l[c] *= static_cast<float>(1.0 + sigma * z(rng));
  const RadianceErrorResult result = RadianceError(*scene_, model);
  // The fit: median(1 / (1 + sigma z)) = 1. The error is then max_c sigma |z_c|, whose CDF is erf(m / sqrt 2)^3:
  // the median m solves erf(m / sqrt 2)^3 = 1/2 and the 90th percentile erf(m / sqrt 2)^3 = 0.9.
  auto quantile = [](double p) {
    double lo = 0.0, hi = 10.0;
    for (int i = 0; i < 100; ++i) {
      const double mid = 0.5 * (lo + hi);
      (std::pow(std::erf(mid / std::sqrt(2.0)), 3.0) < p ? lo : hi) = mid;
    }
    return lo;
  };
  const double m50 = quantile(0.5), m90 = quantile(0.9);  // 1.2647, 2.1212
  EXPECT_NEAR(m50, 1.2647, 1e-3);
  // Std of a sample quantile: sqrt(p (1 - p) / n) / density, density = 3 erf^2 sqrt(2 / pi) exp(-m^2 / 2).
  auto density = [](double m) {
    return 3.0 * std::pow(std::erf(m / std::sqrt(2.0)), 2.0) * std::sqrt(2.0 / M_PI) * std::exp(-0.5 * m * m);
  };
  const double n = static_cast<double>(result.evaluated);
  const double std50 = sigma * std::sqrt(0.25 / n) / density(m50);
  const double std90 = sigma * std::sqrt(0.09 / n) / density(m90);
  // The fitted scale is off by ~1.25 sigma / sqrt(n) per channel, which moves the quantiles by less than that.
  const double fit = 1.25 * sigma / std::sqrt(n);
  EXPECT_NEAR(result.median, sigma * m50, 4.0 * std50 + fit) << result.BriefReport();
  EXPECT_NEAR(result.p90, sigma * m90, 4.0 * std90 + fit) << result.BriefReport();
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(result.channel_scale[c], 1.0, 4.0 * fit);
}

TEST(RadianceError, PrecomputedTruthAndBlackSurfaces) {
  ModelSamples model;
  std::vector<Eigen::Vector3d> truth;
  for (int i = 0; i < 5; ++i) {
    model.positions.emplace_back(0.0f, 0.0f, static_cast<float>(i));
    model.valid_colour.push_back(1);
    model.radiance.emplace_back(1.0f, 1.0f, 1.0f);
  }
  truth = {{2, 2, 2}, {2, 2, 2}, {2, 2, 2}, {0, 0, 0}, {2, 2, 2}};
  truth[4] = Eigen::Vector3d::Constant(std::nan(""));
  model.radiance[2] = {1.0f, 1.0f, 1.5f};  // 50% too bright in blue after the fit
  const RadianceErrorResult result = RadianceError(truth, model);
  EXPECT_EQ(result.evaluated, 3u);
  EXPECT_EQ(result.black, 1u);
  EXPECT_EQ(result.no_surface, 1u);
  EXPECT_NEAR(result.channel_scale.z(), 2.0, 1e-12);  // median of 2, 2, 4/3
  EXPECT_NEAR(result.errors[2], 0.5, 1e-6);
  EXPECT_NEAR(result.median, 0.0, 1e-12);
  EXPECT_NEAR(result.p90, 0.5, 1e-6);
  EXPECT_THAT(result.BriefReport(), ::testing::HasSubstr("3 valid surfels"));
}

}  // namespace
}  // namespace hdrslam
