// The paper's map-aware exposure rule (section 5, eq. 6): every pixel of the predicted saturation map S (eq. 5)
// votes to shorten (an always-overexposed surfel, s > 0) or lengthen (always underexposed, s < 0) the exposure,
// weighted by omega(s) = exp(1 / d(s, t)) exp(-gamma^2 / (2 sigma^2)); the sign of the sum decides. The paper
// leaves d open: d = 1 + |log2(|s| / t)| is the change asked for in stops (so exp(1/d) lies in (1, e]), gamma
// the pixel's distance from the image centre over the half diagonal. Surfels overexposed at the shortest allowed
// exposure (s <= min_exposure_ms) or underexposed at the longest (|s| >= max_exposure_ms) do not vote: no step
// within the hard limits can make them valid.
#pragma once

#include <string>

#include <opencv2/core.hpp>

namespace hdrslam {

struct MapExposureOptions {
  double sigma = 0.5;              // width of the centre weighting, in units of the half diagonal
  double step = 1.25;              // the exposure is multiplied or divided by this per frame (smooth changes)
  double keep_fraction = 0.05;     // |sum of signed weights| below this share of the sum of weights: keep
  double min_exposure_ms = 0.05;   // hard limits; the upper one bounds motion blur
  double max_exposure_ms = 33.0;
  bool Check() const;  // throws hdrslam::Error naming the field
};

enum class ExposureDecision { kDecrease = -1, kKeep = 0, kIncrease = 1 };
const char* ToString(ExposureDecision decision);

struct MapExposureResult {
  ExposureDecision decision = ExposureDecision::kKeep;
  double next_exposure_ms = 0.0;  // within the limits
  double signed_sum = 0.0;        // sum of +omega (under) and -omega (over)
  double weight_sum = 0.0;        // sum of omega
  int saturated_pixels = 0;       // non-zero pixels of S
  std::string BriefReport() const;
};

// Eq. (6) for one pixel with saturation s != 0, at exposure t_ms and normalised radius gamma (unsigned).
double MapExposureWeight(double saturation, double exposure_ms, double gamma, double sigma);

// `saturation` CV_32F (eq. 5: +shortest exposure in ms where always overexposed, -longest where always
// underexposed, 0 elsewhere), `current_exposure_ms` the exposure the camera used for the latest frame.
MapExposureResult ChooseNextExposure(const cv::Mat& saturation, double current_exposure_ms,
                                     const MapExposureOptions& options = {});

// The map-aware controller (section 5) as a camera drives it: it keeps its own request and steps it by
// options.step on each decision of eq. (6), while the decision itself is taken at the exposure the camera
// actually used. A camera with coarse settings (a bracketed camera's nearest bracket, a real camera's quantised
// shutter) is thus still moved by small steps: the request walks until the camera's setting changes.
class MapExposureController {
 public:
  MapExposureController(double initial_request_ms, const MapExposureOptions& options);
  // The constructor's checks alone; throws hdrslam::Error with its message.
  static void CheckInputs(double initial_request_ms, const MapExposureOptions& options);
  double request_ms() const { return request_ms_; }
  // Eq. (6) on the prediction at the latest frame, seen with `used_exposure_ms`; updates and returns the request
  // (result.next_exposure_ms).
  MapExposureResult Update(const cv::Mat& saturation, double used_exposure_ms);

 private:
  MapExposureOptions options_;
  double request_ms_;
};

}  // namespace hdrslam
