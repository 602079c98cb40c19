// The vectorised conics of prediction (splat_conics_kernel.h) against the per-surfel code they replaced, written here
// with its branches, std::min and std::max: both instances (baseline and, where the CPU has it, AVX2) must give
// its bits for ellipses and for discs that reach the camera's plane.
#include "hdrslam/slam/kernels/splat_conics_kernel.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <random>

#include <Eigen/Core>

#include "hdrslam/util/cpu_features.h"

namespace hdrslam::internal {
namespace {

struct Reference {
  float xc, yc, a, b, c, d, e, f, inv_z, inv_plane, u_lo, u_hi, v_lo, v_hi;
  bool ellipse;
};

void RootInterval(double p, double q, double r, double* lo, double* hi) {
  const double root = std::sqrt(std::max(0.0, q * q - 4.0 * p * r));
  const double x1 = (-q + root) / (2.0 * p), x2 = (-q - root) / (2.0 * p);
  *lo = std::min(x1, x2);
  *hi = std::max(x1, x2);
}

void ProjectedRange(float c, float e, float z_near, float z_far, float* lo, float* hi) {
  const float a = c - e, b = c + e;
  *lo = a < 0.0f ? a / z_near : a / z_far;
  *hi = b > 0.0f ? b / z_near : b / z_far;
}

Reference ReferenceConic(float x, float y, float z, float nx, float ny, float nz, float radius, float plane,
                         const ImageBounds& k) {
  Reference out{};
  const float r2 = radius * radius;
  const float inv_z = 1.0f / z, xc = x * inv_z, yc = y * inv_z, w = plane * inv_z;
  const float e1x = plane - nx * x, e1y = -nx * y, e1z = -nx * z;
  const float e2x = -ny * x, e2y = plane - ny * y, e2z = -ny * z;
  const float a = e1x * e1x + e1y * e1y + e1z * e1z - r2 * nx * nx;
  const float b = 2.0f * (e1x * e2x + e1y * e2y + e1z * e2z - r2 * nx * ny);
  const float c = e2x * e2x + e2y * e2y + e2z * e2z - r2 * ny * ny;
  const float d = -2.0f * r2 * nx * w, e = -2.0f * r2 * ny * w, f = -r2 * w * w;
  const double discriminant = static_cast<double>(b) * b - 4.0 * static_cast<double>(a) * c;
  float x_lo, x_hi, y_lo, y_hi;
  out.ellipse = a > 0.0f && discriminant < 0.0;
  if (out.ellipse) {
    double lo, hi;
    RootInterval(discriminant, 2.0 * b * e - 4.0 * static_cast<double>(c) * d, static_cast<double>(e) * e - 4.0 * c * f,
                 &lo, &hi);
    x_lo = static_cast<float>(xc + lo), x_hi = static_cast<float>(xc + hi);
    RootInterval(discriminant, 2.0 * b * d - 4.0 * static_cast<double>(a) * e, static_cast<double>(d) * d - 4.0 * a * f,
                 &lo, &hi);
    y_lo = static_cast<float>(yc + lo), y_hi = static_cast<float>(yc + hi);
  } else {
    const float ex = radius * std::sqrt(std::max(0.0f, 1.0f - nx * nx));
    const float ey = radius * std::sqrt(std::max(0.0f, 1.0f - ny * ny));
    const float ez = radius * std::sqrt(std::max(0.0f, 1.0f - nz * nz));
    const float z_near = std::max(z - ez, 0.5f * z), z_far = z + ez;
    ProjectedRange(x, ex, z_near, z_far, &x_lo, &x_hi);
    ProjectedRange(y, ey, z_near, z_far, &y_lo, &y_hi);
  }
  const float u_lo = std::max(0.0f, k.fx * x_lo + k.cx), u_hi = std::min(k.u_max, k.fx * x_hi + k.cx);
  const float v_lo = std::max(0.0f, k.fy * y_lo + k.cy), v_hi = std::min(k.v_max, k.fy * y_hi + k.cy);
  return {xc, yc, a, b, c, d, e, f, inv_z, 1.0f / plane, u_lo, u_hi, v_lo, v_hi, out.ellipse};
}

void FillOutputs(ConicBlock* q, float value) {
  for (float* array : {q->xc, q->yc, q->a, q->b, q->c, q->d, q->e, q->f, q->inv_z, q->inv_plane, q->u_lo, q->u_hi,
                       q->v_lo, q->v_hi})
    std::fill(array, array + kConicBlock, value);
}

bool SameBits(float a, float b) { return std::memcmp(&a, &b, sizeof(float)) == 0; }

// Checks every output of the block's first `count` surfels against the reference; counts the ellipses.
void ExpectReferenceBits(const ConicBlock& q, int count, const ImageBounds& k, const char* instance, int* ellipses) {
  for (int j = 0; j < count; ++j) {
    const Reference r =
        ReferenceConic(q.x[j], q.y[j], q.z[j], q.nx[j], q.ny[j], q.nz[j], q.radius[j], q.plane[j], k);
    *ellipses += r.ellipse;
    const float expected[] = {r.xc, r.yc, r.a, r.b, r.c, r.d, r.e, r.f, r.inv_z, r.inv_plane,
                              r.u_lo, r.u_hi, r.v_lo, r.v_hi};
    const float actual[] = {q.xc[j], q.yc[j], q.a[j], q.b[j], q.c[j], q.d[j], q.e[j], q.f[j], q.inv_z[j],
                            q.inv_plane[j], q.u_lo[j], q.u_hi[j], q.v_lo[j], q.v_hi[j]};
    for (int i = 0; i < 14; ++i)
      ASSERT_TRUE(SameBits(expected[i], actual[i]))
          << instance << ", surfel " << j << ", output " << i << ": " << actual[i] << " against " << expected[i]
          << (r.ellipse ? " (ellipse)" : " (box)");
  }
}

// Surfels as the culling passes them (in front of the camera, facing it), at depths from 2 cm to 5 m, with radii
// up to larger than their depth (discs that reach the camera's plane: the box) and grazing normals.
TEST(SplatConics, BothInstancesGiveThePerSurfelCodesBits) {
  const ImageBounds k{525.0f, 525.0f, 319.5f, 239.5f, 639.0f, 479.0f};
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> unit(0.0f, 1.0f), signed_unit(-1.0f, 1.0f);
  int ellipses = 0, total = 0;
  for (int block = 0; block < 40; ++block) {
    ConicBlock q{};
    const int count = block == 0 ? 1 : block == 1 ? 7 : kConicBlock;  // also blocks shorter than a vector
    for (int j = 0; j < count; ++j) {
      const float z = 0.02f + 5.0f * unit(rng) * unit(rng);
      const float x = 0.7f * z * signed_unit(rng), y = 0.55f * z * signed_unit(rng);
      const float radius = unit(rng) < 0.1f ? z * (0.2f + 2.0f * unit(rng)) : 0.001f + 0.05f * unit(rng);
      Eigen::Vector3f n(signed_unit(rng), signed_unit(rng), unit(rng) < 0.2f ? 0.05f * signed_unit(rng) : -1.0f);
      n.normalize();
      float plane = n.x() * x + n.y() * y + n.z() * z;
      if (!(plane < 0.0f)) {  // face the camera
        n = -n;
        plane = -plane;
      }
      if (!(plane < 0.0f)) plane = -1e-6f;
      q.x[j] = x, q.y[j] = y, q.z[j] = z, q.nx[j] = n.x(), q.ny[j] = n.y(), q.nz[j] = n.z();
      q.radius[j] = radius, q.plane[j] = plane, q.surfel[j] = j;
    }
    FillOutputs(&q, -7.0f);  // so that an output an instance fails to write shows
    [[maybe_unused]] ConicBlock avx2 = q;  // the inputs; the outputs are still the -7 of FillOutputs
    ConicsBaseline(&q, count, k);
    ExpectReferenceBits(q, count, k, "baseline", &ellipses);
#if HDRSLAM_X86_KERNELS
    if (KernelIsaAvailable(KernelIsa::kAvx2)) {
      ConicsAvx2(&avx2, count, k);
      int unused = 0;
      ExpectReferenceBits(avx2, count, k, "avx2", &unused);
    }
#endif
    total += count;
  }
  if (!KernelIsaAvailable(KernelIsa::kAvx2)) std::printf("no AVX2 on this CPU, or no x86 instances in this build: only the baseline instance was checked\n");
  // Both branches of the per-surfel code are covered, each many times.
  EXPECT_GT(ellipses, total / 2);
  EXPECT_GT(total - ellipses, 200);
}

}  // namespace
}  // namespace hdrslam::internal
