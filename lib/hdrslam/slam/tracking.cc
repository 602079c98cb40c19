// Frame-to-model tracking (section 4.3, ElasticFusion's formulation): the frame's vertices are moved into the
// prediction's camera by the pose estimate and compared there with the predicted surface (point-to-plane ICP)
// and with the predicted log radiance (photometric term), coarse to fine, one 6x6 Gauss-Newton system per
// iteration accumulated over rows in parallel.
#include "hdrslam/slam/tracking.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <spdlog/fmt/fmt.h>

#include "hdrslam/geometry/rigid.h"
#include "hdrslam/util/cpu_features.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/parallel.h"

namespace hdrslam {
namespace {

using Matrix6d = Eigen::Matrix<double, 6, 6>;
using Vector6d = Eigen::Matrix<double, 6, 1>;

constexpr double kPi = 3.14159265358979323846;
// The robust scale sigma of the photometric residual: the RMS of the previous iteration's inliers.
constexpr double kMinPhotometricSigma = 0.01;      // stops; its floor (noise-free input)
constexpr double kInitialPhotometricSigma = 0.25;  // stops; before any residual was measured
constexpr double kHuberK = 1.345;                  // Huber threshold in sigma (95% efficiency for Gaussian noise)
// An eigenvalue of A below this fraction of the largest marks a direction the data does not constrain.
constexpr double kMinRelativeEigenvalue = 1e-7;
// A level has converged when an increment moves the pose by less than this, in metres and in radians. 1e-5 rad
// turns a point at the 3-4 m depth range of the sensor by 0.03-0.04 mm and 1e-5 m is 0.01 mm: both far below
// the depth noise (millimetres), the ~1 mm trajectory error and the resolution of a single float vertex map, so
// further Gauss-Newton steps only chase rounding. (At 1e-7 no level ever stopped early: every frame ran all
// iterations.)
constexpr double kMinTranslationStep = 1e-5;
constexpr double kMinRotationStep = 1e-5;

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
  Matrix6d A() const {
    Matrix6d a;
    int k = 0;
    for (int i = 0; i < 6; ++i)
      for (int j = i; j < 6; ++j) a(i, j) = a(j, i) = ata[k++];
    return a;
  }
  Vector6d b() const { return Eigen::Map<const Vector6d>(atb); }
};

// A frame level as structure of arrays, made once per TrackFrame: vertex x, y, z and normal x, y, z, each
// width * height floats, and the smoothed intensity (continuous CV_32F).
struct FrameArrays {
  std::array<std::vector<float>, 6> channel;
  cv::Mat intensity;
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

// Scratch buffers reused from call to call on the same thread (no allocation per frame once warm).
struct Workspace {
  std::array<cv::Mat, kPyramidLevels> photometric;  // CV_32FC3: smoothed predicted I, dI/du, dI/dv
  std::array<FrameArrays, kPyramidLevels> frame;
  cv::Mat smoothed, scratch;                        // CV_32F
  std::vector<NormalEquations> rows;
  std::vector<RowTerms> terms;  // one per block of rows
};

Workspace& ThreadWorkspace() {
  thread_local Workspace workspace;
  return workspace;
}

// The [1 2 1] / 4 binomial filter in x and y. Both images are smoothed alike before they are compared: the
// photometric term linearises the intensity, so detail finer than a pixel (aliased texture, in a simulator's
// one-ray-per-pixel images or a sharp lens) only adds bias and local minima. NaN spreads by one pixel (a
// saturated pixel never leaks into its neighbours' values); the image border is NaN.
void Smooth(const cv::Mat& in, int num_threads, cv::Mat* scratch, cv::Mat* out) {
  const int width = in.cols, height = in.rows;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  scratch->create(in.size(), CV_32F);
  out->create(in.size(), CV_32F);
  ParallelFor(0, static_cast<std::size_t>(height), [&](std::size_t row) {
    const float* c = in.ptr<float>(static_cast<int>(row));
    float* o = scratch->ptr<float>(static_cast<int>(row));
    o[0] = nan;
    for (int x = 1; x < width - 1; ++x) o[x] = 0.25f * (c[x - 1] + c[x + 1]) + 0.5f * c[x];
    if (width > 1) o[width - 1] = nan;
  }, num_threads);
  ParallelFor(0, static_cast<std::size_t>(height), [&](std::size_t row) {
    const int y = static_cast<int>(row);
    float* o = out->ptr<float>(y);
    if (y == 0 || y == height - 1) {
      for (int x = 0; x < width; ++x) o[x] = nan;
      return;
    }
    const float* up = scratch->ptr<float>(y - 1);
    const float* c = scratch->ptr<float>(y);
    const float* down = scratch->ptr<float>(y + 1);
    for (int x = 0; x < width; ++x) o[x] = 0.25f * (up[x] + down[x]) + 0.5f * c[x];
  }, num_threads);
}

// (I, dI/du, dI/dv) of the predicted intensity by central differences; NaN where a neighbour is invalid, so that
// bilinear sampling next to saturated or empty pixels is NaN too and skipped.
void PhotometricImage(const cv::Mat& intensity, int num_threads, cv::Mat* out) {
  out->create(intensity.size(), CV_32FC3);
  const int width = intensity.cols, height = intensity.rows;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  ParallelFor(0, static_cast<std::size_t>(height), [&](std::size_t row) {
    const int y = static_cast<int>(row);
    const float* c = intensity.ptr<float>(y);
    cv::Vec3f* o = out->ptr<cv::Vec3f>(y);
    if (y == 0 || y == height - 1) {
      for (int x = 0; x < width; ++x) o[x] = cv::Vec3f(c[x], nan, nan);
      return;
    }
    const float* up = intensity.ptr<float>(y - 1);
    const float* down = intensity.ptr<float>(y + 1);
    o[0] = cv::Vec3f(c[0], nan, nan);
    for (int x = 1; x < width - 1; ++x)
      o[x] = cv::Vec3f(c[x], 0.5f * (c[x + 1] - c[x - 1]), 0.5f * (down[x] - up[x]));
    if (width > 1) o[width - 1] = cv::Vec3f(c[width - 1], nan, nan);
  }, num_threads);
}

// The frame level's vertices and normals as one float array per coordinate.
void SplitFrameLevel(const FrameLevel& level, int num_threads, FrameArrays* out) {
  const int width = level.vertex.cols, height = level.vertex.rows;
  const std::size_t size = static_cast<std::size_t>(width) * height;
  for (auto& channel : out->channel) channel.resize(size);
  ParallelFor(0, static_cast<std::size_t>(height), [&](std::size_t y) {
    const float* vertex = level.vertex.ptr<float>(static_cast<int>(y));
    const float* normal = level.normal.ptr<float>(static_cast<int>(y));
    const std::size_t row = y * width;
    for (int x = 0; x < width; ++x)
      for (int c = 0; c < 3; ++c) {
        out->channel[c][row + x] = vertex[3 * x + c];
        out->channel[3 + c][row + x] = normal[3 * x + c];
      }
  }, num_threads);
}

// Everything one pass over a level needs; the pose is prediction_from_frame (the frame's camera into the
// prediction's camera).
struct Pass {
  const FrameLevel* frame = nullptr;
  const PredictedLevel* prediction = nullptr;
  const FrameArrays* frame_arrays = nullptr;  // the frame level as structure of arrays
  const cv::Mat* photometric = nullptr;       // null: geometry only
  Eigen::Matrix3f rotation;
  Eigen::Vector3f translation;
  float max_distance2_m2 = 0.0f;
  float min_normal_cos = 0.0f;
  float max_photometric_residual = 0.0f;
  float icp_weight2 = 0.0f;  // w^2 of A = A_rgb + w^2 A_icp
  float sigma = 1.0f;        // robust scale of the photometric residual (stops): sets the Huber threshold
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

#define HDRSLAM_ALWAYS_INLINE inline __attribute__((always_inline))

// sum w [J r]^T [J r] (upper triangle of the 7x7: 21 entries of A, 6 of b, w r^2) and sum r^2 over `padded`
// entries, kLanes independent float partial sums per entry (a vector register each: no reassociation needed).
HDRSLAM_ALWAYS_INLINE void AddProducts(const float* const* terms, int padded, float (&acc)[28][kLanes],
                                       float (&squared)[kLanes]) {
  const float* w = terms[0];
  for (int x = 0; x < padded; x += kLanes) {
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

// The kernel compiled twice: for AVX2 + FMA (per function, so the rest of the library keeps the baseline ISA;
// tune=haswell makes GCC 12 emit hardware gathers, which its generic tuning emulates with scalar loads) and for
// the baseline ISA, chosen at run time.
__attribute__((target("avx2,fma,tune=haswell"))) void RowAvx2(const RowInput& in, int y, RowTerms* terms,
                                                             NormalEquations* sums) {
  if (in.intensity != nullptr) RowKernel<true>(in, y, terms, sums);
  else RowKernel<false>(in, y, terms, sums);
}

void RowBaseline(const RowInput& in, int y, RowTerms* terms, NormalEquations* sums) {
  if (in.intensity != nullptr) RowKernel<true>(in, y, terms, sums);
  else RowKernel<false>(in, y, terms, sums);
}

RowInput MakeRowInput(const Pass& pass) {
  RowInput in;
  const FrameArrays& f = *pass.frame_arrays;
  in.px = f.channel[0].data(), in.py = f.channel[1].data(), in.pz = f.channel[2].data();
  in.nx = f.channel[3].data(), in.ny = f.channel[4].data(), in.nz = f.channel[5].data();
  in.intensity = pass.photometric ? f.intensity.ptr<float>(0) : nullptr;
  in.width = pass.frame->vertex.cols;
  const PredictedLevel& p = *pass.prediction;
  in.predicted_vertex = p.vertex.ptr<float>(0);
  in.predicted_normal = p.normal.ptr<float>(0);
  in.vertex_step = static_cast<int>(p.vertex.step1());
  in.normal_step = static_cast<int>(p.normal.step1());
  in.photometric = pass.photometric ? pass.photometric->ptr<float>(0) : nullptr;
  in.photometric_step = pass.photometric ? static_cast<int>(pass.photometric->step1()) : 0;
  in.predicted_width = p.intrinsics.width, in.predicted_height = p.intrinsics.height;
  in.fx = p.intrinsics.fx, in.fy = p.intrinsics.fy, in.cx = p.intrinsics.cx, in.cy = p.intrinsics.cy;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) in.r[3 * i + j] = pass.rotation(i, j);
    in.t[i] = pass.translation(i);
  }
  in.max_distance2_m2 = pass.max_distance2_m2;
  in.min_normal_cos = pass.min_normal_cos;
  in.max_photometric_residual = pass.max_photometric_residual;
  in.icp_weight2 = pass.icp_weight2;
  in.huber = static_cast<float>(kHuberK) * pass.sigma;
  return in;
}

// One pass over a level: per-row sums in parallel (one contiguous block of rows per thread), reduced in row
// order (the same result for any thread count).
NormalEquations Accumulate(const Pass& pass, int num_threads, Workspace* workspace) {
  const int rows = pass.frame->vertex.rows;
  workspace->rows.resize(static_cast<std::size_t>(rows));
  const RowInput in = MakeRowInput(pass);
  const bool avx2 = CpuHasAvx2Fma();
  const std::size_t blocks = std::min<std::size_t>(ConcurrentThreadCount(num_threads), static_cast<std::size_t>(rows));
  if (workspace->terms.size() < blocks) workspace->terms.resize(blocks);
  for (std::size_t block = 0; block < blocks; ++block)
    if (workspace->terms[block].padded < in.width) workspace->terms[block].Resize(in.width);
  ParallelFor(0, blocks, [&](std::size_t block) {
    RowTerms* terms = &workspace->terms[block];
    const int first = static_cast<int>(rows * block / blocks), last = static_cast<int>(rows * (block + 1) / blocks);
    for (int y = first; y < last; ++y) {
      NormalEquations* sums = &workspace->rows[static_cast<std::size_t>(y)];
      *sums = NormalEquations{};
      if (avx2) RowAvx2(in, y, terms, sums);
      else RowBaseline(in, y, terms, sums);
    }
  }, static_cast<int>(blocks));
  NormalEquations total;
  for (int y = 0; y < rows; ++y) total += workspace->rows[static_cast<std::size_t>(y)];
  return total;
}

// The Gauss-Newton step A xi = -b. An LDLT when A is well conditioned; otherwise the step is restricted to the
// directions the data constrains (the others keep the current estimate) and `degenerate` is set.
bool SolveStep(const NormalEquations& sums, Vector6d* xi, bool* degenerate) {
  const Matrix6d a = sums.A();
  const Vector6d b = sums.b();
  if (!a.allFinite() || !b.allFinite()) return false;
  const Eigen::SelfAdjointEigenSolver<Matrix6d> eigen(a);
  if (eigen.info() != Eigen::Success) return false;
  const Vector6d lambda = eigen.eigenvalues();  // ascending
  if (!(lambda(5) > 0.0)) return false;
  if (lambda(0) > kMinRelativeEigenvalue * lambda(5)) {
    *degenerate = false;
    const Eigen::LDLT<Matrix6d> ldlt(a);
    if (ldlt.info() != Eigen::Success || !ldlt.isPositive()) return false;
    *xi = ldlt.solve(-b);
  } else {
    *degenerate = true;
    xi->setZero();
    for (int i = 0; i < 6; ++i) {
      if (lambda(i) <= kMinRelativeEigenvalue * lambda(5)) continue;
      const Vector6d direction = eigen.eigenvectors().col(i);
      *xi -= direction.dot(b) / lambda(i) * direction;
    }
  }
  return xi->allFinite();
}

Pass MakePass(const FrameLevel& frame, const PredictedLevel& prediction, const Workspace& workspace, int level,
              const Eigen::Isometry3d& prediction_from_frame, const TrackingOptions& options, double sigma) {
  Pass pass;
  pass.frame = &frame;
  pass.prediction = &prediction;
  pass.frame_arrays = &workspace.frame[level];
  if (options.use_photometric) pass.photometric = &workspace.photometric[level];
  pass.rotation = prediction_from_frame.linear().cast<float>();
  pass.translation = prediction_from_frame.translation().cast<float>();
  pass.max_distance2_m2 = static_cast<float>(options.max_point_distance_m * options.max_point_distance_m);
  pass.min_normal_cos = static_cast<float>(std::cos(options.max_normal_angle_deg * kPi / 180.0));
  pass.max_photometric_residual = static_cast<float>(options.max_photometric_residual);
  pass.icp_weight2 = static_cast<float>(options.icp_weight * options.icp_weight);
  pass.sigma = static_cast<float>(sigma);
  return pass;
}

void CheckLevelMaps(const char* what, int level, const Intrinsics& k, const cv::Mat& vertex, const cv::Mat& normal,
                    const cv::Mat& intensity) {
  const cv::Size size(k.width, k.height);
  HDRSLAM_CHECK(vertex.type() == CV_32FC3 && vertex.size() == size && normal.type() == CV_32FC3 &&
                    normal.size() == size && intensity.type() == CV_32F && intensity.size() == size,
                "TrackFrame: {} level {} must hold CV_32FC3 vertex and normal and CV_32F intensity maps of its "
                "intrinsics' size {}x{}{}",
                what, level, k.width, k.height,
                std::string(what) == "prediction" && level > 0 ? " (BuildPredictionPyramid fills levels 1..)" : "");
}

bool HasPrediction(const ModelPrediction& prediction) {
  const cv::Mat& vertex = prediction.levels[0].vertex;
  if (vertex.empty()) return false;
  for (int y = 0; y < vertex.rows; ++y) {
    const cv::Vec3f* row = vertex.ptr<cv::Vec3f>(y);
    for (int x = 0; x < vertex.cols; ++x)
      if (row[x][2] > 0.0f) return true;
  }
  return false;
}

}  // namespace

bool TrackingOptions::Check() const {
  for (int level = 0; level < kPyramidLevels; ++level)
    HDRSLAM_CHECK(iterations[level] >= 0 && iterations[level] <= 1000,
                  "TrackingOptions.iterations[{}] = {} must lie in [0, 1000]", level, iterations[level]);
  HDRSLAM_CHECK(std::isfinite(icp_weight) && icp_weight >= 0.0, "TrackingOptions.icp_weight = {} must be >= 0",
                icp_weight);
  HDRSLAM_CHECK(std::isfinite(max_point_distance_m) && max_point_distance_m > 0.0,
                "TrackingOptions.max_point_distance_m = {} must be > 0", max_point_distance_m);
  HDRSLAM_CHECK(max_normal_angle_deg > 0.0 && max_normal_angle_deg < 90.0,
                "TrackingOptions.max_normal_angle_deg = {} must lie in (0, 90)", max_normal_angle_deg);
  HDRSLAM_CHECK(std::isfinite(max_photometric_residual) && max_photometric_residual > 0.0,
                "TrackingOptions.max_photometric_residual = {} must be > 0", max_photometric_residual);
  HDRSLAM_CHECK(min_inlier_ratio >= 0.0 && min_inlier_ratio <= 1.0,
                "TrackingOptions.min_inlier_ratio = {} must lie in [0, 1]", min_inlier_ratio);
  HDRSLAM_CHECK(max_icp_rmse_m > 0.0, "TrackingOptions.max_icp_rmse_m = {} must be > 0", max_icp_rmse_m);
  HDRSLAM_CHECK(max_translation_m > 0.0, "TrackingOptions.max_translation_m = {} must be > 0", max_translation_m);
  HDRSLAM_CHECK(max_rotation_deg > 0.0, "TrackingOptions.max_rotation_deg = {} must be > 0", max_rotation_deg);
  HDRSLAM_CHECK(num_threads >= 0, "TrackingOptions.num_threads = {} must be >= 0", num_threads);
  HDRSLAM_CHECK(use_photometric || icp_weight > 0.0,
                "TrackingOptions.icp_weight = 0 with use_photometric = false leaves no term to track with");
  return true;
}

std::string TrackingResult::BriefReport() const {
  return fmt::format("{}: icp {} inliers ({:.1f}%), rmse {:.2f} mm; photometric {} inliers, rmse {:.3f} stops; "
                     "{} iterations",
                     ok ? "ok" : "FAILED (" + failure + ")", icp_inliers, 100.0 * inlier_ratio, 1e3 * icp_rmse_m,
                     photometric_inliers, photometric_rmse, iterations);
}

TrackingResult TrackFrame(const Frame& frame, const ModelPrediction& prediction,
                          const Eigen::Isometry3d& initial_guess, const TrackingOptions& options) {
  options.Check();
  TrackingResult result;
  result.world_from_camera = initial_guess;
  for (int level = 0; level < kPyramidLevels; ++level) {
    const FrameLevel& f = frame.levels[level];
    CheckLevelMaps("frame", level, f.intrinsics, f.vertex, f.normal, f.intensity);
  }
  if (!HasPrediction(prediction)) {
    result.failure = "empty prediction";
    return result;
  }
  for (int level = 0; level < kPyramidLevels; ++level) {
    const PredictedLevel& p = prediction.levels[level];
    CheckLevelMaps("prediction", level, p.intrinsics, p.vertex, p.normal, p.intensity);
  }

  Workspace& workspace = ThreadWorkspace();
  for (int level = 0; level < kPyramidLevels; ++level) {
    SplitFrameLevel(frame.levels[level], options.num_threads, &workspace.frame[level]);
    if (!options.use_photometric) continue;
    Smooth(prediction.levels[level].intensity, options.num_threads, &workspace.scratch, &workspace.smoothed);
    PhotometricImage(workspace.smoothed, options.num_threads, &workspace.photometric[level]);
    Smooth(frame.levels[level].intensity, options.num_threads, &workspace.scratch, &workspace.frame[level].intensity);
  }

  // The estimate is the frame's camera in the prediction's camera; increments are left-multiplied there,
  // q <- exp(xi) q, matching the Jacobians of AccumulateRow.
  const Eigen::Isometry3d camera_from_world = prediction.world_from_camera.inverse();
  Eigen::Isometry3d prediction_from_frame = camera_from_world * initial_guess;
  double sigma = kInitialPhotometricSigma;
  bool solver_failed = false;
  for (int level = kPyramidLevels - 1; level >= 0 && !solver_failed; --level) {
    for (int iteration = 0; iteration < options.iterations[level]; ++iteration) {
      const Pass pass = MakePass(frame.levels[level], prediction.levels[level], workspace, level,
                                 prediction_from_frame, options, sigma);
      const NormalEquations sums = Accumulate(pass, options.num_threads, &workspace);
      ++result.iterations;
      if (sums.photometric_inliers > 0)
        sigma = std::max(kMinPhotometricSigma, std::sqrt(sums.photometric_squared / sums.photometric_inliers));
      Vector6d xi;
      bool degenerate = false;
      if (sums.icp_inliers + sums.photometric_inliers < 6) break;  // this level cannot say anything
      if (!SolveStep(sums, &xi, &degenerate)) {
        solver_failed = true;
        break;
      }
      prediction_from_frame = Exp(xi) * prediction_from_frame;
      if (xi.head<3>().norm() < kMinTranslationStep && xi.tail<3>().norm() < kMinRotationStep) break;
    }
  }
  result.world_from_camera = Rigid(prediction.world_from_camera * prediction_from_frame);

  // The checks, on level 0 at the final estimate.
  const NormalEquations final_sums = Accumulate(
      MakePass(frame.levels[0], prediction.levels[0], workspace, 0, prediction_from_frame, options, sigma),
      options.num_threads, &workspace);
  result.icp_inliers = final_sums.icp_inliers;
  result.inlier_ratio =
      final_sums.depth_pixels > 0 ? static_cast<double>(final_sums.icp_inliers) / final_sums.depth_pixels : 0.0;
  result.icp_rmse_m =
      final_sums.icp_inliers > 0 ? std::sqrt(final_sums.icp_squared_m2 / final_sums.icp_inliers) : 0.0;
  result.photometric_inliers = final_sums.photometric_inliers;
  result.photometric_rmse = final_sums.photometric_inliers > 0
                                ? std::sqrt(final_sums.photometric_squared / final_sums.photometric_inliers)
                                : 0.0;
  const Eigen::Isometry3d motion = initial_guess.inverse() * result.world_from_camera;
  const double translation_m = motion.translation().norm();
  const double rotation_deg = Eigen::AngleAxisd(motion.linear()).angle() * 180.0 / kPi;

  Vector6d unused;
  bool degenerate = false;
  const bool solvable = final_sums.icp_inliers + final_sums.photometric_inliers >= 6 &&
                        SolveStep(final_sums, &unused, &degenerate);
  if (final_sums.depth_pixels == 0) {
    result.failure = "no depth in the frame";
  } else if (solver_failed || !result.world_from_camera.matrix().allFinite()) {
    result.failure = "degenerate system (the solver failed)";
  } else if (result.inlier_ratio < options.min_inlier_ratio) {
    result.failure = fmt::format("inlier ratio {:.3f} < {:.3f}", result.inlier_ratio, options.min_inlier_ratio);
  } else if (!solvable || degenerate) {
    result.failure = "degenerate system (the data does not constrain all six degrees of freedom)";
  } else if (result.icp_rmse_m > options.max_icp_rmse_m) {
    result.failure = fmt::format("icp rmse {:.1f} mm > {:.1f} mm", 1e3 * result.icp_rmse_m, 1e3 * options.max_icp_rmse_m);
  } else if (translation_m > options.max_translation_m) {
    result.failure = fmt::format("translation {:.3f} m from the initial guess > {:.3f} m", translation_m,
                                 options.max_translation_m);
  } else if (rotation_deg > options.max_rotation_deg) {
    result.failure = fmt::format("rotation {:.1f} deg from the initial guess > {:.1f} deg", rotation_deg,
                                 options.max_rotation_deg);
  } else {
    result.ok = true;
  }
  return result;
}

}  // namespace hdrslam
