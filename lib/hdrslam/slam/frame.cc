#include "hdrslam/slam/frame.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <bit>
#include <vector>
#include <limits>

#include <opencv2/imgproc.hpp>

#include "hdrslam/geometry/pinhole.h"
#include "hdrslam/slam/hdr_colour.h"
#include "hdrslam/slam/kernels/bilateral_row_kernel.h"
#include "hdrslam/slam/kernels/unit_normals_kernel.h"
#include "hdrslam/slam/rectify.h"
#include "hdrslam/util/check_options.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/parallel.h"

namespace hdrslam {
namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

// Luminance weights of linear sRGB / Rec. 709 primaries.
inline float Luminance(const cv::Vec3f& rgb) { return 0.2126f * rgb[0] + 0.7152f * rgb[1] + 0.0722f * rgb[2]; }

// Depth in metres from the sensor's 16-bit units, with the valid range applied.
void ConvertDepth(const cv::Mat& raw, double depth_scale, const PreprocessOptions& options, cv::Mat* depth_m) {
  depth_m->create(raw.size(), CV_32F);
  const float scale = static_cast<float>(1.0 / depth_scale);
  ParallelFor(0, static_cast<std::size_t>(raw.rows), [&](std::size_t row) {
    const int y = static_cast<int>(row);
    const std::uint16_t* in = raw.ptr<std::uint16_t>(y);
    float* out = depth_m->ptr<float>(y);
    for (int x = 0; x < raw.cols; ++x) {
      const float d = static_cast<float>(in[x]) * scale;
      out[x] = (d >= options.min_depth_m && d <= options.max_depth_m) ? d : 0.0f;
    }
  }, options.num_threads);
}

// Edge-preserving smoothing of depth for vertex and normal maps; pixels without depth neither contribute nor
// receive a value.
void BilateralFilterDepth(const cv::Mat& depth, const PreprocessOptions& options, cv::Mat* filtered) {
  filtered->create(depth.size(), CV_32F);
  const int r = options.bilateral_diameter / 2;
  const float inv_2sp = 1.0f / (2.0f * options.bilateral_sigma_pixels * options.bilateral_sigma_pixels);
  const float inv_2sd = 1.0f / (2.0f * options.bilateral_sigma_depth_m * options.bilateral_sigma_depth_m);
  std::vector<float> spatial((2 * r + 1) * (2 * r + 1));
  for (int dy = -r; dy <= r; ++dy)
    for (int dx = -r; dx <= r; ++dx) spatial[(dy + r) * (2 * r + 1) + dx + r] = std::exp(-(dx * dx + dy * dy) * inv_2sp);
  const int interior_x0 = std::min(r, depth.cols), interior_x1 = std::max(interior_x0, depth.cols - r);
  // Pixels whose window leaves the image: tap by tap.
  auto border_pixel = [&](int y, int x) {
    float* out = filtered->ptr<float>(y);
    const float d0 = depth.ptr<float>(y)[x];
    if (d0 <= 0.0f) {
      out[x] = 0.0f;
      return;
    }
    float sum = 0.0f, weight_sum = 0.0f;
    for (int yy = std::max(0, y - r); yy <= std::min(depth.rows - 1, y + r); ++yy) {
      const float* in = depth.ptr<float>(yy);
      for (int xx = std::max(0, x - r); xx <= std::min(depth.cols - 1, x + r); ++xx) {
        const float d = in[xx];
        if (d <= 0.0f) continue;
        const float w = spatial[(yy - y + r) * (2 * r + 1) + xx - x + r] * internal::ExpNegative((d - d0) * (d - d0) * inv_2sd);
        sum += w * d;
        weight_sum += w;
      }
    }
    out[x] = sum / weight_sum;
  };
  // The interior rows in bands, a few per thread, each band one call of the kernel (which computes every pair's
  // range weight once); the border columns of those rows and the border rows tap by tap.
  const int interior_y0 = std::min(r, depth.rows), interior_y1 = std::max(interior_y0, depth.rows - r);
  const bool has_interior = interior_x1 > interior_x0 && interior_y1 > interior_y0;
  const int interior_rows = has_interior ? interior_y1 - interior_y0 : 0;
  const int bands = std::max(1, std::min(interior_rows / 16, 2 * ConcurrentThreadCount(options.num_threads)));
  ParallelFor(0, static_cast<std::size_t>(bands), [&](std::size_t band) {
    const int first = interior_y0 + static_cast<int>(interior_rows * band / bands);
    const int last = interior_y0 + static_cast<int>(interior_rows * (band + 1) / bands);
    if (has_interior) {
      thread_local std::vector<float> scratch;
      scratch.resize(internal::BilateralRowsScratchFloats(r, depth.cols));
      internal::BilateralRowsInterior(depth.ptr<float>(0), depth.step1(), depth.cols, r, spatial.data(), inv_2sd,
                                      first, last, scratch.data(), filtered->ptr<float>(0), filtered->step1());
      for (int y = first; y < last; ++y) {
        for (int x = 0; x < interior_x0; ++x) border_pixel(y, x);
        for (int x = interior_x1; x < depth.cols; ++x) border_pixel(y, x);
      }
    }
    // The first band also takes the rows above the interior, the last those below (all rows without one).
    auto border_row = [&](int y) {
      for (int x = 0; x < depth.cols; ++x) border_pixel(y, x);
    };
    if (!has_interior) {
      if (band == 0)
        for (int y = 0; y < depth.rows; ++y) border_row(y);
      return;
    }
    if (band == 0)
      for (int y = 0; y < interior_y0; ++y) border_row(y);
    if (band + 1 == static_cast<std::size_t>(bands))
      for (int y = interior_y1; y < depth.rows; ++y) border_row(y);
  }, options.num_threads);
}

// Vertex and normal maps of one level; normals from differences over `baseline` pixels (central, or one-sided
// beside a hole, a depth step beyond max_depth_jump (relative) or the border), oriented toward the camera.
void ComputeVertexNormal(const Intrinsics& k, float max_jump, int baseline, int threads, FrameLevel* level) {
  const cv::Mat& depth = level->depth;
  level->vertex.create(depth.size(), CV_32FC3);
  level->normal.create(depth.size(), CV_32FC3);
  ParallelFor(0, static_cast<std::size_t>(depth.rows), [&](std::size_t row) {
    const int y = static_cast<int>(row);
    const float* d = depth.ptr<float>(y);
    cv::Vec3f* v = level->vertex.ptr<cv::Vec3f>(y);
    for (int x = 0; x < depth.cols; ++x) {
      const Eigen::Vector3f p = k.Backproject(static_cast<float>(x), static_cast<float>(y), d[x]);
      v[x] = d[x] > 0.0f ? cv::Vec3f(p.x(), p.y(), p.z()) : cv::Vec3f(0, 0, 0);
    }
  }, threads);
  // Per axis the central difference over 2b pixels, or, where one neighbour is missing or across a depth jump,
  // the one-sided difference over b pixels towards the other: pixels beside a depth edge, a hole or the image
  // border keep their normal (central differences alone drop b pixels on each side of every edge, 1.1 cm at
  // 3 m for b = 2, which the surface's edges then lack). A pixel continuous on neither side has no normal.
  // Per row: the cross products of the differences (0 where there are none), then their unit normals for the
  // whole row (internal::UnitNormals).
  const int b = baseline;
  ParallelFor(0, static_cast<std::size_t>(depth.rows), [&](std::size_t row) {
    const int y = static_cast<int>(row);
    const int width = depth.cols;
    thread_local std::vector<float> scratch;
    scratch.resize(9 * static_cast<std::size_t>(width));
    float* const cx = scratch.data();
    float* const cy = cx + width;
    float* const cz = cy + width;
    float* const px = cz + width;
    float* const py = px + width;
    float* const pz = py + width;
    float* const ux = pz + width;
    float* const uy = ux + width;
    float* const uz = uy + width;
    cv::Vec3f* n = level->normal.ptr<cv::Vec3f>(y);
    const cv::Vec3f* up = y >= b ? level->vertex.ptr<cv::Vec3f>(y - b) : nullptr;
    const cv::Vec3f* mid = level->vertex.ptr<cv::Vec3f>(y);
    const cv::Vec3f* down = y + b < depth.rows ? level->vertex.ptr<cv::Vec3f>(y + b) : nullptr;
    for (int x = 0; x < width; ++x) {
      cx[x] = cy[x] = cz[x] = 0.0f;
      px[x] = mid[x][0];
      py[x] = mid[x][1];
      pz[x] = mid[x][2];
      const float z = mid[x][2];
      if (z <= 0.0f) continue;
      const float limit = max_jump * z * static_cast<float>(b);
      auto continuous = [&](const cv::Vec3f* p) { return p && (*p)[2] > 0.0f && std::abs((*p)[2] - z) <= limit; };
      // The difference along one axis from the neighbours before (a) and after (c), or false if neither is usable.
      auto difference = [&](const cv::Vec3f* a, const cv::Vec3f* c, cv::Vec3f* d) {
        const bool has_a = continuous(a), has_c = continuous(c);
        if (has_a && has_c) *d = *c - *a;
        else if (has_c) *d = *c - mid[x];
        else if (has_a) *d = mid[x] - *a;
        return has_a || has_c;
      };
      cv::Vec3f dx, dy;
      if (!difference(x >= b ? &mid[x - b] : nullptr, x + b < depth.cols ? &mid[x + b] : nullptr, &dx) ||
          !difference(up ? &up[x] : nullptr, down ? &down[x] : nullptr, &dy))
        continue;
      const cv::Vec3f cross = dy.cross(dx);
      cx[x] = cross[0];
      cy[x] = cross[1];
      cz[x] = cross[2];
    }
    internal::UnitNormals(cx, cy, cz, px, py, pz, width, ux, uy, uz);
    for (int x = 0; x < width; ++x) n[x] = cv::Vec3f(ux[x], uy[x], uz[x]);
  }, threads);
}

// Half-resolution depth: the mean of the 2x2 block's depths that agree with its first valid depth (relative
// max_jump), so that depth edges are not blurred into phantom surfaces.
void DownsampleDepth(const cv::Mat& depth, float max_jump, int threads, cv::Mat* half) {
  half->create(depth.rows / 2, depth.cols / 2, CV_32F);
  ParallelFor(0, static_cast<std::size_t>(half->rows), [&](std::size_t row) {
    const int y = static_cast<int>(row);
    const float* r0 = depth.ptr<float>(2 * y);
    const float* r1 = depth.ptr<float>(2 * y + 1);
    float* out = half->ptr<float>(y);
    for (int x = 0; x < half->cols; ++x) {
      const float block[4] = {r0[2 * x], r0[2 * x + 1], r1[2 * x], r1[2 * x + 1]};
      float first = 0.0f, sum = 0.0f;
      int count = 0;
      for (float d : block) {
        if (d <= 0.0f) continue;
        if (first == 0.0f) first = d;
        if (std::abs(d - first) > max_jump * first) continue;
        sum += d;
        ++count;
      }
      out[x] = count > 0 ? sum / count : 0.0f;
    }
  }, threads);
}

// Half-resolution log intensity: the mean of the block's valid (non-NaN) values, NaN if none.
void DownsampleIntensity(const cv::Mat& intensity, int threads, cv::Mat* half) {
  half->create(intensity.rows / 2, intensity.cols / 2, CV_32F);
  ParallelFor(0, static_cast<std::size_t>(half->rows), [&](std::size_t row) {
    const int y = static_cast<int>(row);
    const float* r0 = intensity.ptr<float>(2 * y);
    const float* r1 = intensity.ptr<float>(2 * y + 1);
    float* out = half->ptr<float>(y);
    for (int x = 0; x < half->cols; ++x) {
      const float block[4] = {r0[2 * x], r0[2 * x + 1], r1[2 * x], r1[2 * x + 1]};
      float sum = 0.0f;
      int count = 0;
      for (float v : block)
        if (!std::isnan(v)) {
          sum += v;
          ++count;
        }
      out[x] = count > 0 ? sum / count : kNaN;
    }
  }, threads);
}

// Per channel and level: the inverse variance of U(I) (Kirk and Andersen 2006): sensor noise
// sigma^2(I) = read^2 + shot * U(I)/U(max) * 255 levels^2, propagated through the slope of U.
std::array<std::array<float, 256>, 3> InverseVarianceLut(const InverseResponse& crf, const PreprocessOptions& options) {
  std::array<std::array<float, 256>, 3> lut{};
  for (int c = 0; c < 3; ++c) {
    const double top = std::max(crf(c, crf.valid_max()), 1e-12);
    for (int level = 0; level < 256; ++level) {
      if (!crf.IsValidLevel(level)) continue;
      const int lo = std::max(level - 1, 0), hi = std::min(level + 1, 255);
      const double slope = std::max((crf(c, hi) - crf(c, lo)) / (hi - lo), 1e-6 * top);
      const double sigma2 = options.read_noise_levels * options.read_noise_levels +
                            options.shot_noise_levels * crf(c, level) / top * 255.0;
      lut[c][level] = static_cast<float>(1.0 / (slope * slope * sigma2));
    }
  }
  return lut;
}

}  // namespace

