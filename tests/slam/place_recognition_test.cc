// Randomised ferns: a view and the same view seen again (other noise, 4x the exposure) agree on most ferns; views
// 60 degrees or more away agree on fewer than half; the query returns the same view first. Invalid pixels never pass
// a test; codes are deterministic.
#include "hdrslam/slam/place_recognition.h"

#include <cmath>

#include <gtest/gtest.h>

#include "support/test_support.h"

#include "hdrslam/capture/sources.h"
#include "hdrslam/capture/virtual_shot_input.h"
#include "hdrslam/sim/virtual_camera.h"

namespace hdrslam {
namespace {

TEST(FernDatabase, FindsTheSameViewAcrossAnExposureChange) {
  SyntheticSourceOptions options;
  options.camera.camera = testing::ScaledCamera(320, 240);
  options.path.kind = PathKind::kOrbit;
  options.path.angular_speed_deg_s = 20.0;
  options.path.duration_s = 6.0;
  options.path.seed = 3;
  options.camera.seed = 3;
  options.scene_options.cache_texel_m = 0.02;
  const auto camera = MakeVirtualCamera(options);
  const Preprocessor preprocessor(camera->options().camera, camera->response().ToInverseResponse(),
                                  camera->vignetting());
  const auto frame_at = [&](double t, double exposure_ms) {
    return preprocessor.Process(RgbdInputFromShot(camera->Capture(camera->path().start_time() + t, exposure_ms), 0,
                                                  camera->options().camera));
  };
  PlaceRecognitionOptions place;
  place.min_similarity = 0.0;
  place.max_candidates = 10;
  FernDatabase ferns(place);
  // Keyframes every 1.5 s: 30 degrees of orbit apart.
  for (int k = 0; k < 4; ++k) ferns.Add(ferns.Encode(frame_at(1.5 * k, 8.0)), k);
  const std::vector<PlaceCandidate> found = ferns.Query(ferns.Encode(frame_at(1.5 * 2 + 0.02, 32.0)));
  ASSERT_EQ(found.size(), 4u);
  EXPECT_EQ(found[0].id, 2);
  EXPECT_GT(found[0].similarity, 0.6);
  // Views 60 and 90 degrees of orbit away agree on fewer than half the ferns (the neighbour 30 degrees away still
  // sees most of what the query sees: the orbit looks at one point).
  for (const PlaceCandidate& candidate : found) {
    if (candidate.id > 1) continue;
    EXPECT_LT(candidate.similarity, 0.5) << candidate.id;
  }
  // The allowed filter and the threshold.
  const auto older = ferns.Query(ferns.Encode(frame_at(3.02, 32.0)), [](int id) { return id < 2; });
  ASSERT_FALSE(older.empty());
  EXPECT_LT(older[0].id, 2);
  place.min_similarity = 0.99;
  FernDatabase strict(place);
  strict.Add(strict.Encode(frame_at(0.0, 8.0)), 0);
  EXPECT_TRUE(strict.Query(strict.Encode(frame_at(3.0, 8.0))).empty());
}

TEST(FernDatabase, InvalidPixelsFailEveryTestAndCodesAreDeterministic) {
  PlaceRecognitionOptions place;
  const FernDatabase a(place), b(place);
  const cv::Mat empty(place.height, place.width, CV_32FC4, cv::Scalar::all(NAN));
  for (const std::uint8_t code : a.EncodeImage(empty)) EXPECT_EQ(code, 0);
  cv::Mat image(place.height, place.width, CV_32FC4);
  cv::randu(image, cv::Scalar(0.3, -2, -2, -2), cv::Scalar(4, 2, 2, 2));
  EXPECT_EQ(a.EncodeImage(image), b.EncodeImage(image));
  EXPECT_THROW(a.EncodeImage(cv::Mat(10, 10, CV_32FC4)), std::exception);
  PlaceRecognitionOptions bad;
  bad.num_ferns = 0;
  EXPECT_THROW(FernDatabase{bad}, std::exception);
}

}  // namespace
}  // namespace hdrslam
