// EvaluateModel on models made of exact truth samples of the office: zero error and full coverage; surfels moved
// a known distance off the surface measure that distance; per-channel scales are fitted away but not by the
// global fit; never-valid surfels count by color_state; the radiance classes split at the truth's terciles.
#include "hdrslam/eval/model_evaluation.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <random>

#include "hdrslam/geometry/pinhole.h"
#include "hdrslam/sim/render.h"
#include "support/test_support.h"

namespace hdrslam {
namespace {

// Every rendered pixel of the views as a valid surfel with its true radiance and world normal.
SurfelPlyData TruthModel(const Scene& scene, const CameraInfo& camera, const std::vector<Eigen::Isometry3d>& poses) {
  const ViewRenderer renderer(camera);
  const PinholeCamera pinhole(camera.fx, camera.fy, camera.cx, camera.cy, camera.distortion);
  SurfelPlyData ply;
  for (const Eigen::Isometry3d& world_from_camera : poses) {
    const RenderedView view = renderer.Render(scene, world_from_camera);
    for (int v = 0; v < camera.height; ++v)
      for (int u = 0; u < camera.width; ++u) {
        const float z = view.depth_m.at<float>(v, u);
        if (z <= 0.0f) continue;
        const cv::Vec3f l = view.radiance.at<cv::Vec3f>(v, u);
        const cv::Vec3f n = view.normal.at<cv::Vec3f>(v, u);
        const Eigen::Vector3f p = (world_from_camera * pinhole.Backproject(u, v, z)).cast<float>();
        const Eigen::Vector3f normal = (world_from_camera.linear() * Eigen::Vector3d(n[0], n[1], n[2])).cast<float>();
        const std::size_t i = ply.size();
        ply.Resize(i + 1);
        ply.x[i] = p.x(), ply.y[i] = p.y(), ply.z[i] = p.z();
        ply.nx[i] = normal.x(), ply.ny[i] = normal.y(), ply.nz[i] = normal.z();
        ply.radius[i] = 0.005f;
        ply.weight[i] = 10.0f;
        ply.color_confidence[i] = 1.0f;
        ply.radiance_r[i] = l[0], ply.radiance_g[i] = l[1], ply.radiance_b[i] = l[2];
        ply.color_state[i] = static_cast<std::uint8_t>(SurfelPlyColourState::kValid);
      }
  }
  return ply;
}

class ModelEvaluationTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    SceneOptions options;
    options.cache_texel_m = 0.05;
    scene_ = new Scene(BuiltinScene("office"), options);
    const std::vector<Eigen::Isometry3d> poses = testing::ScenePathPoses(*scene_, 6);
    model_ = new SurfelPlyData(TruthModel(*scene_, testing::ScaledCamera(160, 120), poses));
    SeenSurfaceOptions seen_options;
    seen_options.pixel_stride = 1;
    seen_options.min_frames = 3;
    // The seen surface from the same pixels: every seen voxel's samples are surfels of the model.
    seen_ = new SeenSurface(SampleSeenSurface(*scene_, testing::ScaledCamera(160, 120), poses, seen_options));
  }
  static void TearDownTestSuite() {
    delete scene_;
    delete model_;
    delete seen_;
  }
  static Scene* scene_;
  static SurfelPlyData* model_;
  static SeenSurface* seen_;
};
Scene* ModelEvaluationTest::scene_ = nullptr;
SurfelPlyData* ModelEvaluationTest::model_ = nullptr;
SeenSurface* ModelEvaluationTest::seen_ = nullptr;

TEST_F(ModelEvaluationTest, ExactTruthSamplesHaveNoErrorAndCoverTheSeenSurface) {
  ASSERT_GT(model_->size(), 50000u);
  const ModelEvaluation e = EvaluateModel(*scene_, *model_, seen_);
  EXPECT_EQ(e.surfels, model_->size());
  EXPECT_EQ(e.valid, model_->size());
  EXPECT_EQ(e.never_valid_fraction, 0.0);
  // As RadianceError(scene, model), the benchmark's call, computes it.
  const RadianceErrorResult direct = RadianceError(*scene_, ModelSamplesFromPly(*model_));
  EXPECT_EQ(e.radiance.median, direct.median);
  EXPECT_EQ(e.radiance.p90, direct.p90);
  EXPECT_LT(e.radiance.median, 1e-5) << e.BriefReport();
  EXPECT_LT(e.radiance_global.median, 1e-5) << e.BriefReport();
  // Back-projected float depths: within a fraction of a millimetre of the surface.
  EXPECT_EQ(e.surface_outliers, 0u);
  EXPECT_LT(e.surface_distance_m.median, 1e-4) << e.BriefReport();
  ASSERT_TRUE(e.has_seen_surface);
  EXPECT_GT(e.colour_completeness.completeness, 0.99) << e.BriefReport();
  EXPECT_EQ(e.geometry_completeness.completeness, e.colour_completeness.completeness);
  // Classes: area terciles of the seen surface, so each holds about a third of its area.
  double area = 0.0;
  for (const RadianceClassResult& c : e.classes) area += c.seen_area_m2;
  EXPECT_NEAR(area, e.colour_completeness.seen_area_m2, 1e-3 * area);
  for (const RadianceClassResult& c : e.classes) {
    EXPECT_NEAR(c.seen_area_m2, area / 3, 0.05 * area) << c.name;
    EXPECT_GT(c.completeness, 0.98) << c.name;
    EXPECT_GT(c.radiance.evaluated, 1000u) << c.name;
  }
  EXPECT_LT(e.classes[0].max_luminance, e.classes[2].min_luminance);
  EXPECT_EQ(e.class_basis, "seen surface (area)");
}