bool PreprocessOptions::Check() const {
  HDRSLAM_CHECK_OPTION_GT(PreprocessOptions, min_depth_m, 0);
  HDRSLAM_CHECK_OPTION_GT(PreprocessOptions, max_depth_m, min_depth_m);
  HDRSLAM_CHECK_OPTION_IN(PreprocessOptions, bilateral_diameter, 1, 15);
  HDRSLAM_CHECK_OPTION_GT(PreprocessOptions, bilateral_sigma_depth_m, 0);
  HDRSLAM_CHECK_OPTION_GT(PreprocessOptions, bilateral_sigma_pixels, 0);
  HDRSLAM_CHECK_OPTION_GT(PreprocessOptions, max_depth_jump, 0);
  HDRSLAM_CHECK_OPTION_IN(PreprocessOptions, normal_baseline_px, 1, 8);
  HDRSLAM_CHECK_OPTION_GE(PreprocessOptions, read_noise_levels, 0);
  HDRSLAM_CHECK_OPTION_GE(PreprocessOptions, shot_noise_levels, 0);
  HDRSLAM_CHECK(read_noise_levels + shot_noise_levels > 0,
                "PreprocessOptions.read_noise_levels = {} and shot_noise_levels = {} must not both be 0",
                read_noise_levels, shot_noise_levels);
  return true;
}

