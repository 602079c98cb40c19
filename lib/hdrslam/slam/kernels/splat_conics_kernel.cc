// The conics of prediction's splats for a block of surfels (splat_conics_kernel.h). Compiled with
// -fno-trapping-math and -fno-math-errno, without which GCC does not vectorise the selects below, and
// -ffp-contract=off (SELECTS, VECTORISE and SAME_BITS in lib/CMakeLists.txt).
#include "hdrslam/slam/kernels/splat_conics_kernel.h"

#include <cmath>

namespace hdrslam::internal {

namespace {

// The conic of the disc (see Splat) and the range of x / z and y / z that its projection covers: for an ellipse
// (a > 0 and a negative discriminant) its exact extents, the intervals where the quadratic of each axis, in
// double precision, is >= 0; else (the disc reaches the camera's plane) the range of X / Z over its box with
// axis half extents r sqrt(1 - n_i^2), its near end clamped to half the depth. Both are computed in every lane
// and one is selected, written with selects only (ternaries, bitwise & and |; std::min and std::max spelled
// out), so that GCC vectorises the loop; each lane computes what the per-surfel code of the same expressions
// would, in the same order (no contraction), so the results do not depend on the vector width.
HDRSLAM_ALWAYS_INLINE void ConicsOfBlock(ConicBlock* q, int count, const ImageBounds& k) {
  for (int j = 0; j < count; ++j) {
    const float x = q->x[j], y = q->y[j], z = q->z[j], nx = q->nx[j], ny = q->ny[j], nz = q->nz[j];
    const float radius = q->radius[j], plane = q->plane[j];
    const float r2 = radius * radius;
    const float inv_z = 1.0f / z, xc = x * inv_z, yc = y * inv_z, w = plane * inv_z;  // w = n . d at the centre
    // The gradient of (n . p) d - (n . d) p along s and along t.
    const float e1x = plane - nx * x, e1y = -nx * y, e1z = -nx * z;
    const float e2x = -ny * x, e2y = plane - ny * y, e2z = -ny * z;
    const float a = e1x * e1x + e1y * e1y + e1z * e1z - r2 * nx * nx;
    const float b = 2.0f * (e1x * e2x + e1y * e2y + e1z * e2z - r2 * nx * ny);
    const float c = e2x * e2x + e2y * e2y + e2z * e2z - r2 * ny * ny;
    const float d = -2.0f * r2 * nx * w, e = -2.0f * r2 * ny * w, f = -r2 * w * w;
    const double da = a, db = b, dc = c, dd = d, de = e, df = f;
    const double p = db * db - 4.0 * da * dc;  // the discriminant
    // Along x: p s^2 + qx s + rx >= 0; along y: p t^2 + qy t + ry >= 0.
    const double qx = 2.0 * db * de - 4.0 * dc * dd, rx = de * de - 4.0 * dc * df;
    const double qy = 2.0 * db * dd - 4.0 * da * de, ry = dd * dd - 4.0 * da * df;
    const double wx = qx * qx - 4.0 * p * rx, wy = qy * qy - 4.0 * p * ry;
    const double root_x = std::sqrt(0.0 < wx ? wx : 0.0), root_y = std::sqrt(0.0 < wy ? wy : 0.0);
    const double x1 = (-qx + root_x) / (2.0 * p), x2 = (-qx - root_x) / (2.0 * p);
    const double y1 = (-qy + root_y) / (2.0 * p), y2 = (-qy - root_y) / (2.0 * p);
    const float ellipse_x_lo = static_cast<float>(xc + (x2 < x1 ? x2 : x1));
    const float ellipse_x_hi = static_cast<float>(xc + (x1 < x2 ? x2 : x1));
    const float ellipse_y_lo = static_cast<float>(yc + (y2 < y1 ? y2 : y1));
    const float ellipse_y_hi = static_cast<float>(yc + (y1 < y2 ? y2 : y1));
    const float sx = 1.0f - nx * nx, sy = 1.0f - ny * ny, sz = 1.0f - nz * nz;
    const float ex = radius * std::sqrt(0.0f < sx ? sx : 0.0f);
    const float ey = radius * std::sqrt(0.0f < sy ? sy : 0.0f);
    const float ez = radius * std::sqrt(0.0f < sz ? sz : 0.0f);
    const float near_end = z - ez, half_z = 0.5f * z;
    const float z_near = near_end < half_z ? half_z : near_end, z_far = z + ez;
    const float ax = x - ex, bx = x + ex, ay = y - ey, by = y + ey;
    const float box_x_lo = ax < 0.0f ? ax / z_near : ax / z_far, box_x_hi = bx > 0.0f ? bx / z_near : bx / z_far;
    const float box_y_lo = ay < 0.0f ? ay / z_near : ay / z_far, box_y_hi = by > 0.0f ? by / z_near : by / z_far;
    const bool ellipse = (a > 0.0f) & (p < 0.0);
    const float x_lo = ellipse ? ellipse_x_lo : box_x_lo, x_hi = ellipse ? ellipse_x_hi : box_x_hi;
    const float y_lo = ellipse ? ellipse_y_lo : box_y_lo, y_hi = ellipse ? ellipse_y_hi : box_y_hi;
    // Pixel centres are at integer coordinates; clip to the image (as floats first: huge discs near the camera).
    const float u_lo = k.fx * x_lo + k.cx, u_hi = k.fx * x_hi + k.cx;
    const float v_lo = k.fy * y_lo + k.cy, v_hi = k.fy * y_hi + k.cy;
    q->u_lo[j] = 0.0f < u_lo ? u_lo : 0.0f;
    q->u_hi[j] = u_hi < k.u_max ? u_hi : k.u_max;
    q->v_lo[j] = 0.0f < v_lo ? v_lo : 0.0f;
    q->v_hi[j] = v_hi < k.v_max ? v_hi : k.v_max;
    q->xc[j] = xc;
    q->yc[j] = yc;
    q->a[j] = a;
    q->b[j] = b;
    q->c[j] = c;
    q->d[j] = d;
    q->e[j] = e;
    q->f[j] = f;
    q->inv_z[j] = inv_z;
    q->inv_plane[j] = 1.0f / plane;
  }
}

}  // namespace

// The block's conics, for the baseline target (SSE2: 4 floats, 2 doubles per instruction) and for AVX2 (8 and
// 4), chosen at run time. No FMA in either: both round every operation alike.
void ConicsBaseline(ConicBlock* q, int count, const ImageBounds& k) { ConicsOfBlock(q, count, k); }
#if HDRSLAM_X86_KERNELS
HDRSLAM_TARGET_AVX2 void ConicsAvx2(ConicBlock* q, int count, const ImageBounds& k) { ConicsOfBlock(q, count, k); }
#endif

void Conics(ConicBlock* q, int count, const ImageBounds& k) {
#if HDRSLAM_X86_KERNELS
  if (KernelIsaAvailable(KernelIsa::kAvx2)) return ConicsAvx2(q, count, k);
#endif
  ConicsBaseline(q, count, k);
}

}  // namespace hdrslam::internal