TEST_F(ModelEvaluationTest, SurfelsOffTheSurfaceMeasureTheirDistance) {
  SurfelPlyData moved = *model_;
  const float offset = 0.004f;
  for (std::size_t i = 0; i < moved.size(); ++i) {
    moved.x[i] += offset * moved.nx[i];
    moved.y[i] += offset * moved.ny[i];
    moved.z[i] += offset * moved.nz[i];
  }
  const ModelEvaluation e = EvaluateModel(*scene_, moved, nullptr);
  // 4 mm along the normal is 4 mm from the surface, except near edges and corners where another surface is
  // nearer (a few percent of the samples): the median is exact to float precision.
  EXPECT_NEAR(e.surface_distance_m.median, offset, 1e-5) << e.BriefReport();
  EXPECT_LE(e.surface_distance_m.max, offset + 1e-5);
  EXPECT_FALSE(e.has_seen_surface);
  EXPECT_EQ(e.class_basis, "evaluated surfels");
  for (const RadianceClassResult& c : e.classes)  // count terciles of the evaluated surfels
    EXPECT_NEAR(static_cast<double>(c.radiance.evaluated), e.radiance.evaluated / 3.0, 0.02 * e.radiance.evaluated);
  // 5 mm off with a 4.5 mm outlier distance: outliers, except where another surface is nearer.
  ModelEvaluationOptions options;
  options.max_surface_distance_m = 0.0045;
  for (std::size_t i = 0; i < moved.size(); ++i) {
    moved.x[i] += 0.001f * moved.nx[i];
    moved.y[i] += 0.001f * moved.ny[i];
    moved.z[i] += 0.001f * moved.nz[i];
  }
  const ModelEvaluation far = EvaluateModel(*scene_, moved, nullptr, options);
  EXPECT_GT(far.surface_outliers, moved.size() * 9 / 10);
  EXPECT_EQ(far.surface_outliers + far.surface_distance_m.count, moved.size());
}

TEST_F(ModelEvaluationTest, ChannelScalesAreFittedPerChannelNotGlobally) {
  SurfelPlyData scaled = *model_;
  for (std::size_t i = 0; i < scaled.size(); ++i) {
    scaled.radiance_r[i] *= 2.0f;
    scaled.radiance_b[i] *= 4.0f;
  }
  const ModelEvaluation e = EvaluateModel(*scene_, scaled, nullptr);
  EXPECT_LT(e.radiance.median, 1e-5);
  EXPECT_NEAR(e.radiance.channel_scale.x(), 0.5, 1e-5);
  EXPECT_NEAR(e.radiance.channel_scale.z(), 0.25, 1e-5);
  // One scale for (2, 1, 4) x truth: the pooled median ratio is 1/2 (the R ratios); then G is half its truth
  // and B twice it, so every surfel's worst channel is 100% off.
  EXPECT_NEAR(e.radiance_global.channel_scale.x(), 0.5, 1e-5);
  EXPECT_NEAR(e.radiance_global.median, 1.0, 1e-4) << e.BriefReport();
}

TEST_F(ModelEvaluationTest, NeverValidSurfelsCountByColourState) {
  SurfelPlyData model = *model_;
  std::mt19937 rng(3);
  std::size_t under = 0, over = 0;
  for (std::size_t i = 0; i < model.size(); ++i) {
    const unsigned r = rng() % 10;
    if (r == 0) model.color_state[i] = static_cast<std::uint8_t>(SurfelPlyColourState::kUnderexposed), ++under;
    if (r == 1) model.color_state[i] = static_cast<std::uint8_t>(SurfelPlyColourState::kOverexposed), ++over;
    if (r <= 1) model.radiance_r[i] = model.radiance_g[i] = model.radiance_b[i] = 0.0f;
  }
  const ModelEvaluation e = EvaluateModel(*scene_, model, seen_);
  EXPECT_EQ(e.underexposed, under);
  EXPECT_EQ(e.overexposed, over);
  EXPECT_DOUBLE_EQ(e.never_valid_fraction, static_cast<double>(under + over) / model.size());
  EXPECT_EQ(e.radiance.evaluated + e.radiance.black, model.size() - under - over);
  // The never-valid fifth leaves the rest covering the surface in colour, and all of it in geometry.
  EXPECT_GT(e.colour_completeness.completeness, 0.97);
  EXPECT_GE(e.geometry_completeness.completeness, e.colour_completeness.completeness);
  EXPECT_THAT(e.ToJson().dump(), ::testing::HasSubstr("\"never_valid_fraction\""));
}

TEST(ModelEvaluationOptions, AreChecked) {
  ModelEvaluationOptions options;
  options.max_surface_distance_m = 0.0;
  EXPECT_THAT(testing::ErrorOf([&] { options.Check(); }), ::testing::HasSubstr("max_surface_distance_m"));
  options = {};
  options.completeness_radius_m = -1.0;
  EXPECT_THAT(testing::ErrorOf([&] { options.Check(); }), ::testing::HasSubstr("completeness_radius_m"));
}

}  // namespace
}  // namespace hdrslam