void Preprocessor::CheckInputs(const CameraInfo& camera, const VignettingMap& vignetting,
                               const PreprocessOptions& options) {
  camera.Check();
  options.Check();
  HDRSLAM_CHECK(vignetting.empty() || (vignetting.width() == camera.width && vignetting.height() == camera.height),
                "the vignetting map is {}x{} but the camera is {}x{}", vignetting.width(), vignetting.height(),
                camera.width, camera.height);
  HDRSLAM_CHECK(camera.width % 4 == 0 && camera.height % 4 == 0,
                "the image size {}x{} must be divisible by 4 (a {}-level pyramid)", camera.width, camera.height,
                kPyramidLevels);
}

Preprocessor::Preprocessor(const CameraInfo& camera, const InverseResponse& crf, const VignettingMap& vignetting,
                           const PreprocessOptions& options)
    : camera_(camera), crf_(crf), options_(options) {
  CheckInputs(camera_, vignetting, options_);
  intrinsics_ = {camera.width, camera.height, static_cast<float>(camera.fx), static_cast<float>(camera.fy),
                 static_cast<float>(camera.cx), static_cast<float>(camera.cy)};
  const PinholeCamera pinhole(camera.fx, camera.fy, camera.cx, camera.cy, camera.distortion);
  if (pinhole.has_distortion()) {
    // For each undistorted pixel, the raw pixel it comes from.
    undistort_x_.create(camera.height, camera.width, CV_32F);
    undistort_y_.create(camera.height, camera.width, CV_32F);
    for (int y = 0; y < camera.height; ++y)
      for (int x = 0; x < camera.width; ++x) {
        const Eigen::Vector2d raw = pinhole.Project(Eigen::Vector3d((x - camera.cx) / camera.fx,
                                                                    (y - camera.cy) / camera.fy, 1.0));
        undistort_x_.at<float>(y, x) = static_cast<float>(raw.x());
        undistort_y_.at<float>(y, x) = static_cast<float>(raw.y());
      }
  }
  if (!vignetting.empty()) {
    // Vignetting is a property of raw pixels: carried into undistorted geometry once.
    cv::Mat factors = vignetting.factors();
    if (!undistort_x_.empty())
      cv::remap(factors, factors, undistort_x_, undistort_y_, cv::INTER_LINEAR, cv::BORDER_REPLICATE);
    vignetting_ = VignettingMap(factors);
  }
  weight_lut_ = InverseVarianceLut(crf_, options_);
  // The reference weight: a mid-grey green level at 1 ms, gain 1, no vignetting, is confidence 1.
  const int mid = (crf_.valid_min() + crf_.valid_max()) / 2;
  weight_reference_ = weight_lut_[1][mid];
}

