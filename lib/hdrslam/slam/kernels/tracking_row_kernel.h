// Internal to slam/: the row kernel of frame-to-model tracking (tracking.cc), one row's ICP and photometric
// terms and their normal equations, compiled for the baseline target, for AVX2 + FMA and for AVX-512 + FMA and
// chosen at run time. The FMA instances contract into FMA, so they differ from the baseline in the last bits
// (and agree with each other bit for bit); the tracking tests check the one this CPU runs.
#pragma once

#include <vector>

#include <Eigen/Core>

#include "hdrslam/util/cpu_features.h"

namespace hdrslam::internal {

// The sums of one row (or of the whole image): the upper triangle of A = sum w J^T J, b = sum w J^T r, and the
// statistics the failure checks and the robust scale need.
struct NormalEquations {
  double ata[21] = {};
  double atb[6] = {};
  double icp_squared_m2 = 0.0;
  double photometric_squared = 0.0;
  int icp_inliers = 0;
  int photometric_inliers = 0;
  int depth_pixels = 0;

  void operator+=(const NormalEquations& other) {
    for (int k = 0; k < 21; ++k) ata[k] += other.ata[k];
    for (int i = 0; i < 6; ++i) atb[i] += other.atb[i];
    icp_squared_m2 += other.icp_squared_m2;
    photometric_squared += other.photometric_squared;
    icp_inliers += other.icp_inliers;
    photometric_inliers += other.photometric_inliers;
    depth_pixels += other.depth_pixels;
  }
  Eigen::Matrix<double, 6, 6> A() const {
    Eigen::Matrix<double, 6, 6> a;
    int k = 0;
    for (int i = 0; i < 6; ++i)
      for (int j = i; j < 6; ++j) a(i, j) = a(j, i) = ata[k++];
    return a;
  }
  Eigen::Matrix<double, 6, 1> b() const { return Eigen::Map<const Eigen::Matrix<double, 6, 1>>(atb); }
};

// A row's per-pixel terms, structure of arrays: weight, J (6) and residual for ICP then for photometry, each
// `padded` floats (at least the row width rounded up to kLanes).
constexpr int kLanes = 8;
struct RowTerms {
  std::vector<float> storage;
  int padded = 0;
  void Resize(int width) {
    padded = (width + kLanes - 1) / kLanes * kLanes;
    storage.assign(static_cast<std::size_t>(16 * padded), 0.0f);
  }
  // Term k of ICP at storage + k * padded (0 w, 1-6 J, 7 r), of photometry at storage + (8 + k) * padded.
};

// What the row kernel reads, as plain floats and pointers only (no Eigen fixed-size types), so that the kernel
// can be compiled for AVX2 by a function attribute without disagreeing with other TUs about Eigen's alignment.
struct RowInput {
  const float* px;  // frame vertices and normals, one array per coordinate
  const float* py;
  const float* pz;
  const float* nx;
  const float* ny;
  const float* nz;
  const float* intensity;  // smoothed frame intensity; null: geometry only
  int width;               // frame level width (pixels per row)
  const float* predicted_vertex;  // CV_32FC3 maps of the prediction level; `step` floats per row
  const float* predicted_normal;
  int vertex_step, normal_step;
  const float* photometric;  // CV_32FC3 (I, dI/du, dI/dv), `photometric_step` floats per row
  int photometric_step;
  int predicted_width, predicted_height;
  float fx, fy, cx, cy;
  float r[9];  // row-major prediction_from_frame rotation
  float t[3];
  float max_distance2_m2, min_normal_cos, max_photometric_residual, icp_weight2, huber;
};

// The normal equations of row y, into *sums (zeroed by the caller), with *terms as scratch (Resize'd to at least
// in.width). TrackingRow runs the AVX-512 instance where the build has it and the CPU has AVX-512 (F, VL, BW,
// DQ: KernelIsaAvailable(KernelIsa::kAvx512), util/cpu_features.h), else the AVX2 + FMA one where the CPU has
// AVX2 and FMA, else the baseline one.
void TrackingRow(const RowInput& in, int y, RowTerms* terms, NormalEquations* sums);
void TrackingRowBaseline(const RowInput& in, int y, RowTerms* terms, NormalEquations* sums);
#if HDRSLAM_X86_KERNELS
void TrackingRowAvx2Fma(const RowInput& in, int y, RowTerms* terms, NormalEquations* sums);
void TrackingRowAvx512(const RowInput& in, int y, RowTerms* terms, NormalEquations* sums);
#endif

}  // namespace hdrslam::internal
