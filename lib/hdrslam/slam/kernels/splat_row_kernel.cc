// The splat row's two instances (splat_row_kernel.h). Compiled with -ffp-contract=off (SAME_BITS in
// lib/CMakeLists.txt), so that the scalar expressions and the SSE2 lanes round alike in any build.
#include "hdrslam/slam/kernels/splat_row_kernel.h"

#if HDRSLAM_X86_KERNELS && defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace hdrslam::internal {

void SplatRowScalar(const SplatRowTerms& k, const float* ray_x, int u0, int u1, float* inv_z_row,
                    float* distance_row, std::int32_t* winner_row) {
  for (int u = u0; u <= u1; ++u) {
    const float s = ray_x[u] - k.xc;
    const float q = (k.a * s + k.linear) * s + k.constant;
    const float inv_z = k.row_inv_z + k.ds * s;
    const float distance2 = s * s + k.t2;
    const float current = inv_z_row[u], current_distance2 = distance_row[u];
    const bool inside = (q <= 0.0f) & (inv_z > k.min_inv_z);
    const bool nearer = (inv_z > current * k.nearer_factor) |
                        ((inv_z >= current * k.same_factor) & (distance2 < current_distance2));
    const bool take = inside & nearer;
    inv_z_row[u] = take ? inv_z : current;
    distance_row[u] = take ? distance2 : current_distance2;
    winner_row[u] = take ? k.entry : winner_row[u];
  }
}

#if HDRSLAM_X86_KERNELS && defined(__SSE2__)
// SSE2 is part of the x86-64 baseline, so this instance needs no target attribute.
void SplatRowSse2(const SplatRowTerms& k, const float* ray_x, int u0, int u1, int width, float* inv_z_row,
                  float* distance_row, std::int32_t* winner_row) {
  int u = u0;
  const __m128 xc = _mm_set1_ps(k.xc), a = _mm_set1_ps(k.a), linear = _mm_set1_ps(k.linear);
  const __m128 constant = _mm_set1_ps(k.constant), row_inv_z = _mm_set1_ps(k.row_inv_z), ds = _mm_set1_ps(k.ds);
  const __m128 min_inv_z = _mm_set1_ps(k.min_inv_z), t2 = _mm_set1_ps(k.t2), zero = _mm_setzero_ps();
  const __m128 nearer_factor = _mm_set1_ps(k.nearer_factor), same_factor = _mm_set1_ps(k.same_factor);
  const __m128i entry = _mm_set1_epi32(k.entry), end = _mm_set1_epi32(u1 + 1);
  for (; u <= u1 && u + 4 <= width; u += 4) {
    const __m128 s = _mm_sub_ps(_mm_loadu_ps(ray_x + u), xc);
    const __m128 q = _mm_add_ps(_mm_mul_ps(_mm_add_ps(_mm_mul_ps(a, s), linear), s), constant);
    const __m128 inv_z = _mm_add_ps(row_inv_z, _mm_mul_ps(ds, s));
    const __m128 distance2 = _mm_add_ps(_mm_mul_ps(s, s), t2);
    const __m128 current = _mm_loadu_ps(inv_z_row + u), current_distance2 = _mm_loadu_ps(distance_row + u);
    const __m128i winner = _mm_loadu_si128(reinterpret_cast<const __m128i*>(winner_row + u));
    // Ordered comparisons, false on NaN like the scalar ones.
    const __m128 inside = _mm_and_ps(_mm_cmple_ps(q, zero), _mm_cmpgt_ps(inv_z, min_inv_z));
    const __m128 nearer =
        _mm_or_ps(_mm_cmpgt_ps(inv_z, _mm_mul_ps(current, nearer_factor)),
                  _mm_and_ps(_mm_cmpge_ps(inv_z, _mm_mul_ps(current, same_factor)),
                             _mm_cmplt_ps(distance2, current_distance2)));
    const __m128i in_box = _mm_cmplt_epi32(_mm_add_epi32(_mm_set1_epi32(u), _mm_setr_epi32(0, 1, 2, 3)), end);
    const __m128 take = _mm_and_ps(_mm_and_ps(inside, nearer), _mm_castsi128_ps(in_box));
    const __m128i take_i = _mm_castps_si128(take);
    _mm_storeu_ps(inv_z_row + u, _mm_or_ps(_mm_and_ps(take, inv_z), _mm_andnot_ps(take, current)));
    _mm_storeu_ps(distance_row + u, _mm_or_ps(_mm_and_ps(take, distance2), _mm_andnot_ps(take, current_distance2)));
    _mm_storeu_si128(reinterpret_cast<__m128i*>(winner_row + u),
                     _mm_or_si128(_mm_and_si128(take_i, entry), _mm_andnot_si128(take_i, winner)));
  }
  SplatRowScalar(k, ray_x, u, u1, inv_z_row, distance_row, winner_row);
}
#endif

void SplatRow(const SplatRowTerms& k, const float* ray_x, int u0, int u1, int width, float* inv_z_row,
              float* distance_row, std::int32_t* winner_row) {
#if HDRSLAM_X86_KERNELS && defined(__SSE2__)
  SplatRowSse2(k, ray_x, u0, u1, width, inv_z_row, distance_row, winner_row);
#else
  static_cast<void>(width);
  SplatRowScalar(k, ray_x, u0, u1, inv_z_row, distance_row, winner_row);
#endif
}

}  // namespace hdrslam::internal
