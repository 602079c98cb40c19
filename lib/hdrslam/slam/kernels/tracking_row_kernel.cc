// Tracking's row kernel (tracking_row_kernel.h). Written with selects, not branches, so that GCC vectorises it;
// compiled with -fno-trapping-math (SELECTS in lib/CMakeLists.txt), which lets GCC if-convert them.
#include "hdrslam/slam/kernels/tracking_row_kernel.h"

#include <cstddef>

namespace hdrslam::internal {
namespace {

// sum w [J r]^T [J r] (upper triangle of the 7x7: 21 entries of A, 6 of b, w r^2) and sum r^2 over `padded`
// entries, kLanes independent float partial sums per entry (a vector register each: no reassociation needed).
HDRSLAM_ALWAYS_INLINE void AddProducts(const float* const* terms, int padded, float (&acc)[28][kLanes],
                                       float (&squared)[kLanes]) {
  const float* w = terms[0];
  for (int x = 0; x < padded; x += kLanes) {
    // A group of lanes without a term (holes, the border, pixels the gates reject) adds exactly nothing: its
    // products are +0 and no partial sum is ever -0, so skipping it leaves every bit as it was.
    bool any = false;
    for (int l = 0; l < kLanes; ++l) any |= w[x + l] != 0.0f;
    if (!any) continue;
    for (int l = 0; l < kLanes; ++l) {
      float jr[7];
#pragma GCC unroll 7
      for (int i = 0; i < 7; ++i) jr[i] = terms[i + 1][x + l];
      const float weight = w[x + l];
      int entry = 0;
#pragma GCC unroll 7
      for (int i = 0; i < 7; ++i) {
        const float wi = weight * jr[i];
#pragma GCC unroll 7
        for (int j = i; j < 7; ++j) acc[entry++][l] += wi * jr[j];
      }
      squared[l] += jr[6] * jr[6];
    }
  }
}

// One row: the per-pixel terms without branches (masks and selects, so that the loop vectorises with gathers
// for the prediction lookups), then their products summed in float per lane, then lanes and entries into the
// row's double sums. Masked-out pixels get weight, J and r exactly 0 (selected, never multiplied: their values
// may be NaN or inf).
template <bool kPhotometric>
HDRSLAM_ALWAYS_INLINE void RowKernel(const RowInput& in, int y, RowTerms* terms, NormalEquations* sums) {
  const int width = in.width;
  const float* px = in.px + static_cast<std::size_t>(y) * width;
  const float* py = in.py + static_cast<std::size_t>(y) * width;
  const float* pz = in.pz + static_cast<std::size_t>(y) * width;
  const float* nx = in.nx + static_cast<std::size_t>(y) * width;
  const float* ny = in.ny + static_cast<std::size_t>(y) * width;
  const float* nz = in.nz + static_cast<std::size_t>(y) * width;
  const float* intensity = kPhotometric ? in.intensity + static_cast<std::size_t>(y) * width : nullptr;
  // No calls in here: GCC does not inline functions of another target (tune) into the AVX2 instance.
  float* const base = terms->storage.data();
  const std::size_t stride = static_cast<std::size_t>(terms->padded);
  float* __restrict iw = base + 0 * stride;
  float* __restrict i1 = base + 1 * stride;
  float* __restrict i2 = base + 2 * stride;
  float* __restrict i3 = base + 3 * stride;
  float* __restrict i4 = base + 4 * stride;
  float* __restrict i5 = base + 5 * stride;
  float* __restrict i6 = base + 6 * stride;
  float* __restrict ir = base + 7 * stride;
  float* __restrict gw = base + 8 * stride;
  float* __restrict g1 = base + 9 * stride;
  float* __restrict g2 = base + 10 * stride;
  float* __restrict g3 = base + 11 * stride;
  float* __restrict g4 = base + 12 * stride;
  float* __restrict g5 = base + 13 * stride;
  float* __restrict g6 = base + 14 * stride;
  float* __restrict gr = base + 15 * stride;
  const float* __restrict pv = in.predicted_vertex;
  const float* __restrict pn = in.predicted_normal;
  const float* __restrict ph = in.photometric;
  const int vertex_step = in.vertex_step, normal_step = in.normal_step, photometric_step = in.photometric_step;
  const float r0 = in.r[0], r1 = in.r[1], r2 = in.r[2], r3 = in.r[3], r4 = in.r[4], r5 = in.r[5], r6 = in.r[6],
              r7 = in.r[7], r8 = in.r[8], t0 = in.t[0], t1 = in.t[1], t2 = in.t[2];
  const float fx = in.fx, fy = in.fy, cx = in.cx, cy = in.cy;
  // Intrinsics::Contains, and the bilinear footprint inside the image (floor(u) >= 0 and floor(u) + 1 < width).
  const float u_max = static_cast<float>(in.predicted_width) - 0.5f;
  const float v_max = static_cast<float>(in.predicted_height) - 0.5f;
  const float u_max_bilinear = static_cast<float>(in.predicted_width - 1);
  const float v_max_bilinear = static_cast<float>(in.predicted_height - 1);
  const float max_distance2 = in.max_distance2_m2, min_normal_cos = in.min_normal_cos;
  const float max_residual = in.max_photometric_residual, icp_weight2 = in.icp_weight2, huber = in.huber;
  int depth_pixels = 0, icp_inliers = 0, photometric_inliers = 0;
  // The term arrays never alias the inputs (too many pointers for GCC's run-time alias checks).
#pragma GCC ivdep
  for (int x = 0; x < width; ++x) {
    const float ax = px[x], ay = py[x], az = pz[x];
    const bool has_depth = az > 0.0f;
    depth_pixels += has_depth;
    const float qx = r0 * ax + r1 * ay + r2 * az + t0;
    const float qy = r3 * ax + r4 * ay + r5 * az + t1;
    const float qz = r6 * ax + r7 * ay + r8 * az + t2;
    const bool in_front = qz > 0.0f;
    const float inv_z = 1.0f / qz;  // inf or negative behind the camera: masked out below
    const float u = fx * qx * inv_z + cx, v = fy * qy * inv_z + cy;
    const bool in_view = has_depth & in_front & (u > -0.5f) & (v > -0.5f) & (u < u_max) & (v < v_max);
    // Projective association: the predicted pixel the point falls into (pixel 0 for masked-out lanes).
    // (Selects only between computed values: arithmetic inside an arm keeps the loop scalar under -ftrapping-math.)
    const float u_rounded = u + 0.5f, v_rounded = v + 0.5f;
    const int ui = static_cast<int>(in_view ? u_rounded : 0.0f), vi = static_cast<int>(in_view ? v_rounded : 0.0f);
    const int vertex_index = vi * vertex_step + 3 * ui, normal_index = vi * normal_step + 3 * ui;
    const float vx = pv[vertex_index], vy = pv[vertex_index + 1], vz = pv[vertex_index + 2];
    const float dx = qx - vx, dy = qy - vy, dz = qz - vz;
    // The distance gate is also the occlusion test of the photometric term.
    const bool associated = in_view & (vz > 0.0f) & !(dx * dx + dy * dy + dz * dz > max_distance2);

    // ICP, point to plane: r = n . (q - v), J = [n^T, (q x n)^T] for q <- exp(xi) q.
    const float mx = pn[normal_index], my = pn[normal_index + 1], mz = pn[normal_index + 2];
    const float frame_nx = r0 * nx[x] + r1 * ny[x] + r2 * nz[x];
    const float frame_ny = r3 * nx[x] + r4 * ny[x] + r5 * nz[x];
    const float frame_nz = r6 * nx[x] + r7 * ny[x] + r8 * nz[x];
    // Unknown normals (0) never pass: min_normal_cos > 0.
    const bool icp = associated & (mx * frame_nx + my * frame_ny + mz * frame_nz >= min_normal_cos);
    icp_inliers += icp;
    const float qxn_x = qy * mz - qz * my, qxn_y = qz * mx - qx * mz, qxn_z = qx * my - qy * mx;
    const float icp_residual = mx * dx + my * dy + mz * dz;
    iw[x] = icp ? icp_weight2 : 0.0f;
    i1[x] = icp ? mx : 0.0f;
    i2[x] = icp ? my : 0.0f;
    i3[x] = icp ? mz : 0.0f;
    i4[x] = icp ? qxn_x : 0.0f;
    i5[x] = icp ? qxn_y : 0.0f;
    i6[x] = icp ? qxn_z : 0.0f;
    ir[x] = icp ? icp_residual : 0.0f;
    if constexpr (kPhotometric) {
      // Photometric: r = I_pred(pi(q)) - I_frame, bilinear at the warped position; J = grad I . dpi/dq . [I, -[q]x].
      const float frame_intensity = intensity[x];
      const bool inside = associated & (frame_intensity == frame_intensity) & (u >= 0.0f) & (v >= 0.0f) &
                          (u < u_max_bilinear) & (v < v_max_bilinear);
      const float us = inside ? u : 0.0f, vs = inside ? v : 0.0f;
      const int x0 = static_cast<int>(us), y0 = static_cast<int>(vs);  // floor: us, vs >= 0
      const float a = us - static_cast<float>(x0), b = vs - static_cast<float>(y0);
      const int top = y0 * photometric_step + 3 * x0, bottom = top + photometric_step;
      float s[3];
#pragma GCC unroll 3
      for (int c = 0; c < 3; ++c)
        s[c] = (1 - b) * ((1 - a) * ph[top + c] + a * ph[top + 3 + c]) +
               b * ((1 - a) * ph[bottom + c] + a * ph[bottom + 3 + c]);
      const float residual = s[0] - frame_intensity;
      const float abs_residual = __builtin_fabsf(residual);  // std::fabs would not be inlined here
      const float check = s[0] + s[1] + s[2];  // NaN: saturated or empty pixels nearby
      const bool photometric = inside & (check == check) & (abs_residual <= max_residual);
      photometric_inliers += photometric;
      // grad I (per pixel) times the projection's Jacobian: the intensity change per metre of q.
      const float gu = s[1] * fx * inv_z, gv = s[2] * fy * inv_z;
      const float gz = -(gu * qx + gv * qy) * inv_z;
      // Stops, Huber-weighted beyond kHuberK sigma.
      // (A division in only one arm of the select would keep the loop scalar under -ftrapping-math.)
      const float robust = huber / (abs_residual <= huber ? huber : abs_residual);
      const float qxg_x = qy * gz - qz * gv, qxg_y = qz * gu - qx * gz, qxg_z = qx * gv - qy * gu;
      gw[x] = photometric ? robust : 0.0f;
      g1[x] = photometric ? gu : 0.0f;
      g2[x] = photometric ? gv : 0.0f;
      g3[x] = photometric ? gz : 0.0f;
      g4[x] = photometric ? qxg_x : 0.0f;
      g5[x] = photometric ? qxg_y : 0.0f;
      g6[x] = photometric ? qxg_z : 0.0f;
      gr[x] = photometric ? residual : 0.0f;
    }
  }

  float acc[28][kLanes] = {};
  float icp_squared[kLanes] = {}, photometric_squared[kLanes] = {};
  const float* icp_terms[8] = {iw, i1, i2, i3, i4, i5, i6, ir};
  // The tail up to a whole number of lanes contributes nothing.
  const int lanes_width = (width + kLanes - 1) / kLanes * kLanes;
  for (int k = 0; k < 16; ++k)
    for (int x = width; x < lanes_width; ++x) base[k * stride + x] = 0.0f;
  AddProducts(icp_terms, lanes_width, acc, icp_squared);
  if constexpr (kPhotometric) {
    const float* photometric_terms[8] = {gw, g1, g2, g3, g4, g5, g6, gr};
    AddProducts(photometric_terms, lanes_width, acc, photometric_squared);
  }
  // Lanes in a fixed order, in double.
  double total[28];
  for (int k = 0; k < 28; ++k) {
    double sum = 0.0;
    for (int l = 0; l < kLanes; ++l) sum += acc[k][l];
    total[k] = sum;
  }
  int entry = 0, a_entry = 0;
  for (int i = 0; i < 7; ++i)
    for (int j = i; j < 7; ++j, ++entry) {
      if (j == 6) {
        if (i < 6) sums->atb[i] = total[entry];
      } else {
        sums->ata[a_entry++] = total[entry];
      }
    }
  double icp_sum = 0.0, photometric_sum = 0.0;
  for (int l = 0; l < kLanes; ++l) {
    icp_sum += icp_squared[l];
    photometric_sum += photometric_squared[l];
  }
  sums->icp_squared_m2 = icp_sum;
  sums->photometric_squared = photometric_sum;
  sums->icp_inliers = icp_inliers;
  sums->photometric_inliers = photometric_inliers;
  sums->depth_pixels = depth_pixels;
}

}  // namespace

// The kernel compiled three times: for the baseline ISA, for AVX2 + FMA and for AVX-512 + FMA (per function, so
// the rest of the library keeps the baseline ISA), chosen at run time. The AVX-512 instance keeps the AVX2
// one's arithmetic (the same FMA contractions, the same 8 lanes of partial sums: bit-identical results) with
// 16 pixels per vector in the per-pixel loop and 32 registers for the 28 partial sums (AVX2's 16 spill them):
// 640x480 at level 0, 4.3 -> 3.4 ms on this machine's AMD EPYC (Zen 4).
void TrackingRowBaseline(const RowInput& in, int y, RowTerms* terms, NormalEquations* sums) {
  if (in.intensity != nullptr) RowKernel<true>(in, y, terms, sums);
  else RowKernel<false>(in, y, terms, sums);
}

#if HDRSLAM_X86_KERNELS
HDRSLAM_TARGET_AVX2_FMA void TrackingRowAvx2Fma(const RowInput& in, int y, RowTerms* terms, NormalEquations* sums) {
  if (in.intensity != nullptr) RowKernel<true>(in, y, terms, sums);
  else RowKernel<false>(in, y, terms, sums);
}

HDRSLAM_TARGET_AVX512_FMA void TrackingRowAvx512(const RowInput& in, int y, RowTerms* terms, NormalEquations* sums) {
  if (in.intensity != nullptr) RowKernel<true>(in, y, terms, sums);
  else RowKernel<false>(in, y, terms, sums);
}
#endif

void TrackingRow(const RowInput& in, int y, RowTerms* terms, NormalEquations* sums) {
#if HDRSLAM_X86_KERNELS
  // Every AVX-512 CPU has FMA; testing for it as well covers a virtual machine that hides FMA.
  if (KernelIsaAvailable(KernelIsa::kAvx512) && KernelIsaAvailable(KernelIsa::kAvx2Fma))
    return TrackingRowAvx512(in, y, terms, sums);
  if (KernelIsaAvailable(KernelIsa::kAvx2Fma)) return TrackingRowAvx2Fma(in, y, terms, sums);
#endif
  TrackingRowBaseline(in, y, terms, sums);
}

}  // namespace hdrslam::internal