Frame Preprocessor::Process(const RgbdInput& input) const {
  HDRSLAM_CHECK(!input.rgb.empty() && input.rgb.type() == CV_8UC3,
                "frame {}: the colour image must be 8-bit RGB", input.index);
  HDRSLAM_CHECK(input.rgb.cols == camera_.width && input.rgb.rows == camera_.height,
                "frame {}: the colour image is {}x{} but the camera is {}x{}", input.index, input.rgb.cols,
                input.rgb.rows, camera_.width, camera_.height);
  HDRSLAM_CHECK(!input.depth.empty() && input.depth.type() == CV_16U,
                "frame {}: the depth image must be 16-bit", input.index);
  HDRSLAM_CHECK(input.depth.size() == input.rgb.size(), "frame {}: the depth image is {}x{} but the colour image is {}x{}",
                input.index, input.depth.cols, input.depth.rows, input.rgb.cols, input.rgb.rows);
  HDRSLAM_CHECK(input.depth_scale > 0, "frame {}: depth scale must be > 0", input.index);
  HDRSLAM_CHECK(!input.exposure_ms || (std::isfinite(*input.exposure_ms) && *input.exposure_ms > 0),
                "frame {}: exposure must be > 0 ms", input.index);

  Frame frame;
  frame.index = input.index;
  frame.timestamp = input.timestamp;
  frame.exposure_known = input.exposure_ms.has_value();
  frame.exposure_ms = input.exposure_ms.value_or(1.0);
  frame.gain = input.gain;

  // Undistortion by nearest neighbour keeps raw 8-bit levels (the colour state is decided on them) and depth
  // values unmixed across edges.
  cv::Mat raw_depth = input.depth;
  if (undistort_x_.empty()) {
    frame.rgb = input.rgb.clone();
  } else {
    cv::remap(input.rgb, frame.rgb, undistort_x_, undistort_y_, cv::INTER_NEAREST, cv::BORDER_CONSTANT);
    cv::remap(input.depth, raw_depth, undistort_x_, undistort_y_, cv::INTER_NEAREST, cv::BORDER_CONSTANT);
  }

  // Eq. (2) and the colour state; the LDR baseline keeps the raw levels, all valid.
  if (options_.rectify) {
    RectifiedFrame rectified = RectifyFrame(frame.rgb, frame.exposure_ms, frame.gain, crf_, vignetting_);
    frame.radiance = std::move(rectified.radiance);
    frame.state = std::move(rectified.state);
  } else {
    frame.rgb.convertTo(frame.radiance, CV_32FC3);
    frame.state = cv::Mat(frame.rgb.size(), CV_8U, cv::Scalar(static_cast<int>(ColourState::kValid)));
  }

  // Radiometric confidence: the inverse variance of L = U(I) / (t gain V), relative to weight_reference_.
  frame.colour_weight.create(frame.rgb.size(), CV_32F);
  const float exposure_gain = static_cast<float>(frame.exposure_ms * frame.gain);
  FrameLevel& level0 = frame.levels[0];
  level0.intensity.create(frame.rgb.size(), CV_32F);
  ParallelFor(0, static_cast<std::size_t>(frame.rgb.rows), [&](std::size_t row) {
    const int y = static_cast<int>(row);
    const cv::Vec3b* rgb = frame.rgb.ptr<cv::Vec3b>(y);
    const std::uint8_t* state = frame.state.ptr<std::uint8_t>(y);
    const cv::Vec3f* radiance = frame.radiance.ptr<cv::Vec3f>(y);
    const cv::Vec3f* v = vignetting_.empty() ? nullptr : vignetting_.factors().ptr<cv::Vec3f>(y);
    float* weight = frame.colour_weight.ptr<float>(y);
    float* intensity = level0.intensity.ptr<float>(y);
    for (int x = 0; x < frame.rgb.cols; ++x) {
      if (state[x] != static_cast<std::uint8_t>(ColourState::kValid)) {
        weight[x] = 0.0f;
        intensity[x] = kNaN;
        continue;
      }
      if (!options_.rectify) {
        weight[x] = 1.0f;
        const float luminance = Luminance(radiance[x]);
        intensity[x] = luminance > 0.0f ? std::log2(luminance) : kNaN;
        continue;
      }
      float w = std::numeric_limits<float>::max();
      for (int c = 0; c < 3; ++c) {
        const float scale = exposure_gain * (v ? v[x][c] : 1.0f);
        w = std::min(w, weight_lut_[c][rgb[x][c]] * scale * scale);
      }
      weight[x] = w / weight_reference_;
      const float luminance = Luminance(radiance[x]);
      intensity[x] = luminance > 0.0f ? std::log2(luminance) : kNaN;
    }
  }, options_.num_threads);

  // Depth, filtered, and the geometric pyramid.
  cv::Mat depth_m;
  ConvertDepth(raw_depth, input.depth_scale, options_, &depth_m);
  level0.intrinsics = intrinsics_;
  BilateralFilterDepth(depth_m, options_, &level0.depth);
  ComputeVertexNormal(level0.intrinsics, options_.max_depth_jump, options_.normal_baseline_px, options_.num_threads,
                      &level0);
  for (int l = 1; l < kPyramidLevels; ++l) {
    FrameLevel& fine = frame.levels[l - 1];
    FrameLevel& coarse = frame.levels[l];
    coarse.intrinsics = fine.intrinsics.Downsampled();
    DownsampleDepth(fine.depth, options_.max_depth_jump, options_.num_threads, &coarse.depth);
    DownsampleIntensity(fine.intensity, options_.num_threads, &coarse.intensity);
    ComputeVertexNormal(coarse.intrinsics, options_.max_depth_jump, 1, options_.num_threads, &coarse);
  }
  return frame;
}

}  // namespace hdrslam
