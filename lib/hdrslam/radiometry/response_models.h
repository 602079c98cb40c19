// Analytic camera response curves with closed-form inverses: the ground truth of synthetic stacks,
// the simulator's built-in cameras, and the CRF benchmark. y = f(x), x = exposure (t * V * L, relative
// units, x = 1 is a mid-bright exposure), y in [0, 1] (times 255 = the 8-bit level before quantisation).
#pragma once

#include <array>
#include <string>

#include "hdrslam/radiometry/response.h"

namespace hdrslam {

enum class ResponseShape {
  kSCurve,       // film-like toe and shoulder: y = 1 / (1 + (x / a)^-b)            (a: mid exposure, b: contrast)
  kGammaKnee,    // gamma with a knee: g = (x / a)^(1/b); above knee k the slope drops by c
  kCompressive,  // strongly compressive (log-like): y = log(1 + b x / a) / log(1 + b * c)
  kSrgb,         // the sRGB transfer curve on x / a, clipped at 1
  kLinear,       // y = x / a, clipped at 1
  // Film with toe and shoulder of their own steepness (a Richards curve): y = (1 + (x / a)^-b)^-c. The shoulder
  // approaches 1 as 1 - c (x / a)^-b, the toe rises as (x / a)^(b c); c = 1 is kSCurve.
  kFilm,
};

const char* ToString(ResponseShape shape);
ResponseShape ResponseShapeFromString(const std::string& name);  // throws hdrslam::Error listing the names

struct ResponseCurve {
  ResponseShape shape = ResponseShape::kSrgb;
  double a = 1.0;  // exposure scale
  double b = 1.0;  // contrast / gamma / compression
  double c = 1.0;  // knee slope ratio (kGammaKnee), range (kCompressive) or toe/shoulder asymmetry (kFilm)
  double knee = 0.8;  // knee position in y (kGammaKnee)

  double Forward(double x) const;  // x >= 0 -> y in [0, 1]
  double Inverse(double y) const;  // y in [0, 1) -> x >= 0 (monotone; +inf at the top for unbounded curves)
};

// Three channels (R, G, B), each its own curve.
struct CameraResponseModel {
  std::array<ResponseCurve, 3> channels;

  // The continuous inverse response sampled at the integer levels: U_c(I) = Inverse(I / 255), with levels
  // whose inverse is infinite clamped to the top, normalised to 1 at `valid_max`.
  InverseResponse ToInverseResponse(int valid_min = 1, int valid_max = 254) const;
};

// Built-in realistic models (every shape name: "s-curve", "gamma-knee", "compressive", "srgb", "linear",
// "film"), channels slightly different.
CameraResponseModel BuiltinResponseModel(const std::string& name);

}  // namespace hdrslam
