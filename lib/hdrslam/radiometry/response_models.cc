#include "hdrslam/radiometry/response_models.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "hdrslam/util/enum_names.h"
#include "hdrslam/util/error.h"

namespace hdrslam {

constexpr EnumName<ResponseShape> kResponseShapeNames[] = {
    {ResponseShape::kSCurve, "s-curve"}, {ResponseShape::kGammaKnee, "gamma-knee"},
    {ResponseShape::kCompressive, "compressive"}, {ResponseShape::kSrgb, "srgb"}, {ResponseShape::kLinear, "linear"},
    {ResponseShape::kFilm, "film"}};

const char* ToString(ResponseShape shape) { return ToName(shape, kResponseShapeNames); }

ResponseShape ResponseShapeFromString(const std::string& name) {
  return FromName(name, kResponseShapeNames, "response shape", {"expected ", ", "});
}

double ResponseCurve::Forward(double x) const {
  x = std::max(0.0, x / a);
  switch (shape) {
    case ResponseShape::kSCurve:
      return x <= 0.0 ? 0.0 : 1.0 / (1.0 + std::pow(x, -b));
    case ResponseShape::kGammaKnee: {
      const double g = std::pow(x, 1.0 / b);
      if (g <= knee) return g;
      // Above the knee the slope is 1/c at first and the curve approaches 1 asymptotically.
      return knee + (1.0 - knee) * (1.0 - std::exp(-(g - knee) / ((1.0 - knee) * c)));
    }
    case ResponseShape::kCompressive:
      return std::min(1.0, std::log1p(b * x) / std::log1p(b * c));
    case ResponseShape::kSrgb:
      x = std::min(x, 1.0);
      return x <= 0.0031308 ? 12.92 * x : 1.055 * std::pow(x, 1.0 / 2.4) - 0.055;
    case ResponseShape::kLinear:
      return std::min(x, 1.0);
    case ResponseShape::kFilm:
      return x <= 0.0 ? 0.0 : std::pow(1.0 + std::pow(x, -b), -c);
  }
  return 0.0;
}

double ResponseCurve::Inverse(double y) const {
  constexpr double kInf = std::numeric_limits<double>::infinity();
  y = std::clamp(y, 0.0, 1.0);
  double x = 0.0;
  switch (shape) {
    case ResponseShape::kSCurve:
      if (y <= 0.0) return 0.0;
      if (y >= 1.0) return kInf;
      x = std::pow(y / (1.0 - y), 1.0 / b);
      break;
    case ResponseShape::kGammaKnee: {
      double g = y;
      if (y > knee) {
        const double t = 1.0 - (y - knee) / (1.0 - knee);
        if (t <= 0.0) return kInf;
        g = knee - (1.0 - knee) * c * std::log(t);
      }
      x = std::pow(g, b);
      break;
    }
    case ResponseShape::kCompressive:
      x = std::expm1(y * std::log1p(b * c)) / b;
      break;
    case ResponseShape::kSrgb:
      x = y <= 0.04045 ? y / 12.92 : std::pow((y + 0.055) / 1.055, 2.4);
      break;
    case ResponseShape::kLinear:
      x = y;
      break;
    case ResponseShape::kFilm:
      if (y <= 0.0) return 0.0;
      if (y >= 1.0) return kInf;
      x = std::pow(std::pow(y, -1.0 / c) - 1.0, -1.0 / b);
      break;
  }
  return x * a;
}

InverseResponse CameraResponseModel::ToInverseResponse(int valid_min, int valid_max) const {
  InverseResponse::Table table{};
  for (int c = 0; c < 3; ++c) {
    double top = channels[c].Inverse(valid_max / 255.0);
    for (int i = 0; i < InverseResponse::kLevels; ++i) {
      double v = channels[c].Inverse(i / 255.0);
      if (!std::isfinite(v)) v = i > 0 ? std::max(table[c][i - 1], top) : top;
      table[c][i] = v;
    }
    for (int i = 1; i < InverseResponse::kLevels; ++i) table[c][i] = std::max(table[c][i], table[c][i - 1]);
  }
  return InverseResponse(table, valid_min, valid_max).Normalized();
}

CameraResponseModel BuiltinResponseModel(const std::string& name) {
  const ResponseShape shape = ResponseShapeFromString(name);
  CameraResponseModel model;
  // Per-channel variation of a few percent, as measured on real sensors (cf. the paper's Fig. 2).
  const std::array<double, 3> spread = {1.03, 1.0, 0.96};
  for (int ch = 0; ch < 3; ++ch) {
    ResponseCurve& curve = model.channels[ch];
    curve.shape = shape;
    switch (shape) {
      case ResponseShape::kSCurve: curve.a = 1.0; curve.b = 1.6 * spread[ch]; break;
      case ResponseShape::kGammaKnee: curve.a = 4.0; curve.b = 2.2 * spread[ch]; curve.knee = 0.75; curve.c = 3.0; break;
      case ResponseShape::kCompressive: curve.a = 1.0; curve.b = 60.0 * spread[ch]; curve.c = 8.0; break;
      case ResponseShape::kSrgb: curve.a = 4.0 * spread[ch]; break;
      case ResponseShape::kLinear: curve.a = 4.0 * spread[ch]; break;
      case ResponseShape::kFilm: curve.a = 1.0; curve.b = 1.6 * spread[ch]; curve.c = 1.5; break;
    }
  }
  return model;
}

}  // namespace hdrslam
