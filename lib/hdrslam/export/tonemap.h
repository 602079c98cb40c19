// Tonemapping of linear HDR radiance (map scale) to 8-bit sRGB for viewers that take LDR colour: a plain
// exposure, Reinhard et al.'s global photographic operator (2002), and Durand & Dorsey's local operator (2002,
// bilateral base/detail decomposition of log luminance). Both PLY colours and PNG previews go through here.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

namespace hdrslam {

enum class TonemapOperator {
  kExposure,  // radiance x scale, clipped, sRGB: the percentile luminance is white (the surfel PLY's preview)
  kReinhard,  // global: L_d = L_s (1 + L_s / L_white^2) / (1 + L_s), L_s = key L / (log-average L)
  kLocal,     // Durand-Dorsey: the bilateral base layer of log10 L compressed, the detail layer kept
};
const char* ToString(TonemapOperator op);
TonemapOperator TonemapOperatorFromString(const std::string& name);  // "exposure", "reinhard", "local"; throws

struct TonemapOptions {
  TonemapOperator op = TonemapOperator::kExposure;
  // Exposure: this percentile (nearest rank) of the valid luminance maps to 1 (white). Reinhard: it is L_white.
  // Local: the base layer's range is taken between the (100 - p)th and the pth percentile.
  double percentile = 99.0;       // (0, 100]
  double exposure_stops = 0.0;    // extra gain 2^stops after the automatic scale (all operators), EV
  double reinhard_key = 0.18;     // Reinhard's key a: the log-average luminance maps to this, (0, 1]
  double local_contrast = 20.0;   // local: the base layer is compressed to this ratio (brightest / darkest), > 1
  double local_sigma_px = 8.0;    // local: bilateral spatial sigma, pixels (> 0)
  double local_sigma_log10 = 0.4; // local: bilateral range sigma, log10 luminance units (> 0)
  bool Check() const;             // throws hdrslam::Error naming the field
};

// A global operator fixed by the luminance statistics of a model or an image: maps one linear colour to sRGB.
class GlobalTonemap {
 public:
  // `luminance`: Rec. 709 luminance of the valid colours (reordered). op must be kExposure or kReinhard.
  GlobalTonemap(std::vector<double>& luminance, const TonemapOptions& options);
  cv::Vec3b operator()(const Eigen::Vector3f& radiance) const;
  double scale() const { return scale_; }  // radiance x scale = the operator's input L_s
  std::string Describe() const;            // for PLY comments and logs

 private:
  TonemapOperator op_;
  double scale_ = 1.0;
  double white_ = 1.0;  // Reinhard's L_white in L_s units
};

// `radiance` CV_32FC3 (linear RGB), `valid` CV_8U (non-zero where the radiance is a measurement). Returns
// CV_8UC3 RGB sRGB; pixels not valid are black.
cv::Mat TonemapImage(const cv::Mat& radiance, const cv::Mat& valid, const TonemapOptions& options);

}  // namespace hdrslam
